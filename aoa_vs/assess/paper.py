"""``make paper``: the paper's experiment end to end, over several seeds, ending with a
Figure-6-style table.

Steps, for each seed:

1. generate the three regimes in light turbulence (paper sizes: structure 10 x 90 s,
   estimation 30 x 90 s, validation 28 x 100 s) and the validation-only moderate and severe
   turbulence campaigns (``aoa_vs.flightgen.campaign.run_campaign``, what ``aoa-vs generate``
   runs); every seed's campaigns share one process pool (``--jobs``);
2. fit one FP-NARX virtual sensor per regime on the light-turbulence data (``fit_dataset``,
   what ``aoa-vs fit`` runs);
3. assess them (with the baselines) on light turbulence (main rows) and on moderate and severe
   turbulence (extra rows), writing the seed's report directory; seeds are fitted and
   assessed side by side on ``--jobs`` processes;
4. write the table (``RESULTS/paper.md`` and ``RESULTS/paper.json``) next to the paper's result
   (PSE <= 1.1 deg) and our goal (PSE <= 0.5 deg and MSE <= 0.08 deg on the validation flights,
   against the true AoA), with diagnostics of what limits the error.

Seeds (the team's rule, :mod:`aoa_vs.assess.seeds`): ``--seeds N`` (default 5) runs N independent
repetitions with every scenario file's seed moved by ``10000 k``, k = 1..N (the REPORTED
seeds: landing 10101, 20101, ...), into ``OUT/seed-k<k>/{data,models,report}``; the table gives
per regime and estimator the median and the worst seed of max MSE and max PSE, ``paper.json``
every seed's rows (``runs``), the aggregate (``aggregate``) and the seeds flown (``seeds``).
``--seed-step 1000`` gives the development seeds instead (for design work: the README quotes
REPORTED seeds only). ``--seeds 0`` runs the scenario files' own seeds once, into
``OUT/{data,models,report}``, with the single-run table of before.

Usage: ``python -m aoa_vs.assess.paper --out out/paper [--seeds 5] [--seed-step 10000]
[--jobs 2] [--fit-config FIT.toml]``.

``--aircraft NAME`` (default ``rj90``, the project aircraft) runs the same experiment on another
aircraft description: the light-turbulence campaigns come from ``scenarios/NAME-<regime>.toml``,
the moderate/severe ones from ``scenarios/NAME-<regime>-<level>.toml`` when they exist (a level
without any such file is skipped), and the tables go to ``RESULTS/paper-NAME.md/.json``
(``make paper-aircraft AIRCRAFT=NAME``), over seeds as above.
"""

from __future__ import annotations

import contextlib
import os
import platform
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import click
import numpy as np

from ..errors import AoaVsError, ConfigError
from ..fileio import json_text, write_text_atomic
from .assessment import GOAL_MSE_DEG, GOAL_PSE_DEG, PAPER_PSE_DEG, VS, assess
from .diagnostics import limit_tables
from .seeds import DEVELOPMENT_STEP, REPORTED_STEP, step_offset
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


# ----------------------------------------------------------------------------- seeds

METRICS = ("max_mean_abs_error_deg", "max_peak_abs_error_deg")


@dataclass(frozen=True)
class SeedRun:
    """One independent repetition: every campaign with its seed moved by ``offset``.

    ``k = 0`` is the scenario files' own seeds (the single run, written as before the
    seeds option existed: ``OUT/data``, ``OUT/models``, ``OUT/report``); ``k >= 1`` lives in
    ``OUT/seed-k<k>/``.
    """

    k: int
    offset: int
    root: Path


def seed_runs(out: Path, seeds: int, step: int = REPORTED_STEP) -> list[SeedRun]:
    """``seeds = 0``: the files' own seeds; else k = 1..seeds with offset ``step * k``
    (:func:`~aoa_vs.assess.seeds.step_offset`: at the development step, k = 10, 20, ... are
    REPORTED seeds and refused)."""
    if seeds < 0 or step < 1:
        raise ConfigError(f"--seeds {seeds} / --seed-step {step}: need seeds >= 0, step >= 1")
    if seeds == 0:
        return [SeedRun(0, 0, Path(out))]
    try:
        return [SeedRun(k, step_offset(step, k), Path(out) / f"seed-k{k}")
                for k in range(1, seeds + 1)]
    except ConfigError as exc:
        raise ConfigError(f"--seeds {seeds} / --seed-step {step}: {exc}") from None


