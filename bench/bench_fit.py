"""Benchmark of `aoa-vs fit` numerics against SysIdentPy 0.9.0 FROLS and fastcan.

Writes bench/results/fit.json. Sizes: the paper's (30 flights x 4,500 samples, 7 inputs, lags
0..1, degree 2: 120 candidates) and 10x that (300 flights). Measured: wall time and peak traced
memory (tracemalloc; numpy registers its buffers) of phase (a) ERR selection of 22 terms, of
SDC selection with an AR term (n_y = 1, free-run simulation inside the loop), of phase (b)
pooling (22 terms x 4 basis functions), and simulation throughput. SysIdentPy's FROLS
(``error_reduction_ratio``, its Householder ERR core) and fastcan's ``FastCan`` get the very
same candidate matrix (built per flight, so no lag crosses flights); fastcan's ``make_narx``
gets the raw signals with per-flight session sizes (its own candidate set includes y lags).

Usage: python bench/bench_fit.py [--quick]  (--quick: paper size only, for a smoke run)
"""

from __future__ import annotations

import os

# one BLAS thread for every library measured: comparable numbers, and no thread thrashing on a
# shared 2-core machine (multithreaded QR ran 50x slower there under load)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import gc  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from aoa_vs.dataset import PAPER_INPUTS  # noqa: E402
from aoa_vs.ident import FPNARX, FitConfig  # noqa: E402
from aoa_vs.ident.candidates import (  # noqa: E402
    fit_scaling,
    lagged_matrix,
    lagged_signals,
    monomial_matrix,
    monomials,
    term_name,
)
from aoa_vs.ident.frols import compress, select_terms  # noqa: E402
from aoa_vs.ident.synthetic import make_flights  # noqa: E402

OUT = Path(__file__).parent / "results" / "fit.json"
N_SAMPLES = 4500
N_TERMS = 22


def aoa_like(s, rng):
    """A smooth, nonlinear AoA-like target of the paper's inputs, with vane noise."""
    az, ax, q, v = s["az_g"], s["ax_g"], s["qbar_psf"], s["tas_kt"]
    alpha = 57.3 * np.arctan2(ax, -az) + 4.0 * (-az) * 60.0 / q + 0.02 * s["elevator_deg"] * v / 130
    alpha += 0.3 * s["theta_deg"] / 10 + 0.1 * s["stabilizer_deg"]
    return alpha + 0.1 * rng.standard_normal(len(az))


def measure(fn, memory=True):
    """Run ``fn`` untraced for the wall time, then traced for the peak memory above baseline.

    Returns ``(result, {"seconds", "peak_mb"})``; tracemalloc slows Python code, so it never
    runs during the timed call.
    """
    gc.collect()
    t0 = time.perf_counter()
    out = fn()
    row = {"seconds": round(time.perf_counter() - t0, 4)}
    if memory:
        del out
        gc.collect()
        tracemalloc.start()
        base = tracemalloc.get_traced_memory()[0]
        out = fn()
        row["peak_mb"] = round((tracemalloc.get_traced_memory()[1] - base) / 2**20, 1)
        tracemalloc.stop()
    return out, row


