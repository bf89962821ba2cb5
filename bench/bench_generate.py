"""Benchmark of `aoa-vs generate` against bare JSBSim stepping of the same flights.

Reference (measured in the same run, interleaved with the campaigns): for every flight of the
campaign, the same aircraft trimmed at the same drawn condition (trim not timed), the same
turbulence switched on, then ``fdm.run()`` in a loop for the flight's whole simulated time
(settling, logged window and the tail the vane's gust lead needs) at the same rate: no pilot,
no reads, no logging, no sensors, no file. Against it: the full generator (trim, turbulence,
pilot loop, 50 Hz log, measurement chain, Parquet write, manifest) of the same 40-flight
campaign with 1 job (in this process) and with 2 local jobs. A second reference, "bare with
logged reads", steps the same flights and reads what the loop logs (every logged property at
50 Hz, the turbulence at every step) with no pilot: the floor of a loop that logs from Python.

The machine is shared: each quantity is measured ``--repeats`` times, interleaved (bare,
1 job, 2 jobs, bare, ...), and the JSON holds every repeat, their medians, and the load
average around each. The overhead is given per CPU second (``process_time`` of the flights)
and per wall second; the scaling is the 1-job wall time over the 2-job wall time.
A breakdown of the 1-job CPU time by stage (trim, pilot loop, measurement chain and frame,
Parquet write) comes from one extra instrumented campaign. A last pass measures the 1-job
CPU overhead flight by flight (:func:`paired`: each flight generated next to its bare stepping),
which a shared machine's load disturbs far less than the 40-flight blocks. Writes
bench/results/generate.json.
"""

from __future__ import annotations

import argparse
import functools
import json
import operator
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import jsbsim
import numpy as np

from aoa_vs.flightgen import campaign as campaign_mod
from aoa_vs.flightgen import flight as flight_mod
from aoa_vs.flightgen import turbulence as turb
from aoa_vs.flightgen.campaign import _airframe, quiet_native_stdout, run_campaign
from aoa_vs.flightgen.conditions import draw_flight
from aoa_vs.flightgen.flight import LOG_RATE_HZ, TAIL_S, effective_airframe, effective_regime
from aoa_vs.flightgen.scenario import parse_scenario
from aoa_vs.flightgen.trim import trim_flight

RESULTS = Path(__file__).resolve().parent / "results" / "generate.json"
N_FLIGHTS = 40
DURATION_S = 100.0
RATE_HZ = 100
SETTLE_S = 5.0


def scenario(n_flights: int = N_FLIGHTS):
    return parse_scenario({
        "name": "bench", "aircraft": "rj90", "regime": "landing", "seed": 1,
        "simulation": {"rate_hz": RATE_HZ, "settle_s": SETTLE_S},
        "splits": {"validation": {"flights": n_flights, "duration_s": DURATION_S}},
        "conditions": {"speed": "crew", "altitude_ft": [2500.0, 4500.0]},
        "turbulence": {"level": "light"},
    }, source="bench")


def _flown_s(sc, split: str = "validation") -> float:
    """Simulated seconds of one ``split`` flight as the loop flies it (settle, log, gust-lead
    tail; :func:`aoa_vs.flightgen.flight.fly`)."""
    return (sum(flight_mod.sample_counts(sc, sc.splits[split].duration_s))
            + flight_mod.tail_steps(sc)) / LOG_RATE_HZ