def seeded(paths: Sequence[Path], offset: int) -> list[Any]:
    """The scenarios of ``paths`` with every seed moved by ``offset`` (loaded and checked)."""
    from ..flightgen.scenario import load_scenario

    return [replace(sc, seed=sc.seed + offset) for sc in map(load_scenario, paths)]


def aggregate(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (dataset, regime, split, estimator) row of the runs: the median and the worst (the
    largest) over seeds of max MSE and max PSE, and the ``k`` of the worst seed."""
    groups: dict[tuple[str, str, str, str], list[tuple[int, Mapping[str, Any]]]] = {}
    for run in runs:
        for row in run["rows"]:
            key = (row["dataset"], row["regime"], row["split"], row["estimator"])
            groups.setdefault(key, []).append((run["k"], row))
    out = []
    for (dataset, regime, split, estimator), items in groups.items():
        entry: dict[str, Any] = {"dataset": dataset, "regime": regime, "split": split,
                                 "estimator": estimator, "label": items[0][1]["label"],
                                 "n_seeds": len(items),
                                 "n_flights": [row["n_flights"] for _, row in items]}
        for metric in METRICS:
            vals = np.array([row[metric] for _, row in items], dtype=float)
            worst = int(np.argmax(vals))
            entry[metric] = {"median": float(np.median(vals)), "worst": float(vals[worst]),
                             "worst_k": items[worst][0]}
        out.append(entry)
    return out


#: The calibrated sensor's estimator key in validate's rows (the samples after the window).
VS_CAL = "fp-narx-cal"
#: The paper's Table-1 configuration, fitted on the same flights (a study row of validate).
TABLE1 = "table1"
#: Issue 11's goals over seeds, validation flights in light turbulence: the uncalibrated
#: sensor's worst-seed max PSE within the paper's bar; the calibrated one's (after the window).
CAL_GOAL_PSE_DEG = 0.5
CAL_GOAL_MSE_DEG = 0.10
#: What the goals table shows, in order: estimator key, label, (max MSE, max PSE) goal or None.
GOAL_ROWS = (
    (VS, "uncalibrated (fp-narx)", (None, PAPER_PSE_DEG)),
    (VS_CAL, "in-flight calibrated (fp-narx-cal)", (CAL_GOAL_MSE_DEG, CAL_GOAL_PSE_DEG)),
    (TABLE1, "paper Table-1 configuration (table1)", None),
)


def goal_table(agg: Sequence[Mapping[str, Any]], main: str,
               regimes: Sequence[str]) -> list[dict[str, Any]]:
    """Per regime and :data:`GOAL_ROWS` estimator, the validation flights of the main
    (light-turbulence) data set: median and worst seed of max MSE and max PSE and whether the
    worst seed meets the goal. An estimator absent from every seed's rows (e.g. the calibrated
    sensor of a model without a ``[calibration]`` table, or before validate reports it) gets
    ``available = False``."""
    out = []
    for regime in regimes:
        for key, label, goal in GOAL_ROWS:
            e = next((x for x in agg if x["dataset"] == main and x["regime"] == regime
                      and x["split"] == "validation" and x["estimator"] == key), None)
            row: dict[str, Any] = {"regime": regime, "estimator": key, "label": label,
                                   "available": e is not None}
            if e is not None:
                row |= {m: e[m] for m in METRICS} | {"n_seeds": e["n_seeds"]}
                if goal is not None:
                    mse_goal, pse_goal = goal
                    row["goal"] = {"max_mean_abs_error_deg": mse_goal,
                                   "max_peak_abs_error_deg": pse_goal}
                    row["met"] = all(lim is None or e[m]["worst"] <= lim
                                     for m, lim in zip(METRICS, goal, strict=True))
            out.append(row)
    return out


def goal_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The goals table of :func:`goal_table` (``not available`` for a missing estimator)."""
    lines = ["| regime | sensor | max MSE median | max MSE worst | max PSE median | "
             "max PSE worst | goal (worst seed) | met |",
             "|---|---|---:|---:|---:|---:|---|:---:|"]
    for r in rows:
        if not r["available"]:
            lines.append(f"| {r['regime']} | {r['label']} | not available | | | | | |")
            continue
        m, p = (r[k] for k in METRICS)
        goal = r.get("goal")
        text = "-" if goal is None else " and ".join(
            f"{name} <= {goal[k]}" for k, name in zip(METRICS, ("MSE", "PSE"), strict=True)
            if goal[k] is not None)
        met = "-" if goal is None else ("yes" if r["met"] else "no")
        lines.append(f"| {r['regime']} | {r['label']} | {_fmt(m['median'])} | "
                     f"{_fmt(m['worst'])} (k={m['worst_k']}) | {_fmt(p['median'])} | "
                     f"{_fmt(p['worst'])} (k={p['worst_k']}) | {text} | {met} |")
    return lines


