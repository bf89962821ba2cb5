"""``make paper``: the paper's experiment end to end, ending with a Figure-6-style table.

Steps (each a stage of the pipeline, run as the user would run it):

1. ``aoa-vs generate`` the three regimes in light turbulence (paper sizes: structure 10 x 90 s,
   estimation 30 x 90 s, validation 28 x 100 s) and the validation-only moderate and severe
   turbulence campaigns;
2. ``aoa-vs fit`` one FP-NARX virtual sensor per regime on the light-turbulence data;
3. assess them (with the baselines) on light turbulence (main rows) and on moderate and severe
   turbulence (extra rows), writing the report directory;
4. print and write the table (``RESULTS/paper.md`` and ``RESULTS/paper.json``) next to the
   paper's result (PSE <= 1.1 deg) and our goal (PSE <= 0.5 deg and MSE <= 0.08 deg on the
   validation flights, against the true AoA), with diagnostics of what limits the error.

Usage: ``python -m aoa_vs.assess.paper --out out/paper [--jobs 2] [--fit-config FIT.toml]``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click
import numpy as np

from ..errors import AoaVsError, ConfigError
from ..fileio import write_text_atomic
from .metrics import band_rms
from .validate import (
    GOAL_MSE_DEG,
    GOAL_PSE_DEG,
    PAPER_PSE_DEG,
    VS,
    VS_NOISE_FREE,
    Assessment,
    _umask,
    assess,
    noise_free_view,
    write_report,
)

REGIMES = ("landing", "takeoff", "clean")
TURBULENCE = ("moderate", "severe")


def machine() -> str:
    """One line naming the machine the run took place on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, " \
           f"Python {platform.python_version()}"


def _run(args: Sequence[str], log) -> float:
    """Run one ``aoa-vs`` command; return its wall time. A failure stops the experiment."""
    cmd = [sys.executable, "-m", "aoa_vs", *map(str, args)]
    log(f"$ aoa-vs {' '.join(map(str, args))}")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    dt = time.perf_counter() - t0
    tail = proc.stdout.strip().splitlines()[-12:]
    for line in tail:
        log(f"    {line}")
    if proc.returncode != 0:
        raise AoaVsError(f"'aoa-vs {args[0]}' failed (exit {proc.returncode}): "
                         + (tail[-1] if tail else "no output"))
    log(f"    ({dt:.1f} s)")
    return dt


def scenario_files(scenarios: Path, regimes: Sequence[str], level: str | None) -> list[Path]:
    names = [f"{r}.toml" if level is None else f"{r}-{level}.toml" for r in regimes]
    paths = [scenarios / n for n in names]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise ConfigError(f"scenario file(s) missing: {', '.join(missing)}")
    return paths


# ----------------------------------------------------------------------------- diagnostics


