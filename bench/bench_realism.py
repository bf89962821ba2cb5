"""Before/after table of the simulation's realism: one change at a time on the ideal baseline.

Each variant regenerates the paper-size campaigns (``scenarios/{landing,takeoff,clean}.toml``:
structure 10 x 90 s, estimation 30 x 90 s, validation 28 x 100 s, light turbulence) with its
scenario overrides on top of the IDEAL baseline (the first measurement chain: IMU at the CG,
synchronous buses, first-order vane without gust lead, independent air-data errors, JSBSim's
Milspec turbulence on its own wind-aligned axes), fits ``scenarios/fit-paper.toml`` (the
recommended sensor, unchanged) and validates on the validation flights: max over flights of
the mean |error| (MSE, eq. 21) and of the peak |error| (PSE, eq. 22), in deg, against the true
AoA and against the measured vane signal (what the monitor and a flight-test comparison see).

Seeds: the DEVELOPMENT seeds of the team brief, scenario seed + 1000 k, k = 1, 2, 3 (k = 10,
20, ... are refused: REPORTED seeds, :mod:`aoa_vs.assess.seeds`); the table gives the median
and the worst of the three per regime and variant.

A variant is data (:class:`Variant`: a name, scenario overrides merged into every regime's
scenario, an aircraft name), so a new row is a few lines in :data:`VARIANTS`.

Variants that differ only in the measurement chain or the sensor figures share their JSBSim
flights: each (regime, seed) flies the flights once per distinct rest of the scenario
(aircraft, turbulence, ...) with :func:`aoa_vs.flightgen.flight.fly` and makes each variant's
log from the record with :func:`~aoa_vs.flightgen.flight.measure_flight`, which gives the
bytes ``aoa-vs generate`` gives for that variant's scenario (tested in
``tests/flightgen/test_flight.py``); attempts and rejections are those of the campaign
runner. Campaigns go to ``out/realism/<variant>/<regime>-<seed>/``; each result is cached as
JSON beside it, keyed by the scenario's hash (delete ``out/realism`` after a code change).

Usage: ``nice -n 10 python bench/bench_realism.py [--jobs 2] [--variants a,b] [--regimes
landing] [--seeds 1,2,3]``; writes ``bench/results/realism.md`` and ``realism.json`` (only when
every variant, regime and seed of the full table ran).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import copy
import dataclasses
import json
import os
import platform
import shutil
import statistics
import sys
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# this tree's package (the shared venv's editable install may be another checkout)
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aoa_vs.assess.metrics import mean_abs_error, peak_abs_error  # noqa: E402
from aoa_vs.assess.seeds import development_ks, development_offset, seeded_toml  # noqa: E402
from aoa_vs.dataset import flight_path, load_flights, write_flight  # noqa: E402
from aoa_vs.errors import ConfigError  # noqa: E402
from aoa_vs.fileio import write_text_atomic  # noqa: E402
from aoa_vs.flightgen.airframe import load_airframe  # noqa: E402
from aoa_vs.flightgen.campaign import flight_id, quiet_native_stdout  # noqa: E402
from aoa_vs.flightgen.conditions import draw_flight  # noqa: E402
from aoa_vs.flightgen.flight import effective_regime, fly, measure_flight  # noqa: E402
from aoa_vs.flightgen.scenario import parse_scenario  # noqa: E402
from aoa_vs.ident import FitConfig, fit_dataset  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
OUT = ROOT / "out" / "realism"
REGIMES = ("landing", "takeoff", "clean")
FIT_CONFIG = ROOT / "scenarios" / "fit-paper.toml"
#: Development seeds: scenario seed + 1000 k (team brief).
SEED_STEPS = (1, 2, 3)


@dataclass(frozen=True)
class Variant:
    """One row: scenario overrides on top of the ideal baseline, and the aircraft flown."""

    name: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    aircraft: str = "rj90"
    #: Overrides are applied on top of the baseline (False: on top of the scenario file).
    on_baseline: bool = True


#: The ideal baseline: the first chain, Milspec turbulence on JSBSim's own (wind) axes.
BASELINE = {"chain": {"preset": "ideal"},
            "turbulence": {"model": "milspec", "axes": "wind"}}

VARIANTS: tuple[Variant, ...] = (
    Variant("ideal baseline"),
    Variant("IMU 10 ft ahead of the CG", {"chain": {"imu_arm_ft": [10.0, 0.0, 0.0]}}),
    Variant("IMU 20 ft ahead of the CG", {"chain": {"imu_arm_ft": [20.0, 0.0, 0.0]}}),
    Variant("IMU 20 ft ahead, 3 ft below", {"chain": {"imu_arm_ft": [20.0, 0.0, 3.0]}}),
    Variant("bus hold alone (ADC 16 Hz, IRS/FCS 50 Hz)", {"chain": {"bus": {
        "adc": {"refresh_hz": 16.0}, "irs": {"refresh_hz": 50.0},
        "fcs": {"refresh_hz": 50.0}}}}),
    Variant("bus hold + latency (ADC 60 ms, IRS/FCS 20 ms)", {"chain": {"bus": {
        "adc": {"refresh_hz": 16.0, "latency_s": 0.06},
        "irs": {"refresh_hz": 50.0, "latency_s": 0.02},
        "fcs": {"refresh_hz": 50.0, "latency_s": 0.02}}}}),
    Variant("vane at its station with gust lead", {"chain": {"vane_gust_lead": True}}),
    Variant("second-order vane (8 Hz at 150 KEAS, damping 0.3)", {"chain": {"vane_order": 2}}),
    Variant("air data from pitot-static pressures", {"chain": {
        "airdata": "pitot-static", "static_position_error_std": 0.003}}),
    Variant("per-airframe residuals (IMU boresight, vane calibration)", {"chain": {
        "imu_misalignment_std_deg": 0.1, "vane_gain_residual_std": 0.02,
        "vane_offset_residual_std_deg": 0.2}}),
    Variant("gust axes along the flight path", {"turbulence": {"axes": "flight-path"}}),
    Variant("Tustin Dryden turbulence", {"turbulence": {"model": "tustin"}}),
    Variant("all together = realistic (the defaults)", {}, on_baseline=False),
)


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in, tables recursively (neither is changed)."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def scenario_data(variant: Variant, regime: str, step: int) -> dict[str, Any]:
    """The scenario mapping of one campaign of ``variant`` (development seed ``step``)."""
    path = ROOT / "scenarios" / f"{regime}.toml"
    text = seeded_toml(path.read_text(encoding="utf-8"), development_offset(step), str(path))
    data = tomllib.loads(text)
    data = merge(data, BASELINE) if variant.on_baseline else data
    data = merge(data, variant.overrides)
    data["aircraft"] = variant.aircraft
    data["name"] = regime
    return data


def slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name.lower()).strip("-")[:60]


def validation_errors(model, root: Path, regime: str) -> dict[str, float]:
    """Max MSE / max PSE over the validation flights, against the truth and the vane."""
    flights = load_flights(root, regime, "validation")
    out: dict[str, list[float]] = {"mse": [], "pse": [], "mse_vane": [], "pse_vane": []}
    for f in flights:
        y = np.asarray(model.simulate(f), dtype=float)
        lag = len(f) - len(y)
        for ref, suffix in (("alpha_true_deg", ""), ("alpha_vane_deg", "_vane")):
            e = y - f.data[ref].to_numpy()[lag:]
            out["mse" + suffix].append(mean_abs_error(e))
            out["pse" + suffix].append(peak_abs_error(e))
    return {f"max_{k}_deg": float(max(v)) for k, v in out.items()} | {"flights": len(flights)}


def _flight_key(sc) -> str:
    """What the JSBSim part of a campaign depends on: the scenario without chain and sensors."""
    d = sc.to_dict()
    for k in ("chain", "sensors", "name", "description"):
        d.pop(k, None)
    return json.dumps(d, sort_keys=True)


def _record_task(args) -> tuple[tuple[str, int], Any, dict, list[dict]]:
    """Fly one flight of the recording scenario: (key, draw, record, rejected attempts)."""
    sc, split, index, duration = args
    af = _airframe(sc.aircraft)
    reg = effective_regime(af, sc)
    rejected: list[dict] = []
    for attempt in range(sc.simulation.max_attempts):
        draw = draw_flight(sc, reg, split, index, attempt)
        with quiet_native_stdout():
            res = fly(sc, af, draw, duration, flight_id(sc, split, index), keep_record=True)
        if res.ok:
            return (split, index), draw, res.record, rejected
        rejected.append({"attempt": attempt, "reason": res.reason, **draw.conditions(),
                         "seeds": draw.seeds()})
    raise RuntimeError(f"{sc.source}: {split} {index}: every attempt rejected: "
                       f"{rejected[-1]['reason']}")


def record_flights(sc, jobs: int) -> list:
    """Every flight of ``sc`` flown once, with the tail the vane's gust lead needs."""
    rec = dataclasses.replace(sc, chain=dataclasses.replace(sc.chain, vane_gust_lead=True))
    tasks = [(rec, split, i, spec.duration_s) for split, spec in sc.splits.items()
             for i in range(spec.flights)]
    if jobs <= 1:
        return [_record_task(t) for t in tasks]
    with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_record_task, tasks, chunksize=4))


