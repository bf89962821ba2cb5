"""Benchmark of the on-board runtime: time per sample in Python and in the exported C.

Writes bench/results/runtime.json. The sensor is the recommended landing design
(scenarios/fit-paper.toml, with the in-flight calibration design of examples/calibration.toml
when the file has no [calibration] table) fitted on a landing campaign: scenarios/landing.toml
with its own (development) seed and, unless --full, fewer flights (3 structure, 8 estimation,
4 validation; the fit-paper structure is fixed, selection "all", so the sensor's size and cost
do not depend on the number of flights). A vane monitor is calibrated on the estimation flights
with `aoa-vs monitor` (in-sample residuals, inflation 1.5: the monitor's cost does not depend on
its thresholds).

Measured on the validation flights, in the same run, each `--repeats` times (the machine is
shared: the median is reported with the spread and the 1-minute load average around each
measurement):

* batch: `FPNARX.simulate` per flight, divided by its samples (the reference);
* python_sensor: `StreamingSensor.step` per sample (with the weight sensitivity);
* python_sensor_monitor: `OnboardSensor.step` (sensor + `VaneMonitor.update`);
* python_sensor_calibration_monitor: `OnboardSensor.step` with the model's in-flight
  calibration and the monitor, whole flights (the calibrator learns for the first 30 s, a
  monitor alarm freezes it earlier);
* python_sensor_calibration_window: sensor + calibration over the window's samples only (the
  calibrator's posterior every sample: its worst case);
* c_*: the `aoa-vs export` code compiled with `cc -std=c99 -O2`, double and float, sensor,
  sensor + monitor and sensor + calibration + monitor, timed in a small harness
  (CLOCK_MONOTONIC over whole passes, >= 0.2 s).

Wall-clock time is the figure (``median``, goals: <= 20 us in Python, <= 1 us in C); the
process CPU time (``cpu_median``) is recorded beside it, since on a loaded machine the wall
time also counts the time the process waited for a core; ``uptime`` is recorded before and
after the run.

Usage: python bench/bench_runtime.py [--repeats 5] [--full]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from aoa_vs.cli import main as cli
from aoa_vs.dataset import list_flight_files, read_flight
from aoa_vs.export import render
from aoa_vs.ident import load_model
from aoa_vs.runtime import OnboardSensor, StreamingSensor, load_spec

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "runtime.json"
GOALS_US = {"python": 20.0, "c": 1.0}
SMALL = {"structure": 3, "estimation": 8, "validation": 4}

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "aoa_vs_sensor.h"
#if WITH_MONITOR
#include "aoa_vs_monitor.h"
#endif
#if WITH_CAL
#include "aoa_vs_calibration.h"
#endif

static aoa_vs_real in[NMAX][AOA_VS_N_INPUTS];
static aoa_vs_real vane[NMAX];
static aoa_vs_real tas[NMAX];  /* the calibration's vane model reads TAS, a sensor input or not */

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(void)
{
    long n, i, passes = 0, samples = 0;
    int k;
    double t0, dt, check = 0.0;
    clock_t c0;
    aoa_vs_sensor_state s;
    aoa_vs_sensor_output o;
#if WITH_MONITOR
    aoa_vs_monitor_state m;
    aoa_vs_monitor_output mo;
#endif
#if WITH_CAL
    aoa_vs_cal_state c;
    aoa_vs_real alpha;
    int frozen;
#endif
    if (scanf("%ld", &n) != 1 || n > NMAX) return 2;
    for (i = 0; i < n; ++i) {
        double v;
        for (k = 0; k < AOA_VS_N_INPUTS; ++k) {
            if (scanf("%lf", &v) != 1) return 2;
            in[i][k] = (aoa_vs_real)v;
        }
        if (scanf("%lf", &v) != 1) return 2;
        vane[i] = (aoa_vs_real)v;
        if (scanf("%lf", &v) != 1) return 2;
        tas[i] = (aoa_vs_real)v;
    }
    t0 = now();
    c0 = clock();
    do {
        aoa_vs_sensor_init(&s);
#if WITH_MONITOR
        aoa_vs_monitor_init(&m);
        mo.alarm = 0;
#endif
#if WITH_CAL
        aoa_vs_cal_init(&c);
#endif
        for (i = 0; i < n; ++i) {
#if WITH_CAL  /* the chain of aoa_vs_check.c */
            aoa_vs_sensor_step(&s, in[i], &o);
            frozen = c.status != AOA_VS_CAL_CALIBRATING;
            alpha = o.status == AOA_VS_OK ?
                    aoa_vs_cal_correct(&c, o.alpha_deg, o.dalpha_dlnw_deg) : (aoa_vs_real)0;
            if (o.status == AOA_VS_OK) {
                aoa_vs_monitor_step(&m, vane[i], alpha, &mo);
                check += (double)mo.mean_up;
            }
            aoa_vs_cal_step(&c, o.alpha_deg, o.dalpha_dlnw_deg, vane[i],
                            in[i][AOA_VS_IN_Q_DPS], tas[i], mo.alarm);
            check += frozen ? (double)alpha : 0.0;
#else
            if (aoa_vs_sensor_step(&s, in[i], &o) == AOA_VS_OK) {
                check += (double)o.alpha_deg;
#if WITH_MONITOR
                aoa_vs_monitor_step(&m, vane[i], o.alpha_deg, &mo);
                check += (double)mo.mean_up;
#endif
            }
#endif
        }
        ++passes;
        samples += n;
        dt = now() - t0;
    } while (dt < 0.2);
    printf("%.6f %.6f %ld %.17g\n", 1e9 * dt / (double)samples,
           1e9 * (double)(clock() - c0) / CLOCKS_PER_SEC / (double)samples, passes, check);
    return 0;
}
"""


