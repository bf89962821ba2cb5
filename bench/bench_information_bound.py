"""How accurate can ANY virtual sensor be on this measurement chain? Two information bounds.

1. Data age. Every inertial word the sensor reads is old: the realistic chain's IRS bus
   delivers accelerations and rates ``latency_s`` after sampling, behind the transducer's
   first-order lag (``aoa_vs/flightgen/chain``, ``aoa_vs/flightgen/sensors.py``). The gust
   part of the AoA is seen only through the lift (the accelerometers), so what the gust did in
   the last ``d`` seconds is unknown to the sensor. The bound: the best linear predictor of the
   true AoA ``alpha(t)`` from the TRUE, noise-free ``alpha(t - d - j)`` (j = 0..10) and pitch
   rate ``q(t - d - j)`` (j = 0..3), least squares on the campaign's own estimation flights
   (in-sample, so optimistic). It knows more than any sensor on the chain (exact AoA history,
   no noise, no weight or air-data error), and for the Gaussian turbulence the linear predictor
   is the optimal one, so no estimator of data ``d`` old can do better on these flights (the vane
   is the one signal that sees the gust earlier, and a virtual sensor that cross-checks it must
   not use it). Reported per delay: RMS, max over flights of the mean |error| (MSE, eq. 21) and
   of the peak |error| (PSE, eq. 22), deg.
2. Scale. The lift regressor is ``W nz / qbar``: a relative weight error and a relative error
   of the measured dynamic pressure of the same size are indistinguishable in it (and in the
   AoA), so no estimate of the gross-weight error from the lift can be closer to the truth than
   the per-flight qbar error: its standard deviation over the flights (per-flight mean of
   ``qbar_psf / qbar_true_psf - 1``) is a floor for the weight-error RMS.

The effective age of the chain's data is measured too: the shift ``d`` of the target at which
the recommended design's regressors (built from the measured columns, as the sensor gets them)
explain ``alpha(t - d)`` best, least squares on the same estimation flights.

Seeds: DEVELOPMENT seeds (scenario seed + 1000 k, k = 1, 2, 3 by default; the bound involves no
design choice, but it looks at flights, so it stays off the reported seeds: k = 10, 20, ... are
refused, :mod:`aoa_vs.assess.seeds`). Median and worst over the seeds.

Usage: ``nice -n 10 python bench/bench_information_bound.py [--k 1,2,3] [--jobs 2]``; campaigns
go to ``out/bound/<regime>-<seed>/`` (kept; re-runs reuse them), results to
``bench/results/information-bound.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs.assess.metrics import max_mean_abs_error, max_peak_abs_error  # noqa: E402
from aoa_vs.assess.paper import seeded  # noqa: E402
from aoa_vs.assess.seeds import development_ks, development_offset  # noqa: E402
from aoa_vs.dataset import load_flights  # noqa: E402
from aoa_vs.errors import ConfigError  # noqa: E402
from aoa_vs.fileio import write_text_atomic  # noqa: E402
from aoa_vs.flightgen.campaign import campaign_flown, run_campaign  # noqa: E402
from aoa_vs.flightgen.sensors import FMS_WEIGHT_COLUMN, TRUE_WEIGHT_COLUMN  # noqa: E402
from aoa_vs.ident import FitConfig  # noqa: E402
from aoa_vs.ident.candidates import signal_arrays  # noqa: E402

REGIMES = ("landing", "takeoff", "clean")
LOG_DT_S = 0.02
DELAYS_MS = (20, 40, 60, 80, 100)
ALPHA_LAGS, Q_LAGS = 10, 3
SHIFTS_MS = tuple(range(0, 201, 20))
DESIGN_SKIP = 30  # samples: the design's longest lag (15) with margin


def lag_matrix(x: np.ndarray, first: int, count: int) -> np.ndarray:
    """Columns ``x[t - l]`` for l = first .. first + count - 1 (``x[0]`` held before t = 0)."""
    top = first + count
    pad = np.concatenate([np.full(top, x[0]), x])
    n = len(x)
    return np.column_stack([pad[top - lag:top - lag + n] for lag in range(first, top)])


def least_squares(blocks: list[np.ndarray], targets: list[np.ndarray],
                  skip: int) -> tuple[np.ndarray, dict[str, float]]:
    """In-sample least squares over all flights (first ``skip`` samples of each dropped): the
    parameters, and the residuals' RMS, max MSE (eq. 21) and max PSE (eq. 22)."""
    X = np.vstack([b[skip:] for b in blocks])
    y = np.concatenate([t[skip:] for t in targets])
    theta = np.linalg.lstsq(X, y, rcond=None)[0]
    e = y - X @ theta
    per_flight = np.split(e, np.cumsum([len(t) - skip for t in targets])[:-1])
    return theta, {"rms_deg": float(np.sqrt(np.mean(e ** 2))),
                   "max_mse_deg": max_mean_abs_error(per_flight),
                   "max_pse_deg": max_peak_abs_error(per_flight)}