def diagnostics(a: Assessment) -> dict[str, Any]:
    """What limits the error, per regime, on the main data set's validation flights.

    - the noise-free-input rerun (sensor noise share of the error);
    - the per-flight bias spread and its trend with gross weight (weight unknown to the sensor);
    - the error RMS in frequency bands (slow bias vs. turbulence-band and high-frequency error);
    - where the peak error sits (AoA, airspeed, time) on the worst flight.
    """
    out: dict[str, Any] = {}
    bands = [(0.0, 0.1), (0.1, 0.5), (0.5, 2.0), (2.0, 1e9)]
    for regime in a.regimes:
        sel = a.select(dataset=a.main_label, regime=regime, split="validation")
        if not sel:
            continue
        d: dict[str, Any] = {}
        vs = [r.metrics[VS] for r in sel]
        if all(VS_NOISE_FREE in r.metrics for r in sel):
            nf = [r.metrics[VS_NOISE_FREE] for r in sel]
            d["noise_free_inputs"] = {
                "max_mean_abs_error_deg": max(m.mean_abs_error_deg for m in nf),
                "max_peak_abs_error_deg": max(m.peak_abs_error_deg for m in nf),
            }
        bias = np.array([m.bias_deg for m in vs])
        d["flight_bias_deg"] = {"min": float(bias.min()), "max": float(bias.max()),
                                "std": float(bias.std())}
        w = [r.flight.meta.conditions.get("gross_weight_lbs") for r in sel]
        if all(isinstance(x, int | float) for x in w) and np.ptp(w) > 0:
            w = np.asarray(w, float)
            slope, icpt = np.polyfit(w / 1000.0, bias, 1)
            resid = bias - (slope * w / 1000.0 + icpt)
            d["bias_vs_weight"] = {
                "slope_deg_per_klbs": float(slope),
                "correlation": float(np.corrcoef(w, bias)[0, 1]),
                "bias_std_after_weight_trend_deg": float(resid.std()),
            }
        rate = sel[0].flight.meta.sample_rate_hz
        per = np.array([band_rms(r.error(), rate, bands) for r in sel])
        names = [f"{lo:g}-{hi:g} Hz" if hi < 1e8 else f">{lo:g} Hz" for lo, hi in bands]
        d["error_rms_by_band_deg"] = {
            n: float(np.sqrt(np.mean(per[:, i] ** 2))) for i, n in enumerate(names)
        }
        worst = max(sel, key=lambda r: r.metrics[VS].peak_abs_error_deg)
        k = int(np.argmax(np.abs(worst.error())))
        d["worst_flight"] = {
            "flight_id": worst.flight_id,
            "peak_abs_error_deg": worst.metrics[VS].peak_abs_error_deg,
            "at_time_s": float(worst.time_s[k]),
            "alpha_true_deg": float(worst.column("alpha_true_deg")[k]),
            "tas_kt": float(worst.column("tas_kt")[k]) if "tas_kt" in worst.flight.data else None,
            "conditions": {k2: v for k2, v in worst.flight.meta.conditions.items()
                           if isinstance(v, int | float | str)},
        }
        d["one_input_noise_free"] = one_input_noise_free(a, regime, sel)
        peaks = np.array([m.peak_abs_error_deg for m in vs])
        d["flights_over_goal_pse"] = int((peaks > GOAL_PSE_DEG).sum())
        out[regime] = d
    return out


def one_input_noise_free(a: Assessment, regime: str, sel) -> dict[str, dict[str, float]]:
    """MSE/PSE with one measured input at a time replaced by its noise-free value.

    Tells which sensor's errors (bias, noise, lag, quantisation) limit the virtual sensor.
    """
    model = a.predictors.get(regime)
    if model is None:
        return {}
    out = {}
    for col in model.required_columns_:
        if col == model.target_:
            continue
        views = [noise_free_view(r.flight, [col]) for r in sel]
        if any(v is None for v in views):
            continue
        mae, peak = [], []
        for r, v in zip(sel, views, strict=True):
            e = r.target - np.asarray(model.simulate(v))[r.start - model.max_lag_:]
            mae.append(float(np.mean(np.abs(e))))
            peak.append(float(np.max(np.abs(e))))
        out[col] = {"max_mean_abs_error_deg": max(mae), "max_peak_abs_error_deg": max(peak)}
    return out


# ----------------------------------------------------------------------------- the table