def write_campaign(sc, flown: list, root: Path) -> None:
    """The variant's campaign files from the shared records (as the campaign runner writes)."""
    af = _airframe(sc.aircraft)
    if root.exists():
        shutil.rmtree(root)
    for (split, index), draw, record, rejected in flown:
        fid = flight_id(sc, split, index)
        frame, meta = measure_flight(sc, af, draw, fid, record)
        meta = dataclasses.replace(meta, extra={**meta.extra, "rejected_attempts": rejected,
                                                "duration_s": sc.splits[split].duration_s})
        write_flight(flight_path(root, sc.regime, split, fid), frame, meta)


_AF: dict[str, Any] = {}


def _airframe(name: str):
    if name not in _AF:
        _AF[name] = load_airframe(name)
    return _AF[name]


def run_group(variants: list[Variant], regime: str, step: int, jobs: int, cfg: FitConfig,
              pool) -> list[dict]:
    """Every variant of one (regime, seed): flights shared where only the chain differs."""
    scs = {}
    for v in variants:
        data = scenario_data(v, regime, step)
        scs[v.name] = parse_scenario(data, source=f"{regime}.toml ({v.name}, seed "
                                                  f"{data['seed']})")
    results, records = [], {}
    for v in variants:
        sc = scs[v.name]
        base = OUT / slug(v.name) / f"{regime}-{step}"
        cache = base / "result.json"
        if cache.is_file():
            got = json.loads(cache.read_text())
            if got.get("scenario_hash") == sc.digest:
                results.append(got)
                continue
        t0 = time.perf_counter()
        key = _flight_key(sc)
        if key not in records:
            records = {key: record_flights(sc, jobs)}  # one set in memory at a time
        write_campaign(sc, records[key], base / "data")
        t1 = time.perf_counter()
        model = fit_dataset(base / "data", regime, cfg, executor=pool)
        res = validation_errors(model, base / "data", regime)
        res.update({"variant": v.name, "regime": regime, "seed": sc.seed,
                    "scenario_hash": sc.digest, "generate_s": t1 - t0,
                    "fit_validate_s": time.perf_counter() - t1})
        cache.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(cache, json.dumps(res, indent=1, sort_keys=True))
        results.append(res)
    return results