def load() -> float:
    return os.getloadavg()[0]


def _uptime() -> str:
    """``uptime``'s line (load averages over 1, 5, 15 minutes)."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def measure(fn, repeats: int) -> dict:
    """``fn() -> (wall, cpu)`` us per sample, ``repeats`` times: median, spread, loads."""
    wall, cpu, loads = [], [], []
    for _ in range(repeats):
        before = load()
        w, c = fn()
        wall.append(w)
        cpu.append(c)
        loads.append((before, load()))
    return {"median": statistics.median(wall), "min": min(wall), "max": max(wall),
            "runs": wall, "cpu_median": statistics.median(cpu), "cpu_runs": cpu,
            "load_1min_before_after": loads}


def calibrated_config():
    """fit-paper.toml, with examples/calibration.toml's design where it has none."""
    from aoa_vs.calibration import read_design
    from aoa_vs.ident import FitConfig

    cfg = FitConfig.from_toml(ROOT / "scenarios" / "fit-paper.toml")
    if not cfg.calibration:
        cfg = cfg.replace(calibration=read_design(ROOT / "examples" / "calibration.toml"))
    return cfg


def campaign(work: Path, full: bool) -> tuple[Path, Path, Path, dict]:
    src = ROOT / "scenarios" / "landing.toml"
    text = src.read_text()
    info = {"scenario": "scenarios/landing.toml", "seed": tomllib.loads(text)["seed"]}
    if not full:
        for split, n in SMALL.items():
            head = f"[splits.{split}]"
            start = text.index(head)
            line = text.index("flights", start)
            end = text.index("\n", line)
            text = text[:line] + f"flights = {n}" + text[end:]
        info["flights"] = SMALL
    scen = work / "landing.toml"
    scen.write_text(text)
    data, model, mon = work / "data", work / "landing.json", work / "monitor"
    cli(["generate", str(scen), "--out", str(data), "--jobs", "2"])
    from aoa_vs.ident import fit_dataset

    fit_dataset(data, "landing", calibrated_config()).save(model)
    cli(["monitor", str(model), str(data), "--out", str(mon), "--calibration-split",
         "estimation", "--calibration-residuals", "in-sample", "--inflation", "1.5",
         "--no-figures"])
    return data, model, mon / "monitor.json", info