def _fmt(v: float | None, nd: int = 3) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def markdown_table(summary: dict[str, Any], diag: dict[str, Any], timing: dict[str, float],
                   host: str) -> str:
    """The Figure-6-style table with the paper's result and our goal, plus extra rows."""
    main = summary["main_dataset"]
    lines = [
        f"# The paper's experiment (`make paper`): errors against the "
        f"{summary['target_description']}",
        "",
        "MSE = max over flights of mean |e| (eq. 21); PSE = max over flights and time of |e| "
        "(eq. 22); degrees. Paper: PSE <= 1.1 deg on all flights of all regimes. "
        f"Goal: validation PSE <= {GOAL_PSE_DEG} and MSE <= {GOAL_MSE_DEG} deg.",
        "",
        "| regime | split | flights | max MSE | max PSE | RMS | bias | AoA range | paper "
        "(PSE <= 1.1) | goal |",
        "|---|---|---:|---:|---:|---:|---:|---:|:---:|:---:|",
    ]
    for row in summary["rows"]:
        if row["dataset"] != main or row["estimator"] != VS:
            continue
        pse, mse = row["max_peak_abs_error_deg"], row["max_mean_abs_error_deg"]
        goal = "-" if row["split"] != "validation" else (
            "met" if pse <= GOAL_PSE_DEG and mse <= GOAL_MSE_DEG else "not met")
        lines.append(
            f"| {row['regime']} | {row['split']} | {row['n_flights']} | {_fmt(mse)} | "
            f"{_fmt(pse)} | {_fmt(row['rms_error_deg'])} | {_fmt(row['bias_deg'])} | "
            f"{_fmt(row['alpha_range_deg'], 1)} | {'yes' if pse <= PAPER_PSE_DEG else 'no'} | "
            f"{goal} |"
        )
    extra = [r for r in summary["rows"] if r["dataset"] != main and r["estimator"] == VS]
    if extra:
        lines += ["", "Same models (trained in light turbulence) on other turbulence levels:", "",
                  "| turbulence | regime | split | flights | max MSE | max PSE | RMS | bias |",
                  "|---|---|---|---:|---:|---:|---:|---:|"]
        for r in extra:
            lines.append(f"| {r['dataset']} | {r['regime']} | {r['split']} | {r['n_flights']} | "
                         f"{_fmt(r['max_mean_abs_error_deg'])} | "
                         f"{_fmt(r['max_peak_abs_error_deg'])} | {_fmt(r['rms_error_deg'])} | "
                         f"{_fmt(r['bias_deg'])} |")
    base = [r for r in summary["rows"] if r["dataset"] == main and r["split"] == "validation"]
    if len({r["estimator"] for r in base}) > 1:
        lines += ["", "Validation flights, every estimator (baselines fitted on the same "
                      "training flights):", "",
                  "| regime | estimator | max MSE | max PSE | RMS | bias |",
                  "|---|---|---:|---:|---:|---:|"]
        for r in base:
            lines.append(f"| {r['regime']} | {r['label']} | {_fmt(r['max_mean_abs_error_deg'])} "
                         f"| {_fmt(r['max_peak_abs_error_deg'])} | {_fmt(r['rms_error_deg'])} | "
                         f"{_fmt(r['bias_deg'])} |")
    if diag:
        lines += ["", "What limits the error (validation flights):", "",
                  "| regime | noise-free inputs MSE / PSE | flight bias range | bias vs weight "
                  "(deg/klbs, r) | error RMS by band | worst flight |",
                  "|---|---|---|---|---|---|"]
        for regime, d in diag.items():
            nf = d.get("noise_free_inputs")
            bw = d.get("bias_vs_weight")
            fb = d["flight_bias_deg"]
            bands = ", ".join(f"{k} {v:.3f}" for k, v in d["error_rms_by_band_deg"].items())
            w = d["worst_flight"]
            lines.append(
                f"| {regime} | "
                + (f"{_fmt(nf['max_mean_abs_error_deg'])} / {_fmt(nf['max_peak_abs_error_deg'])}"
                   if nf else "-")
                + f" | {fb['min']:+.3f} .. {fb['max']:+.3f} | "
                + (f"{bw['slope_deg_per_klbs']:+.4f}, {bw['correlation']:+.2f}" if bw else "-")
                + f" | {bands} | {w['flight_id']}: {w['peak_abs_error_deg']:.3f} at "
                  f"t={w['at_time_s']:.1f} s, AoA {w['alpha_true_deg']:.1f} deg |"
            )
    sens = {r: d["one_input_noise_free"] for r, d in diag.items() if d.get("one_input_noise_free")}
    if sens:
        cols = list(dict.fromkeys(c for v in sens.values() for c in v))
        lines += ["", "Validation max MSE / PSE with ONE input made noise-free (which sensor "
                      "limits the error):", "",
                  "| regime | " + " | ".join(cols) + " |",
                  "|---|" + "---|" * len(cols)]
        for regime, v in sens.items():
            cells = [f"{_fmt(v[c]['max_mean_abs_error_deg'])} / "
                     f"{_fmt(v[c]['max_peak_abs_error_deg'])}" if c in v else "-" for c in cols]
            lines.append(f"| {regime} | " + " | ".join(cells) + " |")
    if summary["notes"]:
        lines += ["", "Notes: " + "; ".join(summary["notes"])]
    total = sum(timing.values())
    parts = ", ".join(f"{k} {v:.0f} s" for k, v in timing.items())
    lines += ["", f"Run time {total / 60:.1f} min ({parts}) on {host}.", ""]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- driver


