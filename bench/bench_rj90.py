"""Speed of the project aircraft: load + trim, and a 100 s flight at 100 and 200 Hz.

Writes bench/results/rj90.json. The issue asks for a 100 s flight at 100-200 Hz "well under a
second"; the flight here is the bare JSBSim loop (no Python pilot) and, separately, the
characterisation's doublet flight with its Python attitude-hold pilot.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.characterise import fly_doublets
from aoa_vs.flightgen.trim import Condition, trim_flight

OUT = Path(__file__).resolve().parent / "results" / "rj90.json"
COND = Condition(66000, 25, 3000, 140)


def _best(fn, repeat: int = 5) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> None:
    af = load_airframe("rj90")
    res: dict[str, object] = {"python": platform.python_version(), "machine": platform.machine()}
    res["trim_s"] = _best(lambda: trim_flight(af, "landing", COND, 100.0))
    for hz in (100, 200):
        def flight(hz: int = hz) -> None:
            tr = trim_flight(af, "landing", COND, float(hz))
            tr.fdm["atmosphere/turb-type"] = 3
            tr.fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = 25
            tr.fdm["atmosphere/turbulence/milspec/severity"] = 3
            for _ in range(100 * hz):
                tr.fdm.run()
        res[f"flight_100s_{hz}hz_s"] = _best(flight)
    res["doublets_100s_100hz_python_pilot_s"] = _best(
        lambda: fly_doublets(af, "landing", COND, "light"), repeat=3)
    res["note"] = "(best, median) seconds; includes model load and trim"
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