def aggregate(results: list[dict]) -> dict[str, dict[str, dict[str, float]]]:
    """variant -> regime -> {median/worst of each error over the seeds}."""
    table: dict[str, dict[str, dict[str, float]]] = {}
    for v in dict.fromkeys(r["variant"] for r in results):
        table[v] = {}
        for reg in REGIMES:
            rows = [r for r in results if r["variant"] == v and r["regime"] == reg]
            if not rows:
                continue
            cell: dict[str, float] = {"seeds": len(rows)}
            for k in ("max_mse_deg", "max_pse_deg", "max_mse_vane_deg", "max_pse_vane_deg"):
                vals = [r[k] for r in rows]
                cell[f"median_{k}"] = float(statistics.median(vals))
                cell[f"worst_{k}"] = float(max(vals))
            table[v][reg] = cell
    return table


def markdown(table: dict, seeds: dict[str, list[int]], host: str, minutes: float) -> str:
    def cells(c: dict | None, suffix: str) -> str:
        if c is None:
            return "- | -"
        n = len(SEED_STEPS)
        few = "" if c["seeds"] == n else f" ({c['seeds']:.0f} of {n} seeds)"
        return (f"{c[f'median_max_mse{suffix}_deg']:.3f} / {c[f'median_max_pse{suffix}_deg']:.3f}"
                f" | {c[f'worst_max_mse{suffix}_deg']:.3f} / {c[f'worst_max_pse{suffix}_deg']:.3f}"
                + few)

    head = ("| change (one at a time on the ideal baseline) | "
            + " | ".join(f"{r} median | {r} worst" for r in REGIMES) + " |")
    sep = "|---|" + "---:|" * (2 * len(REGIMES))
    lines = [
        "# Realism of the simulation, one change at a time (`bench/bench_realism.py`)",
        "",
        "Paper-size campaigns (scenarios/{landing,takeoff,clean}.toml: structure 10 x 90 s, "
        "estimation 30 x 90 s, validation 28 x 100 s, light turbulence) regenerated per row, "
        "`scenarios/fit-paper.toml` fitted (unchanged), errors on the 28 validation flights: "
        "max MSE / max PSE in deg (eqs. 21-22). Median and worst over the development seeds "
        + ", ".join(f"{r} {', '.join(map(str, s))}" for r, s in seeds.items()) + ".",
        "",
        "Baseline = the ideal chain (IMU at the CG, synchronous buses, first-order vane "
        "without gust lead, independent air-data errors) with JSBSim's Milspec turbulence on "
        "its wind-aligned axes. Last row = the realistic chain and the turbulence defaults "
        "(Tustin, flight-path axes): what `aoa-vs generate` now produces.",
        "",
        "Against the true AoA (what the sensor is designed for):",
        "",
        head, sep,
    ]
    for v, regs in table.items():
        lines.append(f"| {v} | " + " | ".join(cells(regs.get(r), "") for r in REGIMES) + " |")
    lines += ["", "Against the measured vane signal (what the monitor and a flight-test "
                  "comparison see; the vane rows change this reference):", "", head, sep]
    for v, regs in table.items():
        lines.append(f"| {v} | " + " | ".join(cells(regs.get(r), "_vane") for r in REGIMES)
                     + " |")
    lines += ["", f"Run time {minutes:.0f} min on {host}.", ""]
    return "\n".join(lines)