def run_paper(
    out: Path,
    *,
    scenarios: Path = Path("scenarios"),
    results: Path = Path("bench/results"),
    jobs: int = 2,
    fit_config: Path | None = None,
    regimes: Sequence[str] = REGIMES,
    turbulence: Sequence[str] = TURBULENCE,
    reuse_data: bool = False,
    log=print,
) -> dict[str, Any]:
    """Run the whole experiment into ``out``; return the JSON written to ``results``."""
    out = Path(out)
    timing: dict[str, float] = {}
    data = {"light": out / "data" / "light", **{t: out / "data" / t for t in turbulence}}
    levels: dict[str, str | None] = {"light": None, **{t: t for t in turbulence}}
    t_gen = 0.0
    for label, root in data.items():
        files = scenario_files(scenarios, regimes, levels[label])
        if reuse_data and (root / "manifest.parquet").is_file():
            log(f"reusing {root}")
            continue
        t_gen += _run(["generate", *files, "--out", root, "--jobs", jobs], log)
    timing["generate"] = t_gen
    models_dir = out / "models"
    fit_args = ["fit", data["light"], "--out", models_dir]
    if fit_config is not None:
        fit_args += ["--config", fit_config]
    timing["fit"] = _run(fit_args, log)
    model_paths = [models_dir / f"{r}.json" for r in regimes]
    t0 = time.perf_counter()
    a = assess(model_paths, data["light"], extra_data={t: data[t] for t in turbulence},
               main_label="light")
    summary = write_report(a, out / "report")
    diag = diagnostics(a)
    timing["validate"] = time.perf_counter() - t0
    host = machine()
    table = markdown_table(summary, diag, timing, host)
    payload = {
        "rows": summary["rows"],
        "regimes": summary["regimes"],
        "extra": summary["extra"],
        "goal": summary["goal"],
        "paper_pse_deg": PAPER_PSE_DEG,
        "diagnostics": diag,
        "models": summary["models"],
        "timing_s": timing,
        "machine": host,
        "fit_config": str(fit_config) if fit_config else "default",
        "report": str(out / "report" / "report.html"),
    }
    for name, text in (("paper.md", table), ("paper.json", json.dumps(payload, indent=2) + "\n")):
        write_text_atomic(results / name, text)
        # mkstemp creates the file 0600; results are committed and shared like any other file.
        os.chmod(results / name, 0o666 & ~_umask())
    payload["table_md"] = table
    log(f"report: {out / 'report' / 'report.html'}; table: {results / 'paper.md'}")
    return payload


@click.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default="out/paper",
              show_default=True)
@click.option("--scenarios", type=click.Path(file_okay=False, path_type=Path),
              default="scenarios", show_default=True)
@click.option("--results", type=click.Path(file_okay=False, path_type=Path),
              default="bench/results", show_default=True)
@click.option("--jobs", type=int, default=2, show_default=True)
@click.option("--fit-config", type=click.Path(dir_okay=False, path_type=Path), default=None)
@click.option("--regimes", default=",".join(REGIMES), show_default=True)
@click.option("--reuse-data/--regenerate", default=False, show_default=True,
              help="Keep existing generated data sets under OUT/data.")
def main(out, scenarios, results, jobs, fit_config, regimes, reuse_data) -> None:
    """Reproduce the paper's experiment and write the Figure-6-style table."""
    regs = tuple(r.strip() for r in regimes.split(",") if r.strip())
    bad = [r for r in regs if r not in REGIMES]
    if bad:
        raise ConfigError(f"--regimes: unknown regime(s) {', '.join(bad)}")
    try:
        payload = run_paper(out, scenarios=scenarios, results=results, jobs=jobs,
                            fit_config=fit_config, regimes=regs, reuse_data=reuse_data,
                            log=lambda m: click.echo(m, err=True))
    except AoaVsError as exc:
        click.echo(f"aoa-vs paper: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    click.echo(payload["table_md"])


if __name__ == "__main__":  # pragma: no cover
    main()