def c_builds(work: Path, model: Path, monitor: Path, n_max: int) -> dict[str, Path]:
    files = render(model, monitor)
    src = work / "c"
    src.mkdir()
    for name, text in files.items():
        if name != "aoa_vs_check.c":
            (src / name).write_text(text)
    (src / "harness.c").write_text(HARNESS)
    cc = shutil.which("cc")
    out = {}
    for prec in ("double", "float"):
        for mon, cal, name in ((0, 0, "sensor"), (1, 0, "sensor_monitor"),
                               (1, 1, "sensor_calibration_monitor")):
            exe = src / f"bench_{prec}_{name}"
            units = [src / "aoa_vs_sensor.c", src / "harness.c"]
            if mon:
                units.append(src / "aoa_vs_monitor.c")
            if cal:
                units.append(src / "aoa_vs_calibration.c")
            cmd = [cc, "-std=c99", "-O2", f"-DNMAX={n_max}", f"-DWITH_MONITOR={mon}",
                   f"-DWITH_CAL={cal}", *(["-DAOA_VS_FLOAT"] if prec == "float" else []),
                   *map(str, units), "-lm", "-o", str(exe)]
            subprocess.run(cmd, check=True, capture_output=True)
            out[f"c_{name}_{prec}"] = exe
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--full", action="store_true", help="the scenario's full flight counts")
    args = ap.parse_args()
    if shutil.which("cc") is None:  # make bench goes on with the other benchmarks
        print("bench_runtime: skipped, no C compiler (cc) on the PATH", file=sys.stderr)
        return
    work = Path(tempfile.mkdtemp(prefix="bench-runtime-"))
    try:
        data, model_path, monitor, info = campaign(work, args.full)
        model = load_model(model_path)
        flights = [read_flight(p) for p in list_flight_files(data, "landing", "validation")]
        n_samples = sum(len(f) for f in flights)
        sensor = StreamingSensor(load_spec(model_path))
        onboard = OnboardSensor.from_files(model_path, monitor, calibrate=False)
        calibrated = OnboardSensor.from_files(model_path, monitor)
        learning = OnboardSensor.from_files(model_path)
        def rows_of(columns) -> list[list[list[float]]]:  # each object reads its own columns
            return [f.data[list(columns)].to_numpy().tolist() for f in flights]

        rows, cal_rows = rows_of(onboard.columns), rows_of(calibrated.columns)
        sensor_rows = rows_of(sensor.columns)
        n_window = round(calibrated.calibration.calibration.design.window_s
                         * load_spec(model_path).sample_rate_hz) - 1  # before the freeze
        window_rows = [fl[:n_window] for fl in rows_of(learning.columns)]

        def timed(run, n: int = n_samples) -> tuple[float, float]:
            t0, c0 = time.perf_counter(), time.process_time()
            run()
            return ((time.perf_counter() - t0) / n * 1e6,
                    (time.process_time() - c0) / n * 1e6)

        def batch() -> tuple[float, float]:
            return timed(lambda: [model.simulate(f) for f in flights])

        def python(obj, table=rows) -> tuple[float, float]:
            def run() -> None:
                for fl in table:
                    obj.reset()
                    step = obj.step
                    for r in fl:
                        step(r)
            return timed(run, sum(len(fl) for fl in table))

        uptime = [_uptime()]
        results = {"batch_simulate": measure(batch, args.repeats),
                   "python_sensor": measure(lambda: python(sensor, sensor_rows), args.repeats),
                   "python_sensor_monitor": measure(lambda: python(onboard), args.repeats),
                   "python_sensor_calibration_monitor":
                       measure(lambda: python(calibrated, cal_rows), args.repeats),
                   "python_sensor_calibration_window":
                       measure(lambda: python(learning, window_rows), args.repeats)}
        frozen = []
        for fl in cal_rows:  # how the calibration ended on each flight (with the monitor)
            calibrated.reset()
            for r in fl:
                calibrated.step(r)
            st = calibrated.calibration.frozen
            frozen.append({"status": st.status, "frozen_by": st.frozen_by,
                           "time_s": st.time_s})
        n_max = max(len(f) for f in flights)
        exes = c_builds(work, model_path, monitor, n_max)
        inputs = []
        c_columns = [*load_spec(model_path).columns, "alpha_vane_deg", "tas_kt"]
        for fl in rows_of(c_columns):  # one flight per harness run: a validation flight
            lines = [str(len(fl))] + [" ".join(repr(v) for v in r) for r in fl]
            inputs.append("\n".join(lines) + "\n")

        def c_run(exe: Path) -> tuple[float, float]:
            wall, cpu = [], []
            for text in inputs:
                r = subprocess.run([str(exe)], input=text, capture_output=True, text=True,
                                   check=True)
                w, c = r.stdout.split()[:2]
                wall.append(float(w) / 1000.0)  # ns -> us
                cpu.append(float(c) / 1000.0)
            return statistics.mean(wall), statistics.mean(cpu)

        for name, exe in exes.items():
            results[name] = measure(lambda exe=exe: c_run(exe), args.repeats)
        uptime.append(_uptime())
        ref = results["batch_simulate"]["median"]
        spec = load_spec(model_path)
        cc_version = subprocess.run([shutil.which("cc"), "--version"], capture_output=True,
                                    text=True).stdout.splitlines()[0]
        out = {
            "machine": {"python": platform.python_version(), "numpy": np.__version__,
                        "processor": platform.processor() or platform.machine(),
                        "cpus": os.cpu_count(), "cc": cc_version, "system": platform.system()},
            "uptime_before_after": uptime,
            "campaign": {**info, "validation_flights": len(flights), "samples": n_samples,
                         "window_samples": sum(len(fl) for fl in window_rows),
                         "calibration_per_flight": frozen},
            "sensor": {"config": "scenarios/fit-paper.toml", "regressors": len(spec.terms),
                       "basis": list(spec.basis), "max_lag": spec.max_lag,
                       "inputs": list(spec.columns), "weight_sensitivity": True,
                       "sample_rate_hz": spec.sample_rate_hz},
            "repeats": args.repeats,
            "per_sample_us": results,
            "median_us": {k: v["median"] for k, v in results.items()},
            "median_cpu_us": {k: v["cpu_median"] for k, v in results.items()},
            "ratio_to_batch": {k: v["median"] / ref for k, v in results.items()},
            "goals_us": GOALS_US,
            "goals_met": {
                "python_sensor": results["python_sensor"]["median"] <= GOALS_US["python"],
                "python_sensor_monitor":
                    results["python_sensor_monitor"]["median"] <= GOALS_US["python"],
                "c_sensor_double": results["c_sensor_double"]["median"] <= GOALS_US["c"],
                "c_sensor_monitor_double":
                    results["c_sensor_monitor_double"]["median"] <= GOALS_US["c"]},
            "realtime_margin_at_rate": {
                k: 1e6 / spec.sample_rate_hz / v["median"] for k, v in results.items()},
        }
        OUT.write_text(json.dumps(out, indent=2) + "\n")
        print(json.dumps({k: out[k] for k in ("uptime_before_after", "median_us",
                                              "median_cpu_us", "ratio_to_batch", "goals_met")},
                         indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
