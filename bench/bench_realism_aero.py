"""Measured effect of each aircraft/flight-condition change of issue 12 on the recommended sensor.

    .venv/bin/python bench/bench_realism_aero.py [--out out/realism-aero] [--jobs 2]
        [--states baseline,bend,mach,approach,crew,cruise] [--seeds 1,2,3]

Each *state* adds one change to the previous one:

========== ===================================================================================
baseline   the branch point on ``main`` (a detached git worktree of ``git merge-base HEAD main``)
bend       + the bending lift curve (the baseline's configurations, no Mach effects)
mach       + Mach effects on lift, pitching moment and drag (compressibility, tuck, Korn/Lock)
approach   + the final configurations: flaps-40 CL0 1.41 -> 1.05 (approach AoA +3..+6 deg),
             slopes and CLmax retuned to keep stall AoA/CLmax, neutral point 48 -> 50 % MAC,
             pitch damping Cmq -35 -> -48, Cm_alphadot -12 -> -16 (Level 1 kept)
crew       + crew speeds (VREF + wind additive, V2 + 10..20 kt): landing and take-off only
cruise     + cruise in the clean campaign (half the flights FL250-390, M 0.60-0.80): clean only
========== ===================================================================================

The states before ``approach`` build the rj90 from this tree's ``aircraft/rj90/build_rj90.py``
with the baseline's configuration parameters (and ``MACH_EFFECTS`` off for ``bend``) into a
temporary aircraft folder that ``AOA_VS_AIRCRAFT_PATH`` puts first; the states before ``crew``
fly the baseline's scenario files with ``speed = "uniform"`` (their old draws). For every state
and DEVELOPMENT seed (scenario seed + 1000 k, k in ``--seeds``; k = 10, 20, ... are refused,
being REPORTED seeds: :mod:`aoa_vs.assess.seeds`) the paper-size campaigns are
generated, ``scenarios/fit-paper.toml`` is fitted and validated against the true AoA: max MSE
and max PSE over the 28 validation flights (eqs. 21-22), and the same model on the noise-free
inputs. Writes ``bench/results/realism-aero.md`` and ``.json``: median and worst over the seeds.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aoa_vs.assess.seeds import development_ks, development_offset, seeded_toml  # noqa: E402
from aoa_vs.errors import ConfigError  # noqa: E402

RESULTS = ROOT / "bench" / "results"
REGIMES = ("landing", "takeoff", "clean")
STATES = {  # name -> (label, regimes measured)
    "baseline": ("baseline (main at the branch point)", REGIMES),
    "bend": ("+ bending lift curve", REGIMES),
    "mach": ("+ Mach effects (lift slope, CLmax, tuck, drag rise)", REGIMES),
    "approach": ("+ approach attitude (flaps-40 CL0 1.05; configurations retuned)", REGIMES),
    "crew": ("+ crew speeds (VREF + wind additive, V2 + 10..20 kt)", ("landing", "takeoff")),
    "cruise": ("+ cruise in the clean campaign (FL250-390, M 0.60-0.80)", ("clean",)),
}

#: Builder parameters the ``approach`` state retunes; ``bend`` and ``mach`` keep the baseline's.
BASELINE_PARAMETERS = ("X_NP_MAC", "CMA_PER_DEG", "CMQ", "CMADOT", "CLQ", "CLADOT")

#: Run inside the state's tree (PYTHONPATH) after generation and fit: one JSON line.
_ASSESS = r"""
import json, sys
import numpy as np
from aoa_vs.assess.validate import VS, VS_NOISE_FREE, assess
from aoa_vs.dataset import load_flights
models, data, regime = sys.argv[1], sys.argv[2], sys.argv[3]
a = assess([models], data, baselines=False, noise_study=True, splits=("validation",))
out = {}
for est in (VS, VS_NOISE_FREE):
    per = [r.metrics[est] for r in a.results if est in r.metrics]
    out[est] = {"max_mse_deg": max(m.mean_abs_error_deg for m in per),
                "max_pse_deg": max(m.peak_abs_error_deg for m in per), "flights": len(per)}
fl = load_flights(data, regime)
theta = [float(np.mean(f.data["theta_true_deg"])) for f in fl]
alpha = [float(np.mean(f.data["alpha_true_deg"])) for f in fl]
out["flights"] = {"n": len(fl), "negative_mean_pitch": int(sum(t < 0 for t in theta)),
                  "mean_aoa_deg": [min(alpha), max(alpha)],
                  "mach_max": max(float(f.data["mach_true_mach"].max()) for f in fl),
                  "altitude_max_ft": max(float(f.data["altitude_true_ft"].max()) for f in fl)}
