"""Benchmark of ``make paper`` for one seed: whole-process wall time and the share of each stage.

``python -m aoa_vs.assess.paper --seeds 0`` (the scenario files' own seeds, the single-run
table; ``--seeds 1`` the first REPORTED seed) is run as its own process, from interpreter start
to exit, into a temporary directory (``--results`` there too: ``bench/results/paper.*`` stay
the paper driver's). The driver is not edited: the stage times come from its own
``timing_s`` (generate, fit, validate) and, inside validate, from timers wrapped around
:func:`aoa_vs.assess.assessment.assess` (gather, baselines, simulations, metrics),
:func:`aoa_vs.assess.diagnostics.diagnostics` and :func:`aoa_vs.assess.report.write_figures`
by a small launcher (``--child``) that then calls
the driver's ``main``. What is left (interpreter start, imports, scenario checks, the table)
is "other". The machine is shared: ``--repeats`` runs, the median and the worst (slowest) of
each quantity, and the load average around each run.

The floor: the bare JSBSim stepping (``bench_generate.bare_flight``: the trimmed aircraft, the
turbulence, ``fdm.run()`` for the flight's whole simulated time, nothing else) of every flight
the run generates, one full-length draw each (the redraws of rejected draws come on top),
summed CPU over the cores. Generation cannot take less wall time than that, whatever the
loop around JSBSim costs; with the measured fit, validate and other stages it bounds the
whole command from below. Writes bench/results/paper-timing.json.

    python bench/bench_paper.py [--seeds 1|0] [--repeats 3] [--jobs 2]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
RESULTS = ROOT / "bench" / "results" / "paper-timing.json"
TARGET_S = 30.0


def child(argv: list[str]) -> None:
    """Run the paper driver in this process with timers around two validate stages."""
    t_start = time.perf_counter()
    stages_file = Path(argv[0])
    acc = {"assess": 0.0, "figures": 0.0, "diagnostics": 0.0}

    paper = importlib.import_module("aoa_vs.assess.paper")
    report = importlib.import_module("aoa_vs.assess.report")

    def timed(fn, key):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[key] += time.perf_counter() - t
        return wrapper

    paper.assess = timed(paper.assess, "assess")
    # write_report looks write_figures up in its own module's namespace (the package's
    # ``validate`` attribute is the function, hence import_module)
    validate_mod = importlib.import_module("aoa_vs.assess.validate")
    validate_mod.write_figures = timed(report.write_figures, "figures")
    validate_mod.diagnostics = timed(validate_mod.diagnostics, "diagnostics")
    try:
        paper.main(argv[1:], standalone_mode=False)
    finally:
        acc["in_process_s"] = time.perf_counter() - t_start
        stages_file.write_text(json.dumps(acc))


def stepping_floor(seeds: int) -> dict:
    """CPU seconds of bare JSBSim stepping of every flight ``make paper`` generates (one
    full-length draw per flight) for the first reported seed (``seeds = 1``) or the files'
    own (``0``)."""
    from bench_generate import bare_flight

    from aoa_vs.assess import paper
    from aoa_vs.flightgen.campaign import quiet_native_stdout

    offset = paper.seed_runs(Path("."), seeds)[0].offset
    levels = (None, *paper.turbulence_levels(ROOT / "scenarios", paper.REGIMES,
                                             paper.TURBULENCE))
    per: dict[str, float] = {}
    load0 = os.getloadavg()[0]
    for level in levels:
        paths = paper.scenario_files(ROOT / "scenarios", paper.REGIMES, level)
        for sc in paper.seeded(paths, offset):
            cpu = 0.0
            for split, spec in sc.splits.items():
                for i in range(spec.flights):
                    with quiet_native_stdout():
                        cpu += bare_flight(sc, split, i)[1]
            per[sc.name] = cpu
    cores = os.cpu_count() or 1
    total = sum(per.values())
    return {"bare_stepping_cpu_s": total, "cores": cores,
            "generate_floor_wall_s": total / cores, "per_scenario_cpu_s": per,
            "loadavg_1min": [load0, os.getloadavg()[0]]}


def one_run(seeds: int, jobs: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-paper-") as tmp:
        tmp = Path(tmp)
        stages_file = tmp / "stages.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(stages_file),
               "--out", str(tmp / "out"), "--results", str(tmp / "results"),
               "--seeds", str(seeds), "--jobs", str(jobs)]
        load0 = os.getloadavg()[0]
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        # the whole process tree's CPU (the driver and its pool workers, all reaped by now)
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        if proc.returncode != 0:
            raise SystemExit(f"paper run failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        payload = json.loads((tmp / "results" / "paper.json").read_text())
        extra = json.loads(stages_file.read_text())
    timing = payload["timing_s"]
    gen = timing.get("generate")
    if "runs" in payload:  # --seeds N: the run's own fit and validate; generation's wall
        # (the per-run "generate" adds up campaigns flown side by side on one pool)
        gen = timing["generate_wall"]
        timing = payload["runs"][0]["timing_s"]
    fit, val = timing["fit"], timing["validate"]
    stages = {
        "generate": gen,
        "fit": fit,
        "validate: assess (baselines, simulations, metrics)": extra["assess"],
        "validate: diagnostics (one-input noise-free simulations)": extra["diagnostics"],
        "validate: figures": extra["figures"],
        "validate: other writing (predictions, tables, HTML)":
            val - extra["assess"] - extra["diagnostics"] - extra["figures"],
    }
    stages["other (start, imports, checks, table)"] = wall - sum(stages.values())
    return {"wall_s": wall, "cpu_s": cpu, "cpu_s_per_core": cpu / (os.cpu_count() or 1),
            "loadavg_1min": [load0, os.getloadavg()[0]],
            "stages_s": stages, "share": {k: v / wall for k, v in stages.items()}}


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        child(argv[1:])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=1, choices=(0, 1),
                    help="1: the first reported seed (default); 0: the scenario files' own seeds")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    runs = []
    for _ in range(args.repeats):
        runs.append(one_run(args.seeds, args.jobs))
        r = runs[-1]
        print(f"load {r['loadavg_1min'][0]:.1f}: {r['wall_s']:.1f} s wall, "
              f"{r['cpu_s']:.1f} s CPU; "
              + ", ".join(f"{k} {v:.1f}" for k, v in r["stages_s"].items()), file=sys.stderr)
    walls = [r["wall_s"] for r in runs]
    names = list(runs[0]["stages_s"])
    floor = stepping_floor(args.seeds)
    rest = {k: statistics.median(r["stages_s"][k] for r in runs) for k in names
            if k != "generate"}
    floor["whole_command_floor_s"] = floor["generate_floor_wall_s"] + sum(rest.values())
    print(f"floor: bare stepping {floor['bare_stepping_cpu_s']:.1f} CPU s = "
          f"{floor['generate_floor_wall_s']:.1f} s on {floor['cores']} cores; with the other "
          f"stages {floor['whole_command_floor_s']:.1f} s", file=sys.stderr)
    out = {
        "what": f"make paper (python -m aoa_vs.assess.paper --seeds {args.seeds} --jobs "
                f"{args.jobs}) as one process, interpreter start to exit; stage times from the "
                "driver's timing_s and timers around assess and write_figures; "
                f"{args.repeats} repeats",
        "target_s": TARGET_S,
        "wall_s": {"median": statistics.median(walls), "worst": max(walls)},
        # On a loaded machine the wall time measures the other sessions too; the CPU seconds
        # of the process tree over the cores bound the wall time of an idle machine from below.
        "cpu_s": {"median": statistics.median(r["cpu_s"] for r in runs),
                  "worst": max(r["cpu_s"] for r in runs)},
        "stages_s_median": {k: statistics.median(r["stages_s"][k] for r in runs)
                            for k in names},
        "share_median": {k: statistics.median(r["share"][k] for r in runs) for k in names},
        # What no generator loop can beat: JSBSim's own stepping of the same flights.
        "floor": floor,
        "runs": runs,
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                    "platform": platform.platform(),
                    "loadavg_1min_range": [min(min(r["loadavg_1min"]) for r in runs),
                                           max(max(r["loadavg_1min"]) for r in runs)]},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out["wall_s"]) + f" -> {RESULTS}")


if __name__ == "__main__":
    main()