# ----------------------------------------------------------------------------- driver


def _fit_and_assess(run: SeedRun, regimes: Sequence[str], turbulence: Sequence[str],
                    fit_config: Path | None, executor: Any = None) -> dict[str, Any]:
    """Fit and assess one seed's campaigns (a process-pool task, or in this process mapping
    its flights over ``executor``); return its summary."""
    from ..ident import FitConfig, fit_dataset

    t0 = time.perf_counter()
    cfg = FitConfig.from_toml(fit_config) if fit_config is not None else FitConfig()
    data = run.root / "data"
    models = []
    for regime in regimes:
        model = fit_dataset(data / "light", regime, cfg, executor=executor)
        models.append(model.save(run.root / "models" / f"{regime}.json"))
    t_fit = time.perf_counter() - t0
    a = assess(models, data / "light", extra_data={t: data / t for t in turbulence},
               main_label="light", studies=True, executor=executor)
    summary = write_report(a, run.root / "report", executor=executor)
    return {"summary": summary, "timing_s": {"fit": t_fit,
                                             "validate": time.perf_counter() - t0 - t_fit}}


def generate_seeds(runs: Sequence[SeedRun], campaigns: Mapping[str, Sequence[Path]],
                   jobs: int, reuse_data: bool, log,
                   failed: dict[tuple[int, str], str] | None = None) -> dict[int, float]:
    """Fly every seed's campaigns (label -> scenario files, into ``<run root>/data/<label>``)
    on one process pool: the campaigns queue side by side, so the pool never idles at a
    campaign's tail. Return the wall time spent per seed (s).

    A validation-only campaign (any label but ``light``) that cannot be flown (e.g. a flight
    whose every draw stalls in severe turbulence) is recorded in ``failed`` ((k, label) ->
    the error) and its rows left out of that seed; without ``failed``, or for ``light``, the
    error stops the experiment."""
    from ..flightgen.campaign import campaign_flown, run_campaign

    todo = []
    for run in runs:
        for label, files in campaigns.items():
            root = run.root / "data" / label
            scs = seeded(files, run.offset)
            if reuse_data and campaign_flown(scs, root):
                log(f"k={run.k}: reusing {root}")
                continue
            todo.append((run, label, scs, root))
    spent = {run.k: 0.0 for run in runs}
    if not todo:
        return spent

    def fly(item: tuple[SeedRun, str, list[Any], Path]) -> None:
        run, label, scs, root = item
        try:
            # The folder is this experiment's own: flights of another version of the scenario
            # or aircraft there are stale and replaced (force), not a reason to stop.
            summary = run_campaign(scs, root, executor=pool, force=True)
        except AoaVsError as exc:
            if failed is None or label == "light":
                raise
            failed[(run.k, label)] = str(exc)
            log(f"k={run.k}: {label} campaign not flown, its rows left out: {exc}")
            return
        spent[run.k] += summary.wall_s
        log(f"k={run.k}: generated {label} ({', '.join(f'{s.name} {s.seed}' for s in scs)}): "
            f"{summary.generated} flight(s), {summary.rejected} rejected and replaced, "
            f"{summary.wall_s:.0f} s")

    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool, \
            ThreadPoolExecutor(max_workers=len(todo)) as threads:
        list(threads.map(fly, todo))
    return spent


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
    seeds: int = 0,
    seed_step: int = REPORTED_STEP,
    log=print,
) -> dict[str, Any]:
    """Run the whole experiment into ``out``; return the JSON written to ``results``.

    ``seeds = 0`` runs the scenario files' own seeds once (the single-run table); ``seeds = N``
    runs N independent repetitions, scenario seed + ``seed_step`` k (k = 1..N), and reports the
    median and worst seed of every row, with each seed's rows (:func:`aggregate`).
    """
    out = Path(out)
    runs = seed_runs(out, seeds, seed_step)
    light = scenario_files(scenarios, regimes, None, aircraft)  # refuse before any campaign runs
    kept = turbulence_levels(scenarios, regimes, turbulence, aircraft)
    for t in turbulence:
        if t not in kept:
            log(f"no {aircraft} scenario files for {t} turbulence: skipped")
    turbulence = kept
    campaigns = {"light": light,
                 **{t: scenario_files(scenarios, regimes, t, aircraft) for t in turbulence}}
    for run in runs:
        seeded([p for files in campaigns.values() for p in files], run.offset)  # all load
    if fit_config is not None:
        from ..ident import FitConfig

        FitConfig.from_toml(fit_config)
    t0 = time.perf_counter()
    log(f"generating {len(runs)} seed(s) x {sum(map(len, campaigns.values()))} campaign(s) "
        f"on {jobs} job(s)")
    failed: dict[tuple[int, str], str] = {}
    t_gen = generate_seeds(runs, campaigns, jobs, reuse_data, log, failed)
    levels = {run.k: [t for t in turbulence if (run.k, t) not in failed] for run in runs}
    wall_gen = time.perf_counter() - t0
    log(f"generated in {wall_gen:.0f} s; fitting and assessing {len(runs)} seed(s)")
    done: dict[int, dict[str, Any]] = {}
    workers = max(1, min(jobs, len(runs)))
    if workers == 1:  # one seed: its flights, not the seeds, share the jobs
        with (ProcessPoolExecutor(max_workers=jobs) if jobs > 1
              else contextlib.nullcontext()) as pool:
            for run in runs:
                done[run.k] = _fit_and_assess(run, regimes, levels[run.k], fit_config, pool)
                log(f"k={run.k}: fitted and assessed in "
                    f"{sum(done[run.k]['timing_s'].values()):.0f} s")
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(_fit_and_assess, run, regimes, levels[run.k], fit_config): run
                    for run in runs}
            for fut in as_completed(futs):
                run = futs[fut]
                done[run.k] = fut.result()
                log(f"k={run.k}: fitted and assessed in "
                    f"{sum(done[run.k]['timing_s'].values()):.0f} s")
    host = machine()
    payload: dict[str, Any] = {} if aircraft == DEFAULT_AIRCRAFT else {"aircraft": aircraft}
    stem = results_stem(aircraft)
    if seeds == 0:
        res = done[0]
        summary = res["summary"]
        timing = {"generate": t_gen[0], **res["timing_s"]}
        table = markdown_table(summary, summary["diagnostics"], timing, host, aircraft)
        payload |= _run_payload(summary) | {
            "paper_pse_deg": PAPER_PSE_DEG, "timing_s": timing, "machine": host,
            "fit_config": str(fit_config) if fit_config else "default",
            "report": str(out / "report" / "report.html")}
    else:
        run_rows = []
        for run in runs:
            summary = done[run.k]["summary"]
            run_rows.append({
                "k": run.k, "offset": run.offset,
                "seeds": {sc.name: sc.seed for files in campaigns.values()
                          for sc in seeded(files, run.offset)},
                **_run_payload(summary), "notes": summary["notes"],
                "timing_s": {"generate": t_gen[run.k], **done[run.k]["timing_s"]},
                "report": str(run.root / "report" / "report.html")})
        total = time.perf_counter() - t0
        first = done[runs[0].k]["summary"]
        payload |= {
            "seeds": {"rule": f"scenario seed + {seed_step} k", "step": seed_step,
                      "k": [run.k for run in runs], "reported": seed_step == REPORTED_STEP,
                      "light": {sc.name: [r["seeds"][sc.name] for r in run_rows]
                                for sc in seeded(light, 0)}},
            "aggregate": aggregate(run_rows),
            "goals": goal_table(aggregate(run_rows), first["main_dataset"],
                                list(first["regimes"])),
            "regimes": list(first["regimes"]), "goal": first["goal"],
            "paper_pse_deg": PAPER_PSE_DEG,
            "runs": run_rows,
            "timing_s": {"total": total, "generate_wall": wall_gen,
                         "per_seed": total / len(runs)},
            "machine": host, "fit_config": str(fit_config) if fit_config else "default",
            "campaigns_not_flown": [{"k": k, "dataset": label, "error": err}
                                    for (k, label), err in sorted(failed.items())],
        }
        table = markdown_seeds(payload, first, aircraft)
    for name, text in ((f"{stem}.md", table), (f"{stem}.json", json_text(payload))):
        write_text_atomic(results / name, text)
    payload["table_md"] = table
    log(f"table: {results / f'{stem}.md'}")
    return payload