def host() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--variants", default="", help="comma-separated row numbers (0-based)")
    ap.add_argument("--regimes", default=",".join(REGIMES))
    ap.add_argument("--seeds", default=",".join(map(str, SEED_STEPS)),
                    help="k of seed+1000k (1,2,3 or 4-7; not a multiple of 10)")
    ap.add_argument("--report-only", action="store_true",
                    help="write the tables from the runs cached so far (no flying, no fitting)")
    a = ap.parse_args(argv)
    if a.report_only:
        return report(cached_results(), time.perf_counter())
    rows = [VARIANTS[int(i)] for i in a.variants.split(",")] if a.variants else list(VARIANTS)
    regimes = [r for r in a.regimes.split(",") if r]
    try:
        steps = development_ks(a.seeds, "--seeds")
    except ConfigError as exc:
        ap.error(str(exc))
    cfg = FitConfig.from_toml(FIT_CONFIG)
    t0 = time.perf_counter()
    results = []
    # Rows sharing flights run one after the other: sort by what the flights depend on.
    with cf.ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for k in steps:  # every regime's first seed first: a partial run covers the regimes
            for reg in regimes:
                keyed = sorted(rows, key=lambda v: _flight_key(parse_scenario(
                    scenario_data(v, reg, k), source=v.name)))
                for r in run_group(keyed, reg, k, a.jobs, cfg, pool):
                    print(f"{r['variant']} | {reg} seed {r['seed']}: MSE {r['max_mse_deg']:.3f}"
                          f" PSE {r['max_pse_deg']:.3f} (vane {r['max_mse_vane_deg']:.3f} / "
                          f"{r['max_pse_vane_deg']:.3f})", flush=True)
                    results.append(r)
    order = {v.name: i for i, v in enumerate(VARIANTS)}
    results.sort(key=lambda r: (order[r["variant"]], REGIMES.index(r["regime"]), r["seed"]))
    if len(rows) != len(VARIANTS):
        print("partial run (a subset of the variants): bench/results/realism.* not written")
        return 0
    return report(results, t0)


def cached_results() -> list[dict]:
    """Every cached run of the current variants whose scenario is still the same."""
    out = []
    for v in VARIANTS:
        for reg in REGIMES:
            for k in SEED_STEPS:
                cache = OUT / slug(v.name) / f"{reg}-{k}" / "result.json"
                if not cache.is_file():
                    continue
                sc = parse_scenario(scenario_data(v, reg, k), source=v.name)
                got = json.loads(cache.read_text())
                if got.get("scenario_hash") == sc.digest:
                    out.append(got)
    return out


def report(results: list[dict], t0: float) -> int:
    """Write bench/results/realism.md and .json (marked incomplete if runs are missing)."""
    n_all = len(VARIANTS) * len(REGIMES) * len(SEED_STEPS)
    complete = len(results) == n_all
    table = aggregate(results)
    seeds = {reg: sorted({r["seed"] for r in results if r["regime"] == reg}) for reg in REGIMES}
    minutes = sum(r["generate_s"] + r["fit_validate_s"] for r in results) / 60.0
    RESULTS.mkdir(parents=True, exist_ok=True)
    text = markdown(table, seeds, host(), minutes)
    if not complete:
        text = text.replace("\n", f"\n\n**Incomplete: {len(results)} of {n_all} campaigns "
                            "have run; a cell gives the median and worst of the seeds that ran "
                            "(seeds per cell in realism.json).**\n", 1)
    write_text_atomic(RESULTS / "realism.md", text)
    write_text_atomic(RESULTS / "realism.json", json.dumps(
        {"table": table, "runs": results, "seeds": seeds, "fit_config": "scenarios/fit-paper.toml",
         "baseline": BASELINE, "variants": [{"name": v.name, "overrides": v.overrides,
                                             "aircraft": v.aircraft,
                                             "on_baseline": v.on_baseline} for v in VARIANTS],
         "complete": complete, "host": host(), "wall_s": time.perf_counter() - t0},
        indent=1, sort_keys=True))
    print(f"wrote {RESULTS / 'realism.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