print(json.dumps(out))
"""


def _run(cmd: list[str], env: dict[str, str], log: Path) -> str:
    # cwd: the log's folder, so that `python -m` does not import this tree from the cwd.
    with log.open("a") as fh:
        fh.write("$ " + " ".join(cmd) + "\n")
        fh.flush()
        proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=fh, text=True,
                              cwd=log.parent)
        fh.write(proc.stdout[-4000:] + "\n")
    if proc.returncode:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}; see {log}")
    return proc.stdout


def baseline_tree(out: Path) -> Path:
    """A detached worktree of the merge base with main (created once)."""
    base = subprocess.run(["git", "merge-base", "HEAD", "main"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip()
    tree = out / "trees" / f"main-{base[:10]}"
    if not (tree / "aoa_vs").is_dir():
        tree.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), base], cwd=ROOT,
                       check=True, capture_output=True)
    return tree


def _commit(tree: Path) -> str:
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tree, check=True,
                          capture_output=True, text=True).stdout.strip()


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def build_variant(state: str, base: Path, dest: Path) -> Path:
    """The rj90 of the ``bend``/``mach`` states: this builder, the baseline's configurations."""
    folder = dest / "aircraft"
    if (folder / "rj90" / "rj90.xml").is_file():
        return folder
    new = _load(ROOT / "aircraft" / "rj90" / "build_rj90.py", f"build_rj90_{state}")
    old = _load(base / "aircraft" / "rj90" / "build_rj90.py", "build_rj90_baseline")
    new.CONFIGS = tuple(new.Config(**dataclasses.asdict(c)) for c in old.CONFIGS)
    for name in BASELINE_PARAMETERS:  # the baseline's stability derivatives too
        setattr(new, name, getattr(old, name))
    new.MACH_EFFECTS = state != "bend"
    (folder / "rj90" / "Engines").mkdir(parents=True, exist_ok=True)
    (folder / "rj90" / "rj90.xml").write_text(new.aircraft_xml(), encoding="utf-8")
    (folder / "rj90" / "Engines" / "rj90_tf14k.xml").write_text(new.engine_xml(),
                                                                encoding="utf-8")
    shutil.copy(base / "aircraft" / "rj90.toml", folder / "rj90.toml")
    return folder


def scenario_copy(src: Path, dest: Path, k: int, uniform: bool) -> Path:
    """``src`` with seed + 1000 k (a development seed), optionally ``speed = "uniform"``."""
    text = seeded_toml(src.read_text(encoding="utf-8"), development_offset(k), str(src))
    if uniform and not re.search(r"^speed\s*=", text, re.M):
        text = re.sub(r"^\[conditions\][^\n]*\n", lambda m: m.group(0) + 'speed = "uniform"\n',
                      text, count=1, flags=re.M)
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(text, encoding="utf-8")
    return dest


def measure(state: str, k: int, out: Path, jobs: int) -> dict[str, dict]:
    """Generate, fit and validate one state at one development seed (cached in ``out``)."""
    work = out / state / f"k{k}"
    done = work / "result.json"
    if done.is_file():
        return json.loads(done.read_text())
    base = baseline_tree(out)
    work.mkdir(parents=True, exist_ok=True)
    log = work / "log.txt"
    regimes = STATES[state][1]
    tree = base if state == "baseline" else ROOT
    env = {**os.environ, "PYTHONPATH": str(tree)}
    env.pop(  # the baseline's own lookup must not see a variant folder
        "AOA_VS_AIRCRAFT_PATH", None)
    if state in ("bend", "mach"):
        env["AOA_VS_AIRCRAFT_PATH"] = str(build_variant(state, base, work))
    scen_dir = (base if state in ("baseline", "bend", "mach", "approach") else ROOT) / "scenarios"
    files = [scenario_copy(scen_dir / f"{r}.toml", work / "scenarios" / f"{r}.toml", k,
                           uniform=state in ("bend", "mach", "approach")) for r in regimes]
    data, models = work / "data", work / "models"
    py = sys.executable
    t0 = time.perf_counter()
    _run([py, "-m", "aoa_vs", "generate", *map(str, files), "--out", str(data), "--jobs",
          str(jobs)], env, log)
    _run([py, "-m", "aoa_vs", "fit", str(data), "--out", str(models), "--config",
          str(ROOT / "scenarios" / "fit-paper.toml"), "--jobs", str(jobs)], env, log)
    res = {}
    for r in regimes:
        res[r] = json.loads(_run([py, "-c", _ASSESS, str(models / f"{r}.json"), str(data), r],
                                 env, log).strip().splitlines()[-1])
    res["_wall_s"] = time.perf_counter() - t0
    res["_commit"] = _commit(tree)
    done.write_text(json.dumps(res, indent=1))
    shutil.rmtree(data / "regime=landing", ignore_errors=True)  # keep out/ small
    shutil.rmtree(data / "regime=takeoff", ignore_errors=True)
    shutil.rmtree(data / "regime=clean", ignore_errors=True)
    return res


def _stats(values: list[float]) -> tuple[float, float]:
    return statistics.median(values), max(values)