def _run_payload(summary: Mapping[str, Any]) -> dict[str, Any]:
    """What paper.json keeps of one run's summary."""
    return {"rows": summary["rows"], "regimes": summary["regimes"], "extra": summary["extra"],
            "goal": summary["goal"], "diagnostics": summary["diagnostics"],
            "models": summary["models"],
            # validate's in-flight calibration counts (calibrated / refused / frozen), if any
            "calibration": (summary.get("calibration") or {}).get("per_regime")}


def markdown_seeds(payload: Mapping[str, Any], first: Mapping[str, Any],
                   aircraft: str = DEFAULT_AIRCRAFT) -> str:
    """The multi-seed table: median and worst seed of every row, then each seed's."""
    agg, runs, sd = payload["aggregate"], payload["runs"], payload["seeds"]
    n = len(runs)
    main = first["main_dataset"]
    where = "`make paper`" if aircraft == DEFAULT_AIRCRAFT else \
        f"on the {aircraft}, `make paper-aircraft AIRCRAFT={aircraft}`"
    kind = "REPORTED" if sd["reported"] else "development"
    seeds = "; ".join(f"{name} {', '.join(map(str, ks))}" for name, ks in sd["light"].items())
    lines = [
        f"# The paper's experiment ({where}, {n} seeds): errors against the "
        f"{first['target_description']}",
        "",
        f"Seeds: {sd['rule']}, k = {', '.join(map(str, sd['k']))} ({kind} seeds): {seeds} "
        "(the moderate/severe campaigns move with their light one). Each seed is a new "
        "campaign, fit and validation. MSE = max over flights of mean |e| (eq. 21); PSE = max "
        "over flights and time of |e| (eq. 22); degrees; median and worst (largest) over the "
        "seeds, the worst seed's k in brackets. Paper: PSE <= 1.1 deg on all flights of all "
        f"regimes. Goal: validation PSE <= {GOAL_PSE_DEG} and MSE <= {GOAL_MSE_DEG} deg.",
        "",
        "| regime | split | flights | max MSE median | max MSE worst | max PSE median | "
        "max PSE worst | paper (worst PSE <= 1.1) | goal (worst seed) |",
        "|---|---|---:|---:|---:|---:|---:|:---:|:---:|",
    ]

    def cell(e: Mapping[str, Any], metric: str) -> tuple[str, str]:
        m = e[metric]
        return _fmt(m["median"]), f"{_fmt(m['worst'])} (k={m['worst_k']})"

    for e in agg:
        if e["dataset"] != main or e["estimator"] != VS:
            continue
        (mse_med, mse_w), (pse_med, pse_w) = (cell(e, m) for m in METRICS)
        mse, pse = (e[m]["worst"] for m in METRICS)
        goal = "-" if e["split"] != "validation" else (
            "met" if pse <= GOAL_PSE_DEG and mse <= GOAL_MSE_DEG else "not met")
        lines.append(f"| {e['regime']} | {e['split']} | {max(e['n_flights'])} | {mse_med} | "
                     f"{mse_w} | {pse_med} | {pse_w} | "
                     f"{'yes' if pse <= PAPER_PSE_DEG else 'no'} | {goal} |")
    lines += ["", "Goals over the seeds (issue 11), validation flights, light turbulence; the "
              "calibrated sensor on the samples after its calibration window, flights where "
              "it refused to calibrate left out:", "", *goal_markdown(payload["goals"])]
    lines += ["", "Each seed, validation flights, FP-NARX virtual sensor (max MSE / max PSE):",
              "", "| regime | " + " | ".join(f"k={r['k']}" for r in runs) + " |",
              "|---|" + "---:|" * n]
    lines += _per_seed_rows(runs, payload["regimes"], main, VS)
    if any(g["estimator"] == VS_CAL and g["available"] for g in payload["goals"]):
        lines += ["", "Each seed, validation flights, in-flight calibrated sensor after the "
                      "window (max MSE / max PSE; flights refused by the calibration):", "",
                  "| regime | " + " | ".join(f"k={r['k']}" for r in runs) + " |",
                  "|---|" + "---:|" * n]
        lines += _per_seed_rows(runs, payload["regimes"], main, VS_CAL)
    extra = [e for e in agg if e["dataset"] != main and e["estimator"] == VS]
    if extra:
        lines += ["", "Same models (trained in light turbulence) on other turbulence levels:",
                  "", "| turbulence | regime | split | max MSE median | max MSE worst | "
                  "max PSE median | max PSE worst |", "|---|---|---|---:|---:|---:|---:|"]
        for e in extra:
            (a, b), (c, d) = (cell(e, m) for m in METRICS)
            lines.append(f"| {e['dataset']} | {e['regime']} | {e['split']} | {a} | {b} | {c} | "
                         f"{d} |")
    base = [e for e in agg if e["dataset"] == main and e["split"] == "validation"]
    if len({e["estimator"] for e in base}) > 1:
        lines += ["", "Validation flights, every estimator (baselines fitted on the same "
                      "training flights):", "",
                  "| regime | estimator | max MSE median | max MSE worst | max PSE median | "
                  "max PSE worst |", "|---|---|---:|---:|---:|---:|"]
        for e in base:
            (a, b), (c, d) = (cell(e, m) for m in METRICS)
            lines.append(f"| {e['regime']} | {e['label']} | {a} | {b} | {c} | {d} |")
    for title, headers, rows in limit_tables(first["diagnostics"]):
        lines += ["", f"{title} (seed k={runs[0]['k']}; every seed's in paper.json):", "",
                  "| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
    for miss in payload.get("campaigns_not_flown", []):
        lines += ["", f"Not flown: the {miss['dataset']} campaigns of seed k={miss['k']} "
                      f"(their rows are left out of that seed): {miss['error']}"]
    t = payload["timing_s"]
    lines += ["", f"Run time {t['total'] / 60:.1f} min for {n} seeds ({t['per_seed'] / 60:.1f} min "
                  f"per seed; generation of all seeds {t['generate_wall']:.0f} s on one process "
                  f"pool) on {payload['machine']}.", ""]
    return "\n".join(lines)


def _per_seed_rows(runs: Sequence[Mapping[str, Any]], regimes: Sequence[str], main: str,
                   estimator: str) -> list[str]:
    """One table line per regime: each seed's max MSE / max PSE of ``estimator`` (with the
    calibration's refusals for the calibrated sensor)."""
    lines = []
    for regime in regimes:
        vals = []
        for r in runs:
            row = next((x for x in r["rows"] if x["dataset"] == main and x["regime"] == regime
                        and x["split"] == "validation" and x["estimator"] == estimator), None)
            cell = "-" if row is None else f"{_fmt(row[METRICS[0]])} / {_fmt(row[METRICS[1]])}"
            cal = (r.get("calibration") or {}).get(regime)
            if estimator == VS_CAL and cal is not None:
                cell += f" ({cal['refused']} refused)"
            vals.append(cell)
        lines.append(f"| {regime} | " + " | ".join(vals) + " |")
    return lines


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
@click.option("--seeds", type=int, default=5, show_default=True,
              help="Independent seeds: scenario seed + STEP k (--seed-step), k = 1..N; 0 = "
                   "the scenario files' own seeds, once (the single-run table).")
@click.option("--seed-step", type=int, default=REPORTED_STEP, show_default=True,
              help=f"{REPORTED_STEP} is the REPORTED step (the seeds results quote); "
                   f"{DEVELOPMENT_STEP}: development seeds (k = 10, 20, ... refused: they are "
                   "REPORTED seeds); any other step is the user's own experiment "
                   "(aoa_vs.assess.seeds).")
@click.option("--reuse-data/--regenerate", default=False, show_default=True,
              help="Keep existing generated data sets under OUT.")
@click.option("--aircraft", default=DEFAULT_AIRCRAFT, show_default=True,
              help="Aircraft: scenario files SCENARIOS/NAME-<regime>[-<level>].toml, tables "
                   "RESULTS/paper-NAME.md/.json (the project aircraft: <regime>.toml, paper.md).")
def main(out, scenarios, results, jobs, fit_config, regimes, seeds, seed_step, reuse_data,
         aircraft) -> None:
    """Reproduce the paper's experiment over seeds and write the Figure-6-style table."""
    try:
        regs = parse_regimes(regimes)
        payload = run_paper(out, scenarios=scenarios, results=results, jobs=jobs,
                            fit_config=fit_config, regimes=regs, reuse_data=reuse_data,
                            aircraft=aircraft, seeds=seeds, seed_step=seed_step,
                            log=lambda m: click.echo(m, err=True))
    except AoaVsError as exc:
        click.echo(f"aoa-vs paper: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    click.echo(payload["table_md"])


if __name__ == "__main__":  # pragma: no cover
    main()
