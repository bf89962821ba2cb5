"""Benchmark of `aoa-vs fit` as a user runs it, against SysIdentPy 0.9.0's FROLS.

Writes bench/results/fit.json. The flights: the paper's size (section 4.1), one landing
campaign of this repository flown with JSBSim (`scenarios/landing.toml` at its own seed 101, a
development seed; 10 structure + 30 estimation flights of 90 s at 50 Hz; no validation
flights), generated once into out/bench-fit/data.

Measured, each as a whole process (start to model file written) with `os.wait4` (wall time,
user+system CPU, peak resident memory), every setting once to warm the caches and then
`--repeats` times interleaved, so that all settings see the same load; the result is the
median, with the spread (min, max) and the load average around each run:

- `aoa-vs fit` with the Table-1 configuration (7 inputs, lags 0..1, degree 2: 120 candidates,
  SDC selection of 22 terms on the 10 structure flights, pooled on ax (1) and TAS (1, 2) over
  the 30 estimation flights: 88 coefficients), BLAS limited to 1 thread (the default) and with
  2 BLAS threads (`--blas-threads 2`), and with `--jobs 2`; the flights read and reduced on
  the default threads of the process (one per core) and, for comparison, on one
  (`--threads 1`, `*_threads1`);
- `aoa-vs fit --config scenarios/fit-paper.toml` (the recommended design, the default
  `FitConfig()`: 38 candidates, all taken, pooled on Mach (1): 76 coefficients, and the
  in-flight calibration learned on the 40 training flights), 1 BLAS thread, default threads
  and one; and the same design without its `[calibration]` table (the fit alone);
- the reference (`--sysidentpy`, this file run as a script): read the same 40 flights
  (pyarrow), build the same 120 candidates per flight (so no lag crosses flights), let
  SysIdentPy's FROLS (`error_reduction_ratio`, its ERR core) select 22 of them on all 40
  flights stacked, estimate their parameters by least squares and write them as JSON; with 1
  BLAS thread and with the library's default.

The ratio is the reference's median wall time (its faster setting) over ours. Also the peak
memory against the size of the candidate matrix of each design (all 40 flights' regression
rows x its candidates: 120 for Table 1, 38 for the recommended design; and the pooled
regressor matrix of the estimation flights, 88 and 76 columns), against the resident memory
of a process that only imports numpy, pyarrow and the package (the floor: libarrow alone maps
~55 MB), and, in-process, the numeric work alone (tracemalloc peak of the fit, phases timed
apart).

Usage: python bench/bench_fit.py [--repeats N]   (`make bench` installs SysIdentPy --no-deps)
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "bench" / "results" / "fit.json"
WORK = ROOT / "out" / "bench-fit"
DATA = WORK / "data"
N_TERMS = 22
INPUTS = ("az_g", "ax_g", "qbar_psf", "tas_kt", "elevator_deg", "stabilizer_deg", "theta_deg")
TABLE1 = f"""# paper Table 1 (landing), every key explicit
target = "alpha_vane_deg"
inputs = {list(INPUTS)}
ny = 0
nu = 1
delay = 0
degree = 2
selection = "sdc"
alpha = 0.2
beta = 0.8
max_terms = {N_TERMS}
[scheduling]
ax_g = 1
tas_kt = 2
""".replace("'", '"')


# ----------------------------------------------------------------------------- reference
def sysidentpy_fit(data: Path, out: Path) -> None:
    """The reference process: SysIdentPy FROLS selecting 22 of the 120 candidates."""
    import glob

    import numpy as np
    import pyarrow.parquet as pq
    from sysidentpy.model_structure_selection import FROLS

    files = sorted(glob.glob(str(data / "regime=landing" / "split=structure" / "*.parquet")))
    files += sorted(glob.glob(str(data / "regime=landing" / "split=estimation" / "*.parquet")))
    psi, ys = [], []
    pairs = [(i, j) for i in range(2 * len(INPUTS)) for j in range(i, 2 * len(INPUTS))]
    for f in files:
        t = pq.read_table(f, columns=["alpha_vane_deg", *INPUTS])
        u = np.column_stack([t.column(c).to_numpy() for c in INPUTS])
        phi = np.column_stack([u[1:], u[:-1]])  # lags 0 and 1, rows t >= 1 of this flight
        cols = [np.ones(len(phi)), *phi.T, *(phi[:, i] * phi[:, j] for i, j in pairs)]
        psi.append(np.column_stack(cols))
        ys.append(t.column("alpha_vane_deg").to_numpy()[1:])
    p, y = np.vstack(psi), np.concatenate(ys)
    frols = FROLS(n_terms=N_TERMS, order_selection=False)
    frols.max_lag = 0  # the rows are already the regression rows
    _, piv, _ = frols.error_reduction_ratio(p, y.reshape(-1, 1), N_TERMS)
    piv = [int(i) for i in piv]
    coef, *_ = np.linalg.lstsq(p[:, piv], y, rcond=None)
    out.write_text(json.dumps({"columns": piv, "coefficients": coef.tolist()}) + "\n")


# ----------------------------------------------------------------------------- harness
def ensure_data() -> None:
    """The paper-size landing campaign (structure and estimation flights), flown unless a
    kept one of this version of the scenario, aircraft and JSBSim is there."""
    from aoa_vs.flightgen.campaign import campaign_flown
    from aoa_vs.flightgen.scenario import load_scenario

    text = (ROOT / "scenarios" / "landing.toml").read_text()
    lines = []
    in_val = False
    for line in text.splitlines():  # the validation split is not needed: no flights
        if line.startswith("[splits.validation]"):
            in_val = True
        elif line.startswith("["):
            in_val = False
        if in_val and line.startswith("flights"):
            line = "flights = 0"
        lines.append(line)
    WORK.mkdir(parents=True, exist_ok=True)
    scen = WORK / "landing-bench.toml"
    scen.write_text("\n".join(lines) + "\n")
    if campaign_flown([load_scenario(scen)], DATA):
        return
    subprocess.run([sys.executable, "-m", "aoa_vs", "generate", str(scen), "--out", str(DATA),
                    "--jobs", "2", "--force"], check=True)


def run(cmd: list[str], env: dict[str, str]) -> dict[str, float]:
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode() if proc.stderr else ""
    if status != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {err}")
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime,
            "peak_rss_mb": usage.ru_maxrss / 1024, "load_1min": (load0 + os.getloadavg()[0]) / 2}


def summary(rows: list[dict[str, float]]) -> dict[str, object]:
    out: dict[str, object] = {}
    for key in ("wall_s", "cpu_s", "peak_rss_mb"):
        vals = [r[key] for r in rows]
        out[key] = {"median": round(statistics.median(vals), 3), "min": round(min(vals), 3),
                    "max": round(max(vals), 3)}
    out["load_1min"] = [round(r["load_1min"], 2) for r in rows]
    return out


def in_process(config_path: Path) -> dict[str, object]:
    """The fit's numeric work alone: phases timed, tracemalloc peak of the whole fit."""
    import tracemalloc
    import warnings

    from aoa_vs.dataset import list_flight_files
    from aoa_vs.ident import FPNARX, FitConfig
    from aoa_vs.threads import blas_threads

    cfg = FitConfig.from_toml(config_path).replace(calibration={})
    struct = list_flight_files(DATA, "landing", "structure")
    est = list_flight_files(DATA, "landing", "estimation")
    with blas_threads(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Table-1 pooled matrix is rank-deficient
        FPNARX(cfg).fit(struct, est)  # warm
        t0 = time.perf_counter()
        a = FPNARX(cfg.replace(scheduling={})).fit(struct, struct[:1])
        t1 = time.perf_counter()
        FPNARX(cfg.replace(terms=tuple(a.terms_))).fit(est[:1], est)
        t2 = time.perf_counter()
        tracemalloc.start()
        FPNARX(cfg).fit(struct, est)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return {"phase_a_s": round(t1 - t0, 3), "phase_b_s": round(t2 - t1, 3),
            "traced_peak_mb": round(peak / 2**20, 1)}


def matrix_sizes(config_path: Path) -> dict[str, float]:
    """MB of the design's candidate matrix (every flight's regression rows x its candidates)
    and of its pooled regressor matrix (estimation flights x terms x basis), float64."""
    from aoa_vs.dataset import list_flight_files, read_columns
    from aoa_vs.ident import FitConfig
    from aoa_vs.ident.candidates import lagged_signals, max_lag, monomials
    from aoa_vs.ident.pooling import basis_names

    cfg = FitConfig.from_toml(config_path)
    signals = lagged_signals(cfg)
    lag = max_lag(signals)
    n_cand = len(monomials(len(signals), cfg.degree, constant=cfg.constant))
    n_terms = cfg.max_terms if cfg.selection != "all" else n_cand
    rows = {split: sum(len(read_columns(p, ["time_s"])[1]["time_s"]) - lag
                       for p in list_flight_files(DATA, "landing", split))
            for split in ("structure", "estimation")}
    n_pooled = n_terms * len(basis_names(cfg.scheduling))
    return {"candidates": n_cand, "candidate_matrix_mb": round(
                (rows["structure"] + rows["estimation"]) * n_cand * 8 / 2**20, 1),
            "pooled_columns": n_pooled,
            "pooled_matrix_mb": round(rows["estimation"] * n_pooled * 8 / 2**20, 1)}


def main() -> None:
    if "--sysidentpy" in sys.argv:
        i = sys.argv.index("--sysidentpy")
        sysidentpy_fit(Path(sys.argv[i + 1]), Path(sys.argv[i + 2]))
        return
    repeats = int(sys.argv[sys.argv.index("--repeats") + 1]) if "--repeats" in sys.argv else 5
    ensure_data()
    WORK.mkdir(parents=True, exist_ok=True)
    table1 = WORK / "table1.toml"
    table1.write_text(TABLE1)
    recommended = ROOT / "scenarios" / "fit-paper.toml"
    no_cal = WORK / "fit-paper-no-calibration.toml"  # the same design, the fit alone
    text = recommended.read_text()
    no_cal.write_text(text[: text.index("\n[calibration]")] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE",
                                                              "OPENBLAS_NUM_THREADS",
                                                              "OMP_NUM_THREADS",
                                                              "AOA_VS_BLAS_THREADS")}
    one = {**env, "OPENBLAS_NUM_THREADS": "1"}
    aoa = [sys.executable, "-m", "aoa_vs", "fit", str(DATA), "--regime", "landing", "--quiet",
           "--out", str(WORK / "model.json")]
    settings = {
        "aoa_vs_table1_blas1": (aoa + ["--config", str(table1)], env),
        "aoa_vs_table1_blas2": (aoa + ["--config", str(table1), "--blas-threads", "2"], env),
        "aoa_vs_table1_jobs2": (aoa + ["--config", str(table1), "--jobs", "2"], env),
        "aoa_vs_table1_threads1": (aoa + ["--config", str(table1), "--threads", "1"], env),
        "aoa_vs_recommended_blas1": (aoa + ["--config", str(recommended)], env),
        "aoa_vs_recommended_threads1": (aoa + ["--config", str(recommended), "--threads", "1"],
                                        env),
        "aoa_vs_recommended_fit_only_blas1": (aoa + ["--config", str(no_cal)], env),
        "imports_only": ([sys.executable, "-c", "import numpy, pyarrow.parquet, click, "
                          "aoa_vs.ident, aoa_vs.dataset"], env),
        "sysidentpy_blas1": ([sys.executable, __file__, "--sysidentpy", str(DATA),
                              str(WORK / "sysidentpy.json")], one),
        "sysidentpy_blas_default": ([sys.executable, __file__, "--sysidentpy", str(DATA),
                                     str(WORK / "sysidentpy.json")], env),
    }
    rows: dict[str, list[dict[str, float]]] = {k: [] for k in settings}
    uptime0 = os.getloadavg()
    for cmd, e in settings.values():  # warm-up: bytecode and page caches
        run(cmd, e)
    for k in range(repeats):
        for name, (cmd, e) in settings.items():
            rows[name].append(run(cmd, e))
            print(f"[{k + 1}/{repeats}] {name}: {rows[name][-1]}", flush=True)
    res = {name: summary(r) for name, r in rows.items()}
    ref_name = min(("sysidentpy_blas1", "sysidentpy_blas_default"),
                   key=lambda n: res[n]["wall_s"]["median"])
    ref = res[ref_name]["wall_s"]["median"]
    ref_cpu = res[ref_name]["cpu_s"]["median"]
    sizes = {"table1": matrix_sizes(table1), "recommended": matrix_sizes(recommended)}
    candidate_mb = sizes["table1"]["candidate_matrix_mb"]
    ratios = {name: {"wall": round(ref / res[name]["wall_s"]["median"], 1),
                     "cpu": round(ref_cpu / res[name]["cpu_s"]["median"], 1)}
              for name in settings if name.startswith("aoa_vs")}
    floor = res["imports_only"]["peak_rss_mb"]["median"]
    memory = {}
    for name in settings:
        if name == "imports_only":
            continue
        design = sizes["recommended" if "recommended" in name else "table1"]
        rss = res[name]["peak_rss_mb"]["median"]
        memory[name] = {"peak_rss_mb": rss, "above_import_floor_mb": round(rss - floor, 1),
                        "over_table1_candidate_matrix": round(rss / candidate_mb, 2),
                        "over_own_candidate_matrix": round(rss / design["candidate_matrix_mb"],
                                                           2),
                        "over_own_pooled_matrix": round(rss / design["pooled_matrix_mb"], 2)}
    doc = {
        "what": "aoa-vs fit, whole process (start to model file), paper size, vs SysIdentPy "
                "0.9.0 FROLS selecting 22 of the same 120 candidates on the same 40 flights",
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(),
                    "platform": platform.platform(),
                    "note": "shared 2-core machine (other sessions run on it): load average "
                            "recorded per run; medians of interleaved repeats"},
        "data": {"scenario": "scenarios/landing.toml, seed 101 (development seed), "
                             "validation split dropped", "structure_flights": 10,
                 "estimation_flights": 30, "duration_s": 90, "rate_hz": 50},
        "repeats": repeats,
        "load_1min_start_end": [round(uptime0[0], 2), round(os.getloadavg()[0], 2)],
        "candidate_matrix_mb": candidate_mb,
        "matrices": sizes,
        "import_floor_rss_mb": floor,
        "settings": res,
        "reference": ref_name,
        "speedup_vs_sysidentpy": ratios,
        "memory": memory,
        "in_process_table1_blas1": in_process(table1),
        "in_process_recommended_fit_blas1": in_process(recommended),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps(ratios, indent=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
