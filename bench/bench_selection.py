"""FP-aware structure selection (fp-sdc) against the paper's two-phase selection (sdc).

Writes bench/results/selection.json and selection.md. Both with the Table-1 inputs, lags,
degree and scheduling (ax_g order 1, tas_kt orders 1, 2); two-phase = SDC 22 terms without
pooling, then pooled (the paper); fp-sdc = each candidate with its pooled block, BIC stop.

1. The known FP system (`aoa_vs.ident.synthetic.fp_flights`): 10 structure, 30 estimation and
   28 validation flights of 90 s per seed, errors against the noise-free truth, seeds 1..3.
2. The simulated landing campaign of `bench/bench_fit.py` (scenarios/landing.toml, its own
   seed 101, a development seed): 3-fold cross-validation over the 30 estimation flights (the
   10 structure flights always in training), errors against the vane (the fit target) and the
   true AoA of the held-out flights. No validation flight is used.
3. The ATTAS records (/work/shared/flight-test/attas, imported as examples/attas_loo.py does):
   leave one manoeuvre out.

Metrics as the paper's Figure 6: MSE = max over flights of mean |e|, PSE = max over flights of
max |e| (deg). Usage: python bench/bench_selection.py
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from aoa_vs.dataset import PAPER_INPUTS, list_flight_files, read_flight  # noqa: E402
from aoa_vs.errors import SimulationDivergedError  # noqa: E402
from aoa_vs.ident import FPNARX, FitConfig  # noqa: E402
from aoa_vs.ident.synthetic import FP_SYSTEM, fp_flights  # noqa: E402

OUT = ROOT / "bench" / "results"
DATA = ROOT / "out" / "bench-fit" / "data"
ATTAS = ROOT.parent / "shared" / "flight-test" / "attas"
if not ATTAS.is_dir():
    ATTAS = Path("/work/shared/flight-test/attas")
TABLE1 = dict(target="alpha_vane_deg", inputs=PAPER_INPUTS, ny=0, nu=1, delay=0, degree=2,
              alpha=0.2, beta=0.8, max_terms=22, scheduling={"ax_g": 1, "tas_kt": 2})
METHODS = {"two-phase sdc (paper)": dict(selection="sdc"),
           "fp-sdc, BIC stop": dict(selection="fp-sdc", stop="bic")}


def fit(kwargs, struct, est):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rank-deficient pooled matrices are part of the result
        t0 = time.perf_counter()
        m = FPNARX(FitConfig.paper_table1(**TABLE1, **kwargs)).fit(struct, est)
    return m, time.perf_counter() - t0


def errors(model, flights, column):
    out = []
    for f in flights:
        try:
            e = model.simulate(f) - f.data[column].to_numpy()[model.max_lag_:]
            out.append((float(np.mean(np.abs(e))), float(np.max(np.abs(e)))))
        except SimulationDivergedError:
            out.append((float("inf"), float("inf")))
    return out


def mse_pse(rows):
    return {"mse_deg": round(max(r[0] for r in rows), 4), "pse_deg": round(max(r[1] for r in rows),
                                                                           4)}


def synthetic(seeds=(1, 2, 3)):
    res = {}
    for name, kw in METHODS.items():
        per_seed = []
        for seed in seeds:
            struct = fp_flights(10, 4500, seed=100 * seed, split="structure", prefix="s")
            est = fp_flights(30, 4500, seed=100 * seed + 1, prefix="e")
            val = fp_flights(28, 5000, seed=100 * seed + 2, split="validation", prefix="v")
            m, dt = fit(kw, struct, est)
            per_seed.append({"seed": seed, **mse_pse(errors(m, val, "alpha_true_deg")),
                             "terms": len(m.terms_), "rank": m.rank_, "columns": m.coef_.size,
                             "true_terms_found": len(set(FP_SYSTEM) & set(m.terms_)),
                             "fit_s": round(dt, 2)})
            print(f"synthetic {name} seed {seed}: {per_seed[-1]}", flush=True)
        res[name] = {"seeds": per_seed, **_median_worst(per_seed)}
    return res


def _median_worst(rows):
    return {f"{k}_{s}": round(float(f(np.array([r[k] for r in rows]))), 4)
            for k in ("mse_deg", "pse_deg") for s, f in (("median", np.median), ("worst", np.max))}


def campaign(folds=3):
    struct = [read_flight(p) for p in list_flight_files(DATA, "landing", "structure")]
    est = [read_flight(p) for p in list_flight_files(DATA, "landing", "estimation")]
    res = {}
    for name, kw in METHODS.items():
        vane, true, sizes = [], [], []
        for k in range(folds):
            train = [f for i, f in enumerate(est) if i % folds != k]
            held = [f for i, f in enumerate(est) if i % folds == k]
            m, dt = fit(kw, struct, train)
            vane += errors(m, held, "alpha_vane_deg")
            true += errors(m, held, "alpha_true_deg")
            sizes.append({"terms": len(m.terms_), "rank": m.rank_, "columns": m.coef_.size,
                          "fit_s": round(dt, 2)})
        res[name] = {"vs_vane": mse_pse(vane), "vs_true_aoa": mse_pse(true), "folds": sizes}
        print(f"campaign {name}: {res[name]}", flush=True)
    return res


def attas():
    if not ATTAS.is_dir():
        return {"skipped": f"{ATTAS} not found"}
    from aoa_vs.ingest.importer import import_logs

    names = ("fAttasElv1.mat", "fAttasAil1.mat", "fAttasRud1.mat", "fAttas_qst01.asc")
    with tempfile.TemporaryDirectory() as work:
        done = import_logs([ATTAS / n for n in names], ROOT / "mappings" / "attas.toml",
                           Path(work), "clean", "estimation")
        flights = [read_flight(r.path) for r in done]
    res = {}
    for name, kw in METHODS.items():
        rows, sizes = [], []
        for i, held in enumerate(flights):
            train = [f for j, f in enumerate(flights) if j != i]
            m, _ = fit(kw, train, train)
            rows += errors(m, [held], "alpha_vane_deg")
            sizes.append(len(m.terms_))
        res[name] = {**mse_pse(rows), "per_manoeuvre": [
            {"held_out": f.flight_id, "mean_deg": round(r[0], 4), "peak_deg": round(r[1], 4)}
            for f, r in zip(flights, rows, strict=True)], "terms": sizes}
        print(f"attas {name}: {res[name]}", flush=True)
    return res


def markdown(doc):
    lines = ["# FP-aware selection (fp-sdc) vs the paper's two-phase selection", "",
             "Written by `bench/bench_selection.py`; Table-1 inputs, lags, degree, scheduling. "
             "MSE / PSE in deg (max over flights of mean / peak |error|).", "",
             "| data | two-phase sdc (paper) | fp-sdc, BIC stop |", "|---|---|---|"]
    syn = doc["synthetic_fp_system"]
    cells = [f"{syn[m]['mse_deg_median']:.4f} / {syn[m]['pse_deg_median']:.4f} (worst "
             f"{syn[m]['mse_deg_worst']:.4f} / {syn[m]['pse_deg_worst']:.4f})" for m in METHODS]
    lines.append("| known FP system, 28 validation flights vs truth, median of seeds 1-3 | "
                 + " | ".join(cells) + " |")
    camp = doc["landing_campaign_cv"]
    for key, label in (("vs_vane", "vane"), ("vs_true_aoa", "true AoA")):
        cells = [f"{camp[m][key]['mse_deg']:.4f} / {camp[m][key]['pse_deg']:.4f}"
                 for m in METHODS]
        lines.append(f"| landing seed 101, 3-fold CV on 30 estimation flights, vs {label} | "
                     + " | ".join(cells) + " |")
    att = doc["attas_leave_one_out"]
    if "skipped" not in att:
        cells = [f"{att[m]['mse_deg']:.4f} / {att[m]['pse_deg']:.4f}" for m in METHODS]
        lines.append("| ATTAS, leave one manoeuvre out, vs vane | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    doc = {"synthetic_fp_system": synthetic(), "landing_campaign_cv": campaign(),
           "attas_leave_one_out": attas()}
    (OUT / "selection.json").write_text(json.dumps(doc, indent=1) + "\n")
    (OUT / "selection.md").write_text(markdown(doc))
    print(markdown(doc))


if __name__ == "__main__":
    main()