def delay_bound(frames: list[Any], delay_ms: int) -> dict[str, float]:
    """Bound 1 for data ``delay_ms`` old (module docstring)."""
    d = round(delay_ms / 1000 / LOG_DT_S)
    blocks, targets = [], []
    for f in frames:
        a, q = f["alpha_true_deg"].to_numpy(), f["q_true_dps"].to_numpy()
        blocks.append(np.hstack([lag_matrix(a, d, ALPHA_LAGS + 1), lag_matrix(q, d, Q_LAGS + 1),
                                 np.ones((len(a), 1))]))
        targets.append(a)
    return least_squares(blocks, targets, skip=d + ALPHA_LAGS + 1)[1]


def design_matrix(frame: Any, cfg: FitConfig) -> np.ndarray:
    """The recommended design's lagged regressors, pooled on its scheduling (order 1 each)."""
    names = list(cfg.inputs) + [s for s in cfg.scheduling if s not in cfg.inputs]
    data = signal_arrays(frame, names, "flight", derived=cfg.derived)
    cols = [lag_matrix(data[name], 0, cfg.nu_of(name) + 1) for name in cfg.inputs]
    X = np.hstack(cols + [np.ones((len(frame), 1))])
    sched = [data[name][:, None] for name in cfg.scheduling]
    return np.hstack([X] + [X * s for s in sched])


def effective_age(frames: list[Any], blocks: list[np.ndarray]) -> dict[str, Any]:
    """The target shift the measured regressors (``blocks``, :func:`design_matrix`) explain
    best (module docstring)."""
    rows = {}
    for ms in SHIFTS_MS:
        s = round(ms / 1000 / LOG_DT_S)
        targets = [lag_matrix(f["alpha_true_deg"].to_numpy(), s, 1)[:, 0] for f in frames]
        rows[str(ms)] = least_squares(blocks, targets, skip=DESIGN_SKIP)[1]
    best = min(SHIFTS_MS, key=lambda ms: rows[str(ms)]["rms_deg"])
    return {"best_shift_ms": best, "by_shift_ms": rows}


def level_floor(frames: list[Any], blocks: list[np.ndarray], cfg: FitConfig
                ) -> dict[str, float]:
    """Bound 3: the vane's per-flight bias, in % of weight through the sensor's sensitivity.

    The sensitivity ``s`` (deg per % of weight) is that of the recommended design fitted by
    least squares on the same flights: its estimate with the weight column 1 % up, minus its
    estimate, averaged over each flight. The vane bias is the per-flight mean of
    ``alpha_vane_deg - alpha_vane_true_deg``; ``std(bias) / s`` is what a calibration that
    reads the weight error from the level of the vane-minus-sensor residual cannot resolve.
    """
    theta, _ = least_squares(blocks, [f["alpha_true_deg"].to_numpy() for f in frames],
                             skip=DESIGN_SKIP)
    sens, bias = [], []
    for f, b in zip(frames, blocks, strict=True):
        up = f.copy()
        up[FMS_WEIGHT_COLUMN] = up[FMS_WEIGHT_COLUMN] * 1.01
        sens.append(float(np.mean(design_matrix(up, cfg) @ theta - b @ theta)))
        bias.append(float(np.mean(f["alpha_vane_deg"] - f["alpha_vane_true_deg"])))
    s_pct = abs(statistics.median(sens))
    return {"sensitivity_deg_per_pct": s_pct, "vane_bias_std_deg": float(np.std(bias)),
            "vane_bias_floor_pct": float(np.std(bias)) / s_pct}