def tables(results: dict[str, dict[int, dict]], command: str) -> tuple[str, dict]:
    rows, payload = [], []
    all_seeds = sorted({k for per_seed in results.values() for k in per_seed})
    for state, per_seed in results.items():
        seeds = sorted(per_seed)
        for regime in STATES[state][1]:
            vals = [per_seed[k][regime] for k in seeds]
            mse = _stats([v["fp-narx"]["max_mse_deg"] for v in vals])
            pse = _stats([v["fp-narx"]["max_pse_deg"] for v in vals])
            nf = _stats([v["fp-narx-noise-free-inputs"]["max_pse_deg"] for v in vals])
            neg = [v["flights"]["negative_mean_pitch"] for v in vals]
            n = vals[0]["flights"]["n"]
            aoa = (min(v["flights"]["mean_aoa_deg"][0] for v in vals),
                   max(v["flights"]["mean_aoa_deg"][1] for v in vals))
            mach = max(v["flights"]["mach_max"] for v in vals)
            alt = max(v["flights"]["altitude_max_ft"] for v in vals)
            payload.append({"change": STATES[state][0], "state": state, "regime": regime,
                            "max_mse_median_deg": mse[0], "max_mse_worst_deg": mse[1],
                            "max_pse_median_deg": pse[0], "max_pse_worst_deg": pse[1],
                            "noise_free_pse_median_deg": nf[0], "noise_free_pse_worst_deg": nf[1],
                            "negative_mean_pitch_flights": neg, "flights": n,
                            "mean_aoa_range_deg": list(aoa), "mach_max": mach,
                            "altitude_max_ft": alt, "seeds_k": seeds})
            rows.append(f"| {STATES[state][0]} | {regime} | {len(seeds)} | {mse[0]:.3f} | "
                        f"{mse[1]:.3f} | "
                        f"{pse[0]:.3f} | {pse[1]:.3f} | {nf[0]:.3f} | {nf[1]:.3f} | "
                        f"{'/'.join(map(str, neg))} of {n} | {aoa[0]:.1f} .. {aoa[1]:.1f} | "
                        f"{mach:.2f} / {alt / 1000:.0f} |")
    md = "\n".join([
        "# Issue 12, aircraft and flight conditions: effect of each change on the recommended "
        "sensor", "",
        "`scenarios/fit-paper.toml` fitted on the paper-size campaigns of each state (structure "
        "10 x 90 s, estimation 30 x 90 s, validation 28 x 100 s, light turbulence) and validated "
        "on the 28 validation flights against the true AoA. max MSE = max over flights of mean "
        "|e| (eq. 21), max PSE = max over flights of peak |e| (eq. 22), degrees; median and "
        "worst over the DEVELOPMENT seeds scenario seed + 1000 k, k = "
        f"{', '.join(map(str, all_seeds))} (column 'seeds': how many a row has)"
        " (landing 1101.., takeoff 1202.., clean 1303..). Noise-free inputs: the same model on "
        "the `_true` input columns (the review's noise-free-input PSE). Each row adds one "
        "change to the row above it (states: `bench/bench_realism_aero.py`).", "",
        "| change | regime | seeds | max MSE median | max MSE worst | max PSE median | "
        "max PSE worst | noise-free PSE median | noise-free PSE worst | flights with mean "
        "pitch < 0 (per seed) | mean AoA per flight deg | max Mach / altitude kft |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        *rows, "", f"Command: `{command}`", ""])
    return md, {"rows": payload, "command": command, "seeds_k": all_seeds}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "realism-aero")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--states", default=",".join(STATES))
    ap.add_argument("--seeds", default="1,2,3",
                    help="k of the development seeds seed + 1000 k (1,2,3 or 4-7; not a "
                         "multiple of 10)")
    ap.add_argument("--note", default="", help="a line added under the table (e.g. commits)")
    args = ap.parse_args(argv)
    states = [s.strip() for s in args.states.split(",") if s.strip()]
    bad = [s for s in states if s not in STATES]
    if bad:
        raise SystemExit(f"--states: unknown state(s) {', '.join(bad)} (one of "
                         f"{', '.join(STATES)})")
    try:
        seeds = development_ks(args.seeds, "--seeds")
    except ConfigError as exc:
        ap.error(str(exc))
    out = args.out.resolve()
    results: dict[str, dict[int, dict]] = {s: {} for s in states}
    for k in seeds:  # seed-major: a partial run has every change at the first seeds
        for state in states:
            t0 = time.perf_counter()
            results[state][k] = measure(state, k, out, args.jobs)
            print(f"{state} k={k}: {time.perf_counter() - t0:.0f} s", flush=True)
            write_tables(results, states, args.seeds, args.note)
    print(write_tables(results, states, args.seeds, args.note))
    return 0


def write_tables(results: dict[str, dict[int, dict]], states: list[str], seeds: str,
                 note: str = "") -> str:
    """Write the tables of what is measured so far (each row: the seeds it has)."""
    command = ("nice -n 10 .venv/bin/python bench/bench_realism_aero.py --states "
               f"{','.join(states)} --seeds {seeds}")
    md, payload = tables({s: r for s, r in results.items() if r}, command)
    if note:
        md += f"{note}\n"
        payload["note"] = note
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "realism-aero.md").write_text(md, encoding="utf-8")
    (RESULTS / "realism-aero.json").write_text(json.dumps(payload, indent=1) + "\n",
                                               encoding="utf-8")
    return md


if __name__ == "__main__":
    sys.exit(main())
