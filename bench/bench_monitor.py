"""Benchmark of the vane monitor: cost of one on-board update and of a flight in batch.

Writes bench/results/monitor.json. The on-board object (`VaneMonitor.update`, pure Python,
three CUSUMs, AR(1) whitening, classification buffer) is timed per sample; `run_series` (the
batch scorer, which records every statistic) per 100 s flight at 50 Hz. Synthetic residuals
(Gaussian AR(1)), so the numbers measure the code, not the data.

Usage: python bench/bench_monitor.py
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

from aoa_vs.monitor.calibration import calibrate
from aoa_vs.monitor.detector import MonitorConfig, VaneMonitor, design_thresholds
from aoa_vs.monitor.evaluate import run_series

RATE = 50.0
N = 5000  # 100 s at 50 Hz


def _flight(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(N) / RATE
    alpha = 5.0 + 2.0 * np.sin(0.3 * t)
    e = np.zeros(N)
    w = rng.normal(0, 0.1, N)
    for i in range(1, N):
        e[i] = 0.9 * e[i - 1] + w[i]
    return t, alpha + rng.normal(0, 0.1, N), alpha + e


def main() -> None:
    flights = [_flight(s) for s in range(20)]
    noise = calibrate({str(i): v - vs for i, (_, v, vs) in enumerate(flights)},
                      {str(i): v for i, (_, v, _vs) in enumerate(flights)}, RATE)
    cfg = MonitorConfig()
    t0 = time.perf_counter()
    design_thresholds(noise, MonitorConfig(far_per_hour=2e-3))  # uncached: a new target
    t_design = time.perf_counter() - t0
    t, v, vs = flights[0]
    mon = VaneMonitor(noise, cfg)
    reps = 5
    t0 = time.perf_counter()
    for _ in range(reps):
        mon.reset()
        for a, b in zip(v.tolist(), vs.tolist(), strict=True):
            mon.update(a, b)
    per_update = (time.perf_counter() - t0) / (reps * N)
    t0 = time.perf_counter()
    for t, v, vs in flights[:10]:
        run_series(t, v, vs, noise, cfg)
    per_flight = (time.perf_counter() - t0) / 10
    out = {
        "machine": {"python": platform.python_version(), "processor": platform.processor(),
                    "system": platform.system()},
        "sample_rate_hz": RATE,
        "threshold_design_s": t_design,
        "update_us": per_update * 1e6,
        "realtime_margin": 1.0 / RATE / per_update,
        "batch_flight_100s_s": per_flight,
        "batch_flights_per_s": 1.0 / per_flight,
    }
    path = Path(__file__).parent / "results" / "monitor.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
