"""In-flight calibration and the gross-weight check, measured on DEVELOPMENT seeds.

    .venv/bin/python examples/calibration_study.py [--out out/calibration] [--dev-seeds 0,1,2,3]
        [--jobs 2] [--regimes landing,takeoff,clean] [--reuse-data]
    .venv/bin/python examples/calibration_study.py --reported 3     # REPORTED seeds k = 1..3

``--reported N`` runs the REPORTED seeds (seed + 10000 k, k = 1..N) instead, once, for the
numbers the README quotes (``calibration.md``); the development run writes
``calibration-dev.md``.

Per development seed k (the team's rule, :mod:`aoa_vs.assess.seeds`: each scenario file's
own seed for k = 0, seed + 1000 k else, by default k = 1, 2, 3; never the REPORTED seeds
+ 10000 k, so k = 10, 20, ... are refused) and regime it

1. generates the paper campaign ``scenarios/<regime>.toml`` (light turbulence) and the
   weight-check campaign ``scenarios/weight-check-<regime>.toml`` (360 flights of 40 s, a
   third with a 5-15 % weight-entry error) on one process pool;
2. fits the sensor with ``scenarios/fit-paper.toml`` plus the ``[calibration]`` table of
   ``examples/calibration.toml``, which makes the fit learn the calibration's figures on the
   training flights (``aoa_vs.ident.fit_dataset``);
3. runs the calibration (:func:`aoa_vs.calibration.calibrate_flight`) on every
   validation flight of the paper campaign and on every weight-check flight, and on the paper
   validation flights once more with the vane stuck at its first value (a vane stuck from
   t = 0 must be refused).

It reports per regime the median and the worst seed of: the uncalibrated sensor over the whole
flight (the paper's metric), the uncalibrated and the calibrated sensor on the samples after
the window, the RMS of the weight-error estimate against the truth (% of the weight), the
weight check (detection of entered weights off by >= 5 % within 30 s, delay, false flags on
flights with ordinary errors only) and refusals. Writes ``calibration.md`` and
``calibration.json`` into ``--results`` (same inputs, same bytes; run time in the log only),
and every flight's figures to ``OUT/flights.parquet``.
The per-flight calibration and the weight check's figures are the package's
(:mod:`aoa_vs.assess.calibrated`), so the study and ``aoa-vs validate`` count alike; a
refused flight has no calibrated figures (``validate``'s rule).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import click
import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs.assess.calibrated import (  # noqa: E402
    ENTRY_ERROR_COLUMN,
    calibrated_run,
    flight_columns,
    weight_check_stats,
    weight_truth,
)
from aoa_vs.assess.metrics import flight_metrics  # noqa: E402
from aoa_vs.assess.paper import (  # noqa: E402
    REGIMES,
    SeedRun,
    generate_seeds,
    machine,
    parse_regimes,
    scenario_files,
    seeded,
)
from aoa_vs.assess.seeds import (  # noqa: E402
    DEVELOPMENT_STEP,
    REPORTED_STEP,
    development_ks,
    step_offset,
)
from aoa_vs.calibration import (  # noqa: E402
    REFUSED,
    AirframeRecord,
    airframe_update,
    calibration_of,
    read_design,
)
from aoa_vs.dataset import load_flights  # noqa: E402
from aoa_vs.errors import AoaVsError, ConfigError  # noqa: E402
from aoa_vs.fileio import json_text, write_text_atomic  # noqa: E402
from aoa_vs.ident import FitConfig, fit_dataset  # noqa: E402

#: The issue's goals (validation, light turbulence, worst seed).
GOALS = {"uncal_pse_deg": 1.1, "cal_pse_deg": 0.5, "cal_mse_deg": 0.10, "weight_rms_pct": 0.3,
         "detection_pct": 99.0, "gross_pct": 5.0, "delay_s": 30.0}


# ----------------------------------------------------------------------------- per flight


def flight_row(model, cal, flight, stuck: bool = False, airframe: AirframeRecord | None = None
               ) -> tuple[dict[str, Any], Any]:
    """Uncalibrated and calibrated errors, the weight estimate and the check of one flight
    (:func:`aoa_vs.assess.calibrated.calibrated_run`, as ``validate`` computes them) on an
    airframe with record ``airframe``; the row and the run."""
    d = flight.data
    y = np.concatenate([np.full(model.max_lag_, np.nan), model.simulate(flight)])
    vane = None
    if stuck:
        vane = d[cal.design.vane_column].to_numpy(dtype=float)
        vane = np.full_like(vane, vane[np.flatnonzero(np.isfinite(y))[0]])
    run = calibrated_run(model, flight, cal, y, vane=vane, airframe=airframe)
    st = run.state
    alpha = d[model.target_].to_numpy(dtype=float)
    valid = np.isfinite(y)
    after = np.isfinite(run.estimate_deg)
    row: dict[str, Any] = {"flight_id": flight.flight_id, "status": st.status,
                           "airframe_flights": 0 if airframe is None else airframe.flights,
                           **flight_columns(run, weight_truth(flight))}
    for name, est, mask in (("uncal", y, valid), ("uncal_after", y, after),
                            ("cal_after", run.estimate_deg, after)):
        if mask.any():
            m = flight_metrics(alpha[mask], est[mask])
            row[f"{name}_mse_deg"], row[f"{name}_pse_deg"] = (m.mean_abs_error_deg,
                                                              m.peak_abs_error_deg)
    if after.any():
        row["cal_bias_deg"] = float(np.mean(run.estimate_deg[after] - alpha[after]))
    return row, run


def airframe_rows(model, cal, flights) -> tuple[list[dict[str, Any]], list[Any]]:
    """:func:`flight_row` over one campaign's flights in their order: one airframe, its
    record learned flight after flight (:func:`aoa_vs.calibration.airframe_update`); the rows
    and the record each flight started from."""
    rec: AirframeRecord | None = None
    rows, records = [], []
    for f in flights:
        records.append(rec)
        row, run = flight_row(model, cal, f, airframe=rec)
        rows.append(row)
        rec = airframe_update(cal, rec, run.state, run.window_sums)
    return rows, records


def fit_config_with(fit_config: Path, calibration: Path | None) -> FitConfig:
    """The fit configuration with the design of ``calibration`` (or its own table)."""
    cfg = FitConfig.from_toml(fit_config)
    if calibration is not None:
        cfg = cfg.replace(calibration=read_design(calibration))
    if not cfg.calibration:
        raise ConfigError(f"{fit_config}: no [calibration] table and no --calibration file")
    return cfg


def study_one(root: str, regime: str, cfg: FitConfig) -> dict[str, Any]:
    """One seed and regime: fit with the calibration, run it on every flight (a pool task)."""
    data = Path(root) / "data"
    model = fit_dataset(data / "light", regime, cfg)
    model.save(Path(root) / "models" / f"{regime}.json")
    cal = calibration_of(model)
    val = load_flights(data / "light", regime, "validation")
    wc = load_flights(data / "weight", regime, "validation")
    # each campaign is one airframe (the chain's installation residuals): the paper
    # validation flights the training airframe's, the weight-check flights another's
    val_rows, val_records = airframe_rows(model, cal, val)
    wc_rows, _ = airframe_rows(model, cal, wc)
    return {"training": dict(cal.training),
            "prior_sd": [float(np.sqrt(cal.cov[i][i])) for i in range(4)],
            "noise_sd_deg": float(np.sqrt(cal.noise_var_deg2)),
            "residual_limit_deg": cal.residual_limit_deg,
            "validation": val_rows,
            "stuck": [flight_row(model, cal, f, stuck=True, airframe=rec)[0]
                      for f, rec in zip(val, val_records, strict=True)],
            "weight_check": wc_rows}


# ----------------------------------------------------------------------------- summary


def seed_summary(res: dict[str, Any]) -> dict[str, Any]:
    """The figures of one seed and regime (the weight check's:
    :func:`aoa_vs.assess.calibrated.weight_check_stats`)."""
    val, wc, stuck = res["validation"], res["weight_check"], res["stuck"]

    def worst(rows, key):
        vals = [r[key] for r in rows if key in r]
        return float(max(vals)) if vals else float("nan")

    def nan(x):
        return float("nan") if x is None else x

    check = weight_check_stats(wc, gross_pct=GOALS["gross_pct"], delay_s=GOALS["delay_s"])
    # the estimate's RMS on ordinary flights: the paper validation flights (no entry-error
    # table) and the ordinary weight-check flights
    ordinary = weight_check_stats(val + wc)["weight_rms_ordinary_pct"]
    return {
        "uncal_mse_deg": worst(val, "uncal_mse_deg"), "uncal_pse_deg": worst(val, "uncal_pse_deg"),
        "uncal_after_mse_deg": worst(val, "uncal_after_mse_deg"),
        "uncal_after_pse_deg": worst(val, "uncal_after_pse_deg"),
        "cal_mse_deg": worst(val, "cal_after_mse_deg"),
        "cal_pse_deg": worst(val, "cal_after_pse_deg"),
        "cal_bias_sd_deg": float(np.std([r["cal_bias_deg"] for r in val if "cal_bias_deg" in r])),
        "weight_rms_pct": nan(ordinary),
        "weight_flights": sum(r["status"] != REFUSED and r[ENTRY_ERROR_COLUMN] in (0.0, None)
                              for r in val + wc),
        "refused_validation": sum(r["status"] == REFUSED for r in val),
        "validation_flights": len(val),
        "stuck_refused_pct": 100.0 * np.mean([r["status"] == REFUSED for r in stuck]),
        "gross_flights": check["gross_flights"],
        "detected_pct": nan(check["detected_pct"]),
        "delay_median_s": nan(check["delay_median_s"]),
        "delay_max_s": nan(check["delay_max_s"]),
        "flag_error_rms_pct": nan(check["flag_error_rms_pct"]),
        "ordinary_flights": check["ordinary_flights"],
        "false_flags": check["false_flags"],
        "refused_weight_check": sum(r["status"] == REFUSED for r in wc),
        "prior_sd": res["prior_sd"], "noise_sd_deg": res["noise_sd_deg"],
    }


#: (key, label, "max" if the worst seed is the largest value else "min")
ROWS = (
    ("uncal_mse_deg", "uncalibrated, whole flight: max MSE (deg)", "max"),
    ("uncal_pse_deg", "uncalibrated, whole flight: max PSE (deg)", "max"),
    ("uncal_after_mse_deg", "uncalibrated, after the window: max MSE (deg)", "max"),
    ("uncal_after_pse_deg", "uncalibrated, after the window: max PSE (deg)", "max"),
    ("cal_mse_deg", "calibrated, after the window: max MSE (deg)", "max"),
    ("cal_pse_deg", "calibrated, after the window: max PSE (deg)", "max"),
    ("cal_bias_sd_deg", "calibrated: spread of per-flight bias (deg)", "max"),
    ("weight_rms_pct", "weight-error estimate: RMS vs truth (% of W)", "max"),
    ("detected_pct", "entered weight off >= 5 %: flagged within 30 s (%)", "min"),
    ("delay_max_s", "  longest delay (s)", "max"),
    ("flag_error_rms_pct", "  flagged error: RMS vs truth (% of W)", "max"),
    ("false_flags", "ordinary flights flagged", "max"),
    ("refused_validation", "paper validation flights refused", "max"),
    ("refused_weight_check", "weight-check flights refused", "max"),
    ("stuck_refused_pct", "vane stuck from t = 0: refused (%)", "min"),
)


def combine(per_seed: dict[int, dict[str, Any]]) -> dict[str, Any]:
    out = {}
    for key, _, worst in ROWS:
        vals = np.array([s[key] for s in per_seed.values()], dtype=float)
        out[key] = {"median": float(np.median(vals)),
                    "worst": float(vals.max() if worst == "max" else vals.min())}
    out["counts"] = {k: [per_seed[s][k] for s in per_seed]
                     for k in ("validation_flights", "gross_flights", "ordinary_flights",
                               "weight_flights")}
    return out


def markdown(payload: dict[str, Any]) -> str:
    regimes = list(payload["regimes"])
    seeds = payload["dev_seeds"]
    kind = seeds.get("kind", "development")
    lines = [
        f"# In-flight calibration and the gross-weight check ({kind} seeds)",
        "",
        f"`python examples/calibration_study.py{seeds.get('option', '')}` on {kind.upper()} "
        f"seeds k = {', '.join(map(str, seeds['k']))} ({seeds['rule']}; k = 0: the files' "
        "own seeds): "
        + "; ".join(f"{name} {', '.join(map(str, v))}" for name, v in seeds["seeds"].items())
        + ". Each seed: its own paper campaign (light turbulence), weight-check campaign and "
        "fit with `scenarios/fit-paper.toml` + `examples/calibration.toml`. Against the true "
        "AoA; MSE = max over flights of mean |e|, PSE = max over flights of peak |e|. "
        "'After the window': the samples after the calibration froze (30 s). Weight-error "
        "RMS over the paper validation flights and the ordinary weight-check flights, against "
        "the entered weight's true error. Median and worst seed.",
        "",
        "| | " + " | ".join(f"{r} median | {r} worst" for r in regimes) + " |",
        "|---|" + "---:|---:|" * len(regimes),
    ]
    for key, label, _ in ROWS:
        cells = []
        for r in regimes:
            v = payload["results"][r]["combined"][key]
            nd = 0 if key in ("false_flags", "refused_validation", "refused_weight_check") \
                else 1 if key in ("detected_pct", "stuck_refused_pct") or key.endswith("_s") \
                else 3
            cells += [f"{v['median']:.{nd}f}", f"{v['worst']:.{nd}f}"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "Flights per seed (validation / entered weight off >= 5 % / ordinary "
                  "weight-check):", ""]
    for r in regimes:
        c = payload["results"][r]["combined"]["counts"]
        lines.append(f"- {r}: " + ", ".join(f"{a} / {b} / {o}" for a, b, o in zip(
            c["validation_flights"], c["gross_flights"], c["ordinary_flights"], strict=True)))
    lines += ["", "Each seed (k: uncalibrated PSE whole flight; calibrated MSE / PSE after the "
                  "window; weight RMS %; detected %; false flags):", "",
              "| regime | " + " | ".join(f"k={k}" for k in seeds["k"]) + " |",
              "|---|" + "---|" * len(seeds["k"])]
    for r in regimes:
        cells = []
        for k in seeds["k"]:
            s = payload["results"][r]["seeds"][str(k)]
            cells.append(f"{s['uncal_pse_deg']:.3f}; {s['cal_mse_deg']:.3f} / "
                         f"{s['cal_pse_deg']:.3f}; {s['weight_rms_pct']:.2f}; "
                         f"{s['detected_pct']:.1f}; {s['false_flags']}")
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    g = GOALS
    lines += ["", f"Goals (issue 11, to be met on REPORTED seeds): uncalibrated PSE <= "
                  f"{g['uncal_pse_deg']}; calibrated PSE <= {g['cal_pse_deg']} and MSE <= "
                  f"{g['cal_mse_deg']} deg; weight RMS <= {g['weight_rms_pct']} %; entered "
                  f"weights off >= {g['gross_pct']:g} % flagged in >= {g['detection_pct']:g} % "
                  f"within {g['delay_s']:g} s, no false flag.", ""]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- driver


def run_study(out: Path, results: Path, scenarios: Path, fit_config: Path,
              calibration: Path | None, dev_seeds: Sequence[int], regimes: Sequence[str],
              jobs: int, reuse_data: bool, log, step: int = DEVELOPMENT_STEP) -> dict[str, Any]:
    campaigns = {"light": scenario_files(scenarios, regimes, None),
                 "weight": [scenarios / f"weight-check-{r}.toml" for r in regimes]}
    scenario_files(scenarios, [f"weight-check-{r}" for r in regimes], None)  # all exist
    cfg = fit_config_with(fit_config, calibration)
    runs = [SeedRun(k, step_offset(step, k), out / f"seed-k{k}") for k in dev_seeds]
    t0 = time.perf_counter()
    generate_seeds(runs, campaigns, jobs, reuse_data, log)
    log(f"generated in {time.perf_counter() - t0:.0f} s")
    raw: dict[tuple[str, int], dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        futs = {(r, run.k): pool.submit(study_one, str(run.root), r, cfg)
                for run in runs for r in regimes}
        for (r, k), fut in futs.items():
            raw[(r, k)] = fut.result()
            log(f"k={k} {r}: done ({time.perf_counter() - t0:.0f} s)")
    files = campaigns["light"] + campaigns["weight"]
    names = [sc.name for sc in seeded(files, 0)]
    payload: dict[str, Any] = {
        "dev_seeds": {"rule": f"scenario seed + {step} k", "k": list(dev_seeds),
                      "kind": "reported" if step == REPORTED_STEP else "development",
                      "option": f" --reported {len(dev_seeds)}" if step == REPORTED_STEP
                      else "",
                      "seeds": {name: [sc.seed for run in runs
                                       for sc in seeded([p], run.offset)]
                                for name, p in zip(names, files, strict=True)}},
        "fit_config": fit_config.name,
        "calibration": None if calibration is None else calibration.name,
        "design": cfg.calibration, "regimes": list(regimes), "goals": GOALS,
        "results": {}}
    rows = []
    for r in regimes:
        per = {k: seed_summary(raw[(r, k)]) for k in dev_seeds}
        payload["results"][r] = {"seeds": {str(k): v for k, v in per.items()},
                                 "combined": combine(per),
                                 "training": {str(k): raw[(r, k)]["training"]
                                              for k in dev_seeds}}
        rows += [{"regime": r, "k": k, "set": name, **row} for k in dev_seeds
                 for name in ("validation", "stuck", "weight_check") for row in raw[(r, k)][name]]
    pd.DataFrame(rows).to_parquet(out / "flights.parquet", index=False)
    table = markdown(payload)
    name = "calibration" if step == REPORTED_STEP else "calibration-dev"
    write_text_atomic(results / f"{name}.md", table)
    write_text_atomic(results / f"{name}.json", json_text(payload))
    log(f"wrote {results / (name + '.md')} ({(time.perf_counter() - t0) / 60:.1f} min on "
        f"{machine()})")
    return payload | {"table_md": table}


@click.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default="out/calibration", show_default=True)
@click.option("--results", type=click.Path(file_okay=False, path_type=Path),
              default=REPO / "examples" / "results", show_default=True)
@click.option("--scenarios", type=click.Path(file_okay=False, path_type=Path),
              default=REPO / "scenarios", show_default=True)
@click.option("--fit-config", type=click.Path(dir_okay=False, path_type=Path),
              default=REPO / "scenarios" / "fit-paper.toml", show_default=True)
@click.option("--calibration", type=click.Path(dir_okay=False, path_type=Path),
              default=REPO / "examples" / "calibration.toml", show_default=True,
              help="TOML file whose [calibration] table is added to the fit configuration.")
@click.option("--dev-seeds", default="0,1,2,3", show_default=True,
              help="Development seeds k: 0 = the files' own, k = seed + 1000 k (not a "
                   "multiple of 10: those are REPORTED seeds).")
@click.option("--reported", type=click.IntRange(min=1), default=None,
              help="Run the REPORTED seeds k = 1..N (seed + 10000 k) instead of --dev-seeds.")
@click.option("--regimes", default=",".join(REGIMES), show_default=True)
@click.option("--jobs", type=int, default=2, show_default=True)
@click.option("--reuse-data/--resume", default=False, show_default=True,
              help="Skip campaigns whose manifest exists (default: generate what is missing).")
def main(out, results, scenarios, fit_config, calibration, dev_seeds, reported, regimes, jobs,
         reuse_data) -> None:
    """Measure the calibration and the weight check on development (or reported) seeds."""
    try:
        if reported:
            ks, step = list(range(1, reported + 1)), REPORTED_STEP
        else:
            ks, step = development_ks(dev_seeds, "--dev-seeds"), DEVELOPMENT_STEP
        payload = run_study(out, results, scenarios, fit_config, calibration, ks,
                            parse_regimes(regimes), jobs, reuse_data,
                            lambda m: click.echo(m, err=True), step)
    except (AoaVsError, ValueError) as exc:
        click.echo(f"calibration study: error: {exc}", err=True)
        sys.exit(2)
    click.echo(payload["table_md"])


if __name__ == "__main__":
    main()
