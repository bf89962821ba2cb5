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

``--aircraft NAME`` (default ``rj90``, the project aircraft) runs the same experiment on another
aircraft description: the light-turbulence campaigns come from ``scenarios/NAME-<regime>.toml``,
the moderate/severe ones from ``scenarios/NAME-<regime>-<level>.toml`` when they exist (a level
without any such file is skipped), and the tables go to ``RESULTS/paper-NAME.md/.json``
(``make paper-aircraft AIRCRAFT=NAME``).
"""

from __future__ import annotations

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
from ..fileio import json_text, write_text_atomic
from .assessment import GOAL_MSE_DEG, GOAL_PSE_DEG, PAPER_PSE_DEG, VS, assess
from .diagnostics import limit_tables
from .validate import write_report

REGIMES = ("landing", "takeoff", "clean")
TURBULENCE = ("moderate", "severe")
#: The project aircraft: its scenario files carry no aircraft prefix, its tables are paper.md/json.
DEFAULT_AIRCRAFT = "rj90"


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


def parse_regimes(text: str) -> tuple[str, ...]:
    """``"landing,clean"`` -> ``("landing", "clean")``; ConfigError naming an unknown one."""
    regs = tuple(r.strip() for r in text.split(",") if r.strip())
    bad = [r for r in regs if r not in REGIMES]
    if bad:
        raise ConfigError(f"--regimes: unknown regime(s) {', '.join(bad)}")
    return regs


def run_command(args: Sequence[str], log) -> float:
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


def scenario_paths(scenarios: Path, regimes: Sequence[str], level: str | None,
                   aircraft: str = DEFAULT_AIRCRAFT) -> list[Path]:
    """Scenario file of each regime: ``<regime>[-<level>].toml``, prefixed ``<aircraft>-``
    for any aircraft but the project's."""
    prefix = "" if aircraft == DEFAULT_AIRCRAFT else f"{aircraft}-"
    return [scenarios / (f"{prefix}{r}.toml" if level is None else f"{prefix}{r}-{level}.toml")
            for r in regimes]


def scenario_files(scenarios: Path, regimes: Sequence[str], level: str | None,
                   aircraft: str = DEFAULT_AIRCRAFT) -> list[Path]:
    """:func:`scenario_paths`, each of which must exist (else :class:`ConfigError`)."""
    paths = scenario_paths(scenarios, regimes, level, aircraft)
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise ConfigError(f"scenario file(s) missing: {', '.join(missing)}")
    return paths


def turbulence_levels(scenarios: Path, regimes: Sequence[str], turbulence: Sequence[str],
                      aircraft: str = DEFAULT_AIRCRAFT) -> tuple[str, ...]:
    """The validation-only turbulence levels to run.

    The project aircraft must have every level. Another aircraft runs the levels for which it
    has scenario files; a level with no file at all is skipped, one with only some regimes'
    files is an error naming the missing ones.
    """
    if aircraft == DEFAULT_AIRCRAFT:
        return tuple(turbulence)
    return tuple(t for t in turbulence
                 if any(p.is_file() for p in scenario_paths(scenarios, regimes, t, aircraft)))


def results_stem(aircraft: str) -> str:
    """File stem of the tables: ``paper`` for the project aircraft, ``paper-<name>`` else."""
    return "paper" if aircraft == DEFAULT_AIRCRAFT else f"paper-{aircraft}"


# ----------------------------------------------------------------------------- the table


def _fmt(v: float | None, nd: int = 3) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def markdown_table(summary: dict[str, Any], diag: dict[str, Any], timing: dict[str, float],
                   host: str, aircraft: str = DEFAULT_AIRCRAFT) -> str:
    """The Figure-6-style table with the paper's result and our goal, plus extra rows."""
    main = summary["main_dataset"]
    where = "(`make paper`)" if aircraft == DEFAULT_AIRCRAFT else \
        f"on the {aircraft} (`make paper-aircraft AIRCRAFT={aircraft}`)"
    lines = [
        f"# The paper's experiment {where}: errors against the "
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
    for title, headers, rows in limit_tables(diag):
        lines += ["", title + ":", "", "| " + " | ".join(headers) + " |",
                  "|" + "---|" * len(headers)]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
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
    aircraft: str = DEFAULT_AIRCRAFT,
    log=print,
) -> dict[str, Any]:
    """Run the whole experiment into ``out``; return the JSON written to ``results``."""
    out = Path(out)
    light = scenario_files(scenarios, regimes, None, aircraft)  # refuse before any campaign runs
    kept = turbulence_levels(scenarios, regimes, turbulence, aircraft)
    for t in turbulence:
        if t not in kept:
            log(f"no {aircraft} scenario files for {t} turbulence: skipped")
    turbulence = kept
    campaigns = {"light": light,
                 **{t: scenario_files(scenarios, regimes, t, aircraft) for t in turbulence}}
    timing: dict[str, float] = {}
    data = {label: out / "data" / label for label in campaigns}
    t_gen = 0.0
    for label, root in data.items():
        files = campaigns[label]
        if reuse_data and (root / "manifest.parquet").is_file():
            log(f"reusing {root}")
            continue
        t_gen += run_command(["generate", *files, "--out", root, "--jobs", jobs], log)
    timing["generate"] = t_gen
    models_dir = out / "models"
    fit_args = ["fit", data["light"], "--out", models_dir]
    if fit_config is not None:
        fit_args += ["--config", fit_config]
    timing["fit"] = run_command(fit_args, log)
    model_paths = [models_dir / f"{r}.json" for r in regimes]
    t0 = time.perf_counter()
    a = assess(model_paths, data["light"], extra_data={t: data[t] for t in turbulence},
               main_label="light", studies=True)
    summary = write_report(a, out / "report")
    diag = summary["diagnostics"]
    timing["validate"] = time.perf_counter() - t0
    host = machine()
    table = markdown_table(summary, diag, timing, host, aircraft)
    payload: dict[str, Any] = {} if aircraft == DEFAULT_AIRCRAFT else {"aircraft": aircraft}
    payload |= {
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
    stem = results_stem(aircraft)
    for name, text in ((f"{stem}.md", table), (f"{stem}.json", json_text(payload))):
        write_text_atomic(results / name, text)
    payload["table_md"] = table
    log(f"report: {out / 'report' / 'report.html'}; table: {results / f'{stem}.md'}")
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
@click.option("--aircraft", default=DEFAULT_AIRCRAFT, show_default=True,
              help="Aircraft: scenario files SCENARIOS/NAME-<regime>[-<level>].toml, tables "
                   "RESULTS/paper-NAME.md/.json (the project aircraft: <regime>.toml, paper.md).")
def main(out, scenarios, results, jobs, fit_config, regimes, reuse_data, aircraft) -> None:
    """Reproduce the paper's experiment and write the Figure-6-style table."""
    try:
        regs = parse_regimes(regimes)
        payload = run_paper(out, scenarios=scenarios, results=results, jobs=jobs,
                            fit_config=fit_config, regimes=regs, reuse_data=reuse_data,
                            aircraft=aircraft, log=lambda m: click.echo(m, err=True))
    except AoaVsError as exc:
        click.echo(f"aoa-vs paper: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    click.echo(payload["table_md"])


if __name__ == "__main__":  # pragma: no cover
    main()