def qbar_scale_floor(frames: list[Any]) -> dict[str, float]:
    """Bound 2: per-flight relative qbar error, and the FMS weight error, % (std over flights)."""
    q = [100 * (f["qbar_psf"].mean() / f["qbar_true_psf"].mean() - 1) for f in frames]
    w = [100 * (f[FMS_WEIGHT_COLUMN].iloc[0] / f[TRUE_WEIGHT_COLUMN].iloc[0] - 1)
         for f in frames]
    return {"qbar_error_std_pct": float(np.std(q)), "qbar_error_mean_pct": float(np.mean(q)),
            "weight_entry_error_std_pct": float(np.std(w))}


def campaign(regime: str, k: int, out: Path, jobs: int) -> tuple[int, Path]:
    """The regime's shipped scenario at development seed k, generated unless present."""
    (sc,) = seeded([REPO / "scenarios" / f"{regime}.toml"], development_offset(k))
    root = out / f"{regime}-{sc.seed}"
    if not campaign_flown([sc], root):  # stale flights are replaced: the folder is ours
        run_campaign([sc], root, jobs=jobs, force=True)
    return sc.seed, root


def one(regime: str, k: int, out: Path, jobs: int, cfg: FitConfig) -> dict[str, Any]:
    seed, root = campaign(regime, k, out, jobs)
    frames = [f.data for f in load_flights(root, regime, "estimation")]
    blocks = [design_matrix(f, cfg) for f in frames]
    return {"regime": regime, "k": k, "seed": seed, "flights": len(frames),
            "delay_bound": {str(ms): delay_bound(frames, ms) for ms in DELAYS_MS},
            "effective_age": effective_age(frames, blocks),
            "scale": qbar_scale_floor(frames),
            "level": level_floor(frames, blocks, cfg)}


def med_worst(values: list[float]) -> str:
    return f"{statistics.median(values):.3f} / {max(values):.3f}"