def best_of(fn, repeat=3):
    """Best wall time of ``repeat`` runs (a shared machine only ever adds time)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"seconds": round(min(times), 4), "best_of": repeat}


def phase_meter(model_cfg, struct, est, memory=True):
    """Phase (a) and (b) of one fit, each timed untraced and then measured traced."""
    # phase (a): pooling reduced to a one-flight, unscheduled solve (negligible)
    model_a, a = measure(lambda: FPNARX(model_cfg.replace(scheduling={})).fit(struct, struct[:1]),
                         memory)
    # phase (b): the selected structure given as fixed terms, pooled over `est`
    fixed = model_cfg.replace(terms=tuple(model_a.terms_))
    model, b = measure(lambda: FPNARX(fixed).fit(est[:1], est), memory)
    return model, a, b, model_a


def candidate_matrix(flights, cfg):
    signals = lagged_signals(cfg)
    monos = monomials(len(signals), cfg.degree)
    names = [term_name(m, signals) for m in monos]
    cols = [cfg.target, *cfg.inputs]
    series = [{c: f.data[c].to_numpy() for c in cols} for f in flights]
    sc = fit_scaling(series, cols)
    ps, ys = [], []
    for s in series:
        z = {c: sc.apply(c, s[c]) for c in cols}
        ps.append(monomial_matrix(lagged_matrix(z, signals, 1), monos))
        ys.append(z[cfg.target][1:])
    return np.vstack(ps), np.concatenate(ys), names


def bench_size(n_flights, quick):
    flights = make_flights(aoa_like, n_flights, N_SAMPLES, seed=2026, prefix="b")
    cfg = FitConfig(selection="err", max_terms=N_TERMS)
    res = {"flights": n_flights, "samples_per_flight": N_SAMPLES, "inputs": len(PAPER_INPUTS),
           "candidates": 120}
    rows = n_flights * (N_SAMPLES - 1)
    res["candidate_matrix_mb"] = round(rows * 120 * 8 / 2**20, 1)

    model, a, b, model_a = phase_meter(cfg, flights, flights)
    res["aoa_vs_err_selection"] = {**a, "terms": model_a.terms_}
    res["aoa_vs_pooling"] = {**b, "columns": int(model.coef_.size), "rank": model.rank_}
    print(f"[{n_flights}] aoa-vs ERR {a}  pooling {b}", flush=True)

    sim_rows = sum(len(f) for f in flights)
    m = best_of(lambda: model.simulate_many(flights))
    res["aoa_vs_simulation_ny0"] = {**m, "msamples_per_s": round(sim_rows / m["seconds"] / 1e6,
                                                                 2)}

    psi, y, names = candidate_matrix(flights, cfg)
    try:
        from sysidentpy.model_structure_selection import FROLS

        frols = FROLS(n_terms=N_TERMS, order_selection=False)
        frols.max_lag = 0  # psi rows are already the regression rows
        (_, piv, _), m = measure(
            lambda p=psi, v=y: frols.error_reduction_ratio(p, v.reshape(-1, 1), N_TERMS))
        terms = [names[int(i)] for i in piv]
        # cross-check: our ERR on the flights pooled as one block is SysIdentPy's criterion
        pooled = select_terms([compress(psi, y)], names, n_rows=[len(y)], criterion="err",
                              max_terms=N_TERMS)
        same = [names[i] for i in pooled.terms]
        res["sysidentpy_frols"] = {**m, "terms": terms,
                                   "common_terms": len(set(terms) & set(model_a.terms_)),
                                   "common_terms_with_aoa_vs_pooled_err": len(set(terms)
                                                                              & set(same))}
        print(f"[{n_flights}] sysidentpy {res['sysidentpy_frols']['seconds']} s", flush=True)
    except ImportError as exc:
        res["sysidentpy_frols"] = {"skipped": str(exc)}
    try:
        from fastcan import FastCan
        from fastcan.narx import make_narx

        sel, m = measure(
            lambda p=psi, v=y: FastCan(n_features_to_select=N_TERMS - 1, verbose=0).fit(p[:, 1:],
                                                                                      v))
        terms = ["1"] + [names[int(i) + 1] for i in sel.indices_]
        res["fastcan_fastcan"] = {**m, "terms": terms,
                                  "common_terms": len(set(terms) & set(model_a.terms_))}
        x = np.vstack([f.data[list(PAPER_INPUTS)].to_numpy() for f in flights])
        yy = np.concatenate([f.data["alpha_vane_deg"].to_numpy() for f in flights])
        _, m = measure(lambda: make_narx(x, yy, N_TERMS - 1, max_delay=1, poly_degree=2,
                                         session_sizes=[N_SAMPLES] * n_flights, verbose=0,
                                         refine_verbose=0))
        res["fastcan_make_narx"] = {**m, "note": "own candidates incl. y lags, raw signals"}
        print(f"[{n_flights}] fastcan {res['fastcan_fastcan']['seconds']} s, make_narx "
              f"{res['fastcan_make_narx']['seconds']} s", flush=True)
    except ImportError as exc:
        res["fastcan_fastcan"] = {"skipped": str(exc)}
    del psi, y

    if n_flights <= 30:
        for n_struct in (10, 30):
            sdc_cfg = FitConfig(selection="sdc", ny=1, max_terms=N_TERMS)
            sub = flights[:n_struct]
            model, a = measure(lambda sub=sub, c=sdc_cfg: FPNARX(c).fit(sub, sub[:1]),
                               memory=False)
            res[f"aoa_vs_sdc_ny1_{n_struct}_flights"] = {
                **a, "candidates": 136, "terms": model.terms_,
                "ar_terms": [t for t in model.terms_ if "alpha_vane_deg" in t]}
            print(f"[{n_flights}] SDC ny=1 on {n_struct} flights: {a}", flush=True)
            if n_struct == 30 or quick:
                ar = FPNARX(sdc_cfg.replace(selection="all", degree=1, scheduling={}))
                ar.fit(flights, flights)  # a linear model with y[t-1]: exercises the recursion
                m = best_of(lambda ar=ar: ar.simulate_many(flights))
                res["aoa_vs_simulation_ny1"] = {
                    **m, "msamples_per_s": round(sim_rows / m["seconds"] / 1e6, 2),
                    "terms": len(ar.terms_)}
                break
    return res


def main() -> None:
    quick = "--quick" in sys.argv
    sizes = [30] if quick else [30, 300]
    out = {
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(),
                    "platform": platform.platform(), "numpy": np.__version__},
        "sizes": [bench_size(n, quick) for n in sizes],
    }
    for s in out["sizes"]:
        ours, theirs = s["aoa_vs_err_selection"]["seconds"], s.get("sysidentpy_frols", {})
        if "seconds" in theirs:
            s["speedup_vs_sysidentpy"] = round(theirs["seconds"] / ours, 1)
        s["err_peak_over_candidate_matrix"] = round(
            s["aoa_vs_err_selection"]["peak_mb"] / s["candidate_matrix_mb"], 3)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