def bare_flight(sc, split: str, index: int, reads: bool = False) -> tuple[float, float]:
    """(wall, CPU) seconds of ``fdm.run()`` only for one flight of ``sc`` at its drawn
    condition (docstring; the trim is not timed).

    ``reads``: also read what the flight loop logs (every logged property at 50 Hz, the
    turbulence at every step from the first logged sample), with no pilot and no envelope
    check: the floor a loop that logs these properties from Python cannot go below.
    """
    af = _airframe(sc.aircraft)
    eaf, reg = effective_airframe(af, sc), effective_regime(af, sc)
    rate = sc.simulation.rate_hz
    steps = round(_flown_s(sc, split) * rate)
    per_log = rate // LOG_RATE_HZ
    n_settle = flight_mod.sample_counts(sc, sc.splits[split].duration_s)[0]
    call = operator.call
    draw = draw_flight(sc, reg, split, index, 0)
    with quiet_native_stdout():
        tr = trim_flight(eaf, sc.regime, flight_mod._condition(draw), rate)
    turb.enable_turbulence(tr.fdm, sc.turbulence, draw.turbulence_seed)
    run = tr.fdm.run
    pm = tr.fdm.get_property_manager()
    getters = [pm.get_node(name, False).get_double_value
               for _, name in flight_mod.logged_properties(eaf)]
    turb_get = [pm.get_node(name, False).get_double_value
                for key, name in flight_mod._COMMON_PROPS if key in flight_mod._TURB_KEYS]
    # Stored as the flight loop stores them (rows of a preallocated array; the turbulence
    # in a flat list).
    logged = np.empty((steps // per_log - n_settle, len(getters)))
    fine: list[float] = []
    t0, c0 = time.perf_counter(), time.process_time()
    if not reads:
        for _ in range(steps):
            run()
    else:
        for k in range(steps // per_log):
            row = list(map(call, getters))
            if k >= n_settle:
                logged[k - n_settle] = row
                for _ in range(per_log - 1):
                    run()
                    fine.extend(map(call, turb_get))
                run()
            else:
                for _ in range(per_log):
                    run()
    return time.perf_counter() - t0, time.process_time() - c0


def _flights(sc) -> list[tuple[str, int]]:
    return [(split, i) for split, spec in sc.splits.items() for i in range(spec.flights)]


def bare_stepping(sc, reads: bool = False) -> dict:
    """:func:`bare_flight` of every flight of ``sc``, summed."""
    flights = _flights(sc)
    times = [bare_flight(sc, split, i, reads) for split, i in flights]
    wall, cpu = sum(t[0] for t in times), sum(t[1] for t in times)
    rate = sc.simulation.rate_hz
    steps = sum(round(_flown_s(sc, split) * rate) for split, _ in flights)
    sim = steps / rate
    return {"flights": len(times), "steps": steps, "simulated_s": sim, "wall_s": wall,
            "cpu_s": cpu, "sim_s_per_wall_s": sim / wall, "sim_s_per_cpu_s": sim / cpu}


def paired(sc) -> dict:
    """CPU overhead of one job measured flight by flight: each flight generated (trim, loop,
    chain, write: ``run_task`` in this process) next to its bare stepping, the order
    alternating. Load that comes and goes within seconds falls on both sides of a pair;
    the block-by-block figures (40 flights of one kind, then the other) are at its mercy."""
    gen = bare = 0.0
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        tasks = {(t.split, t.index): t for t in campaign_mod.plan([sc], Path(tmp) / "out")}
        for n, key in enumerate(_flights(sc)):
            def one(_t=tasks[key]) -> float:
                c0 = time.process_time()
                with quiet_native_stdout():
                    campaign_mod.run_task(_t)
                return time.process_time() - c0
            if n % 2:
                g, b = one(), bare_flight(sc, *key)[1]
            else:
                b, g = bare_flight(sc, *key)[1], one()
            gen, bare = gen + g, bare + b
            ratios.append(g / b)
    return {"overhead_cpu": gen / bare, "overhead_cpu_median_flight": statistics.median(ratios),
            "worst_flight": max(ratios), "generate_cpu_s": gen, "bare_cpu_s": bare}


def campaign(sc, jobs: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        s = run_campaign([sc], Path(tmp) / "out", jobs=jobs)
        wall, cpu_here = time.perf_counter() - t0, time.process_time() - c0
    # One job runs in this process: its CPU is the whole call's (manifest included);
    # with a pool, the workers' flights plus this process's share.
    cpu = cpu_here if jobs == 1 else s.cpu_s + cpu_here
    return {"jobs": jobs, "flights": s.generated, "rejected": s.rejected, "wall_s": wall,
            "cpu_s": cpu, "simulated_s": s.simulated_s,
            "sim_s_per_wall_s": s.simulated_s / wall, "sim_s_per_cpu_s": s.simulated_s / cpu,
            "flights_per_s": s.generated / wall,
            # Share of the requested cores the flights got (1.0 on an idle machine).
            "core_share": s.cpu_s / (wall * jobs)}


def breakdown(sc) -> dict:
    """CPU seconds per stage of one 1-job campaign (functions wrapped for the run)."""
    stages = {"trim": (flight_mod, "trim_flight"), "pilot loop": (flight_mod, "_loop"),
              "chain and frame": (flight_mod, "measure_flight"),
              "parquet write": (campaign_mod, "write_flight")}
    acc = dict.fromkeys(stages, 0.0)
    saved = {}
    for name, (mod, fn) in stages.items():
        orig = saved[name] = getattr(mod, fn)

        def timed(*a, _f=orig, _n=name, **k):
            c = time.process_time()
            try:
                return _f(*a, **k)
            finally:
                acc[_n] += time.process_time() - c
        setattr(mod, fn, functools.wraps(orig)(timed))
    try:
        total = campaign(sc, 1)["cpu_s"]
    finally:
        for name, (mod, fn) in stages.items():
            setattr(mod, fn, saved[name])
    out = {k: {"cpu_s": v, "share": v / total} for k, v in acc.items()}
    rest = total - sum(acc.values())
    out["other (draws, checks, manifest)"] = {"cpu_s": rest, "share": rest / total}
    return {"total_cpu_s": total, "stages": out}


def _median(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--flights", type=int, default=N_FLIGHTS)
    args = ap.parse_args(argv)
    sc = scenario(args.flights)
    with quiet_native_stdout():  # warm-up: aircraft loaded, caches filled
        campaign(scenario(2), 1)
    reps = []
    for _ in range(args.repeats):
        load0 = os.getloadavg()[0]
        bare, one, two = bare_stepping(sc), campaign(sc, 1), campaign(sc, 2)
        floor = bare_stepping(sc, reads=True)
        reps.append({"loadavg_1min": [load0, os.getloadavg()[0]], "bare": bare,
                     "bare_with_logged_reads": floor, "jobs_1": one, "jobs_2": two,
                     "overhead_cpu": bare["sim_s_per_cpu_s"] / one["sim_s_per_cpu_s"],
                     "reads_floor_cpu": bare["sim_s_per_cpu_s"] / floor["sim_s_per_cpu_s"],
                     # CPU per flight of 2 jobs over 1 job's (1.0: no parallel overhead; the
                     # idle-machine scaling is 2x this, less the serial planning and manifest)
                     "cpu_efficiency_2_jobs": one["cpu_s"] / two["cpu_s"],
                     "overhead_wall": bare["sim_s_per_wall_s"] / one["sim_s_per_wall_s"],
                     "speedup_1_to_2_jobs": one["wall_s"] / two["wall_s"]})
        r = reps[-1]
        print(f"load {load0:.1f}: overhead {r['overhead_cpu']:.2f}x CPU, "
              f"{r['overhead_wall']:.2f}x wall (reads floor {r['reads_floor_cpu']:.2f}x CPU); "
              f"1 -> 2 jobs {r['speedup_1_to_2_jobs']:.2f}x (2-job CPU efficiency "
              f"{r['cpu_efficiency_2_jobs']:.2f}, core share {two['core_share']:.2f})",
              file=sys.stderr)
    out = {
        "what": "aoa-vs generate vs bare fdm.run() of the same flights (rj90 landing, crew "
                f"speeds, light Tustin turbulence, realistic chain), {args.flights} flights of "
                f"{DURATION_S:g} s (+{SETTLE_S:g} s settle, +{TAIL_S:g} s gust-lead tail) at "
                f"{RATE_HZ} Hz; medians of {args.repeats} interleaved repeats",
        "overhead_vs_bare_cpu": _median(reps, "overhead_cpu"),
        "overhead_vs_bare_wall": _median(reps, "overhead_wall"),
        "speedup_1_to_2_jobs": _median(reps, "speedup_1_to_2_jobs"),
        "reads_floor_vs_bare_cpu": _median(reps, "reads_floor_cpu"),
        "cpu_efficiency_2_jobs": _median(reps, "cpu_efficiency_2_jobs"),
        "core_share_2_jobs": statistics.median(r["jobs_2"]["core_share"] for r in reps),
        "worst": {"overhead_vs_bare_cpu": max(r["overhead_cpu"] for r in reps),
                  "overhead_vs_bare_wall": max(r["overhead_wall"] for r in reps),
                  "speedup_1_to_2_jobs": min(r["speedup_1_to_2_jobs"] for r in reps)},
        "breakdown_1_job": breakdown(sc),
        "paired_1_job": paired(sc),
        "repeats": reps,
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                    "platform": platform.platform(), "jsbsim": jsbsim.__version__,
                    "loadavg_1min_range": [min(min(r["loadavg_1min"]) for r in reps),
                                           max(max(r["loadavg_1min"]) for r in reps)]},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps({**{k: out[k] for k in ("overhead_vs_bare_cpu", "overhead_vs_bare_wall",
                                             "speedup_1_to_2_jobs")},
                      "paired_overhead_cpu": out["paired_1_job"]["overhead_cpu"]})
          + f" -> {RESULTS}")


if __name__ == "__main__":
    main()
