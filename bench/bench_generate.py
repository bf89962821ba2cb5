"""Benchmark of `aoa-vs generate`: flights/s and simulated-s per wall-s per core.

Compared, in the same run and on the same aircraft (rj90, landing, 100 Hz): bare JSBSim
stepping (``fdm.run()`` in a loop, no I/O, no pilot, no logging) and the full generator
(trim, turbulence, pilot loop, 50 Hz logging, sensors, Parquet write), with 1 and 2 local jobs.
Writes bench/results/generate.json.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import jsbsim

from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.campaign import quiet_native_stdout, run_campaign
from aoa_vs.flightgen.scenario import parse_scenario
from aoa_vs.flightgen.trim import Condition, trim_flight

RESULTS = Path(__file__).resolve().parent / "results" / "generate.json"
N_FLIGHTS = 40
DURATION_S = 100.0
RATE_HZ = 100


def scenario():
    return parse_scenario({
        "name": "bench", "aircraft": "rj90", "regime": "landing", "seed": 1,
        "simulation": {"rate_hz": RATE_HZ, "settle_s": 5.0},
        "splits": {"validation": {"flights": N_FLIGHTS, "duration_s": DURATION_S}},
        "conditions": {"altitude_ft": [2500.0, 4500.0], "kcas": [125.0, 150.0]},
    }, source="bench")


def bare_stepping(seconds: float = 300.0) -> dict:
    af = load_airframe("rj90")
    with quiet_native_stdout():
        tr = trim_flight(af, "landing", Condition(66000.0, 25.0, 4000.0, 140.0), RATE_HZ)
    fdm = tr.fdm
    fdm["atmosphere/turb-type"] = 3
    fdm["atmosphere/randomseed"] = 12345
    fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = 25.0
    fdm["atmosphere/turbulence/milspec/severity"] = 3
    n = int(seconds * RATE_HZ)
    run = fdm.run
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"steps": n, "wall_s": wall, "steps_per_s": n / wall,
            "sim_s_per_wall_s": seconds / wall, "sim_s_per_cpu_s": seconds / cpu}


def campaign(jobs: int) -> dict:
    sc = scenario()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        s = run_campaign([sc], Path(tmp) / "out", jobs=jobs)
        wall = time.perf_counter() - t0
    logged = s.generated * DURATION_S
    return {"jobs": jobs, "flights": s.generated, "rejected": s.rejected,
            "wall_s": wall, "flights_per_s": s.generated / wall,
            "simulated_s": s.simulated_s, "logged_s": logged,
            "sim_s_per_wall_s": s.simulated_s / wall,
            "sim_s_per_wall_s_per_core": s.simulated_s / wall / jobs,
            "cpu_s": s.cpu_s, "sim_s_per_cpu_s": s.simulated_s / s.cpu_s,
            # Share of the requested cores the flights actually got (1.0 on an idle machine).
            "core_share": s.cpu_s / (wall * jobs)}


def main() -> None:
    load0 = os.getloadavg()[0]
    bare = bare_stepping()
    one = campaign(1)
    two = campaign(2)
    out = {
        "what": "aoa-vs generate vs bare fdm.run(), rj90 landing, light turbulence, "
                f"{N_FLIGHTS} flights of {DURATION_S:g} s (+5 s settle) at {RATE_HZ} Hz",
        "bare_fdm_run": bare,
        "generate_jobs_1": one,
        "generate_jobs_2": two,
        "overhead_vs_bare": bare["sim_s_per_wall_s"] / one["sim_s_per_wall_s_per_core"],
        "overhead_vs_bare_cpu": bare["sim_s_per_cpu_s"] / one["sim_s_per_cpu_s"],
        "speedup_1_to_2_jobs": two["flights_per_s"] / one["flights_per_s"],
        "machine": {"cpus": os.cpu_count(), "loadavg_1min_at_start": load0,
                    "python": sys.version.split()[0], "platform": platform.platform(),
                    "jsbsim": jsbsim.__version__},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps({k: out[k] for k in ("overhead_vs_bare", "speedup_1_to_2_jobs")}))
    print(f"bare {bare['sim_s_per_wall_s']:.0f} sim-s/s; generate 1 job "
          f"{one['flights_per_s']:.2f} flights/s, {one['sim_s_per_wall_s_per_core']:.0f} "
          f"sim-s/s/core; 2 jobs {two['flights_per_s']:.2f} flights/s -> {RESULTS}")


if __name__ == "__main__":
    main()