def markdown(rows: list[dict[str, Any]], ks: list[int]) -> str:
    out = ["# Information bounds of the realistic measurement chain "
           "(`bench/bench_information_bound.py`)", "",
           "What a virtual sensor on this chain cannot beat: (1) the best linear predictor "
           "from the EXACT AoA history as old as the sensor's data (optimal for Gaussian "
           "turbulence, in-sample, so optimistic), (2)-(3) errors the lift cannot tell from a "
           "weight error (the module docstring gives the argument). DEVELOPMENT seeds k = "
           f"{', '.join(map(str, ks))} (scenario seed + 1000 k), the 30 estimation flights of "
           "each campaign (light turbulence), median / worst over the seeds, deg.", "",
           "## 1. Data age: the best linear predictor of alpha(t) from the exact AoA and pitch "
           "rate d old", "",
           "| regime | d (ms) | RMS | max MSE (eq. 21) | max PSE (eq. 22) |",
           "|---|---:|---:|---:|---:|"]
    for regime in REGIMES:
        rs = [r for r in rows if r["regime"] == regime]
        for ms in DELAYS_MS:
            b = [r["delay_bound"][str(ms)] for r in rs]
            out.append(f"| {regime} | {ms} | {med_worst([x['rms_deg'] for x in b])} | "
                       f"{med_worst([x['max_mse_deg'] for x in b])} | "
                       f"{med_worst([x['max_pse_deg'] for x in b])} |")
    out += ["", "## Effective age of the measured data", "",
            "The target shift at which the recommended design's regressors, built from the "
            "measured columns, fit alpha(t - d) best (in-sample least squares on the same "
            "flights), and what they reach at d = 0 (the sensor's actual task) and at that d:",
            "", "| regime | best d (ms) per seed | RMS / max MSE / max PSE at d = 0 (median) | "
            "at the best d (median) |", "|---|---|---|---|"]
    for regime in REGIMES:
        rs = [r for r in rows if r["regime"] == regime]
        best = [r["effective_age"]["best_shift_ms"] for r in rs]

        def at(ms_of, rs=rs):
            m = [r["effective_age"]["by_shift_ms"][str(ms_of(r))] for r in rs]
            return " / ".join(f"{statistics.median([x[key] for x in m]):.3f}"
                              for key in ("rms_deg", "max_mse_deg", "max_pse_deg"))
        out.append(f"| {regime} | {', '.join(map(str, best))} | {at(lambda r: 0)} | "
                   f"{at(lambda r: r['effective_age']['best_shift_ms'])} |")
    out += ["", "## 2. Scale: the weight error and the qbar error are one unknown", "",
            "| regime | per-flight qbar error std (%) | its mean (%) | FMS weight error std "
            "(%) |", "|---|---:|---:|---:|"]
    for regime in REGIMES:
        s = [r["scale"] for r in rows if r["regime"] == regime]
        out.append(f"| {regime} | {med_worst([x['qbar_error_std_pct'] for x in s])} | "
                   f"{statistics.median([x['qbar_error_mean_pct'] for x in s]):+.3f} | "
                   f"{med_worst([x['weight_entry_error_std_pct'] for x in s])} |")
    out += ["", "## 3. Level: the vane's own per-flight bias", "",
            "A calibration that reads the weight error from the level of the vane-minus-sensor "
            "residual meets the vane's per-flight bias in the same level. Sensitivity = the "
            "recommended design's estimate change for +1 % weight (least squares on the same "
            "flights); floor = bias std / sensitivity; combined = root sum of squares with the "
            "qbar floor:", "",
            "| regime | sensitivity (deg per %) | vane per-flight bias std (deg) | floor (% of "
            "weight) | combined with qbar (%) |", "|---|---:|---:|---:|---:|"]
    for regime in REGIMES:
        rs = [r for r in rows if r["regime"] == regime]
        lv = [r["level"] for r in rs]
        comb = [math.hypot(r["level"]["vane_bias_floor_pct"], r["scale"]["qbar_error_std_pct"])
                for r in rs]
        sens = statistics.median([x["sensitivity_deg_per_pct"] for x in lv])
        out.append(f"| {regime} | {sens:.3f} | "
                   f"{med_worst([x['vane_bias_std_deg'] for x in lv])} | "
                   f"{med_worst([x['vane_bias_floor_pct'] for x in lv])} | {med_worst(comb)} |")
    out += ["", "The per-flight qbar error std is a floor for the RMS of any weight-error "
            "estimate made from the lift (a constant mean can be learned on training flights; "
            "the spread cannot).", "", f"Machine: {platform.machine()}, "
            f"Python {platform.python_version()}."]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", default="1,2,3",
                    help="development seeds k (seed + 1000 k; 1,2,3 or 4-7; not a multiple "
                         "of 10)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=REPO / "out" / "bound")
    ap.add_argument("--results", type=Path, default=REPO / "bench" / "results")
    ap.add_argument("--render", action="store_true",
                    help="only rewrite the .md from the .json of an earlier run")
    a = ap.parse_args(argv)
    if a.render:
        doc = json.loads((a.results / "information-bound.json").read_text(encoding="utf-8"))
        write_text_atomic(a.results / "information-bound.md", markdown(doc["rows"], doc["k"]))
        return 0
    try:
        ks = development_ks(a.k, "--k")
    except ConfigError as exc:
        ap.error(str(exc))
    cfg = FitConfig()
    rows = []
    for regime in REGIMES:
        for k in ks:
            rows.append(one(regime, k, a.out, a.jobs, cfg))
            print(f"{regime} k={k}: done", file=sys.stderr, flush=True)
    write_text_atomic(a.results / "information-bound.json",
                      json.dumps({"k": ks, "rows": rows}, indent=1) + "\n")
    write_text_atomic(a.results / "information-bound.md", markdown(rows, ks))
    print(markdown(rows, ks))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
