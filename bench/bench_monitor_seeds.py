"""The vane monitor with the in-flight calibrated sensor, over seeds (issue 11, item 4).

    python bench/bench_monitor_seeds.py [--seeds reported|development] [--k 1,2,3]
        [--regimes landing,takeoff,clean] [--validation-flights N] [--jobs 2]
        [--compare/--no-compare] [--out out/monitor-seeds] [--results bench/results]

Per regime and seed k it flies ``scenarios/faults-<regime>.toml`` with its seed moved by
``10000 k`` (``--seeds reported``, the team's REPORTED seeds) or ``1000 k`` (development;
k = 10, 20, ... are refused, being the REPORTED k = 1, 2, ...: :mod:`aoa_vs.assess.seeds`),
fits the monitor's sensor (``scenarios/fit-monitor-<regime>.toml`` where there is one, else
``scenarios/fit-monitor.toml``, plus the ``[calibration]`` table of
``examples/calibration.toml``, so the model learns its calibration) and runs ``aoa-vs
monitor``'s :func:`aoa_vs.monitor.report.monitor_dataset` with the in-flight calibrated
sensor (and, with ``--compare``, without it). Every fault-free validation flight is also
flown again with its vane stuck from its first sample (:func:`aoa_vs.monitor.calibrated.
stuck_from_start`): the monitor must catch it or the calibration refuse.

Writes ``monitor-calibrated.md`` and ``monitor-calibrated.json`` into ``--results`` when the
run is REPORTED (a development run writes them under ``--out``): per regime and
seed the issue's targets (stuck >= 2 deg within 1 s and drift >= 1 deg/s within 2 s in
>= 99 %, no false alarm on the fault-free flights, stuck from t = 0 caught or refused in
100 %), the median and the worst seed. ``--validation-flights`` flies only the first N
validation flights of each campaign (the same flights as the full campaign's first N: a
flight's draws depend on the seed, split and index only), and the results say so.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import click
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs.assess.paper import seeded  # noqa: E402
from aoa_vs.assess.seeds import (  # noqa: E402
    DEVELOPMENT_STEP,
    REPORTED_STEP,
    development_ks,
    parse_ks,
    step_offset,
)
from aoa_vs.calibration import read_design  # noqa: E402
from aoa_vs.errors import AoaVsError, ConfigError  # noqa: E402
from aoa_vs.fileio import json_text, write_text_atomic  # noqa: E402
from aoa_vs.flightgen.airframe import load_airframe  # noqa: E402
from aoa_vs.flightgen.campaign import campaign_flown, run_campaign  # noqa: E402
from aoa_vs.flightgen.scenario import SplitSpec, load_scenario  # noqa: E402
from aoa_vs.ident import FitConfig, fit_dataset  # noqa: E402
from aoa_vs.monitor.detector import MonitorConfig  # noqa: E402
from aoa_vs.monitor.report import monitor_dataset  # noqa: E402

REGIMES = ("landing", "takeoff", "clean")
SEED_STEPS = {"reported": REPORTED_STEP, "development": DEVELOPMENT_STEP}
#: (summary target key, label, format)
TARGETS = (
    ("stuck_2deg_within_1s", "stuck >= 2 deg within 1 s (>= 99 %)"),
    ("drift_1dps_within_2s", "drift >= 1 deg/s within 2 s (>= 99 %)"),
    ("no_false_alarm_light", "false alarms on fault-free flights (0)"),
    ("stuck_from_start_caught_or_refused", "stuck from t = 0 caught or refused (100 %)"),
)


def campaign(regime: str, k: int, step: int, validation_flights: int | None):
    """``scenarios/faults-<regime>.toml`` at seed ``seed + step k`` (first N validation
    flights when given)."""
    (sc,) = seeded([REPO / "scenarios" / f"faults-{regime}.toml"], step_offset(step, k))
    if validation_flights is not None:
        v = sc.splits["validation"]
        sc = replace(sc, splits={**sc.splits, "validation": SplitSpec(
            min(validation_flights, v.flights), v.duration_s)})
    return sc


def aircraft_identity(regime: str) -> dict[str, str]:
    """The aircraft a regime's campaigns fly and the SHA-256 of its description and JSBSim
    model (:func:`aoa_vs.flightgen.airframe.airframe_sha256`), so a run records what it flew.
    (``description_sha256`` in results written before: the description file alone.)"""
    name = load_scenario(REPO / "scenarios" / f"faults-{regime}.toml").aircraft
    return {"name": name, "sha256": load_airframe(name).sha256}


def fit_config_path(regime: str) -> Path:
    """The monitor sensor's fit configuration of ``regime``: its own file where there is one
    (clean: pooled on Mach), else the shared one."""
    own = REPO / "scenarios" / f"fit-monitor-{regime}.toml"
    return own if own.is_file() else REPO / "scenarios" / "fit-monitor.toml"


def fit_config(regime: str) -> FitConfig:
    cfg = FitConfig.from_toml(fit_config_path(regime))
    return cfg.replace(calibration=read_design(REPO / "examples" / "calibration.toml"))


def fit_config_sha256(regime: str) -> str:
    """SHA-256 of the monitor sensor's configuration as fitted (the parsed design with its
    calibration, comments aside): a file of the same name can hold another design."""
    return hashlib.sha256(json_text(asdict(fit_config(regime))).encode()).hexdigest()


def generate(root: Path, sc: Any, jobs: int, log) -> Path:
    """Fly the campaign into ``root/data`` unless it is there, of this scenario and aircraft
    (stale flights are replaced: the folder is the bench's own)."""
    data = root / "data"
    if not campaign_flown([sc], data):
        s = run_campaign([sc], data, jobs=jobs, force=True)
        log(f"{sc.name} seed {sc.seed}: {s.generated} flights in {s.wall_s:.0f} s")
    return data


def run_one(root: Path, regime: str, sc: Any, jobs: int, compare: bool, log) -> dict[str, Any]:
    """Generate (unless present), fit and monitor one campaign; the monitor summaries."""
    t0 = time.perf_counter()
    data = generate(root, sc, jobs, log)
    model_path = root / "model.json"
    if not model_path.is_file():
        fit_dataset(data, regime, fit_config(regime)).save(model_path)
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        def run(name: str, **kw: Any) -> dict[str, Any]:
            done = finished(root / name, data)
            return done if done is not None else monitor_dataset(
                model_path, data, root / name, figures=False, executor=pool, **kw)

        out = {"seed": sc.seed, "calibrated": run("monitor-calibrated")}
        if compare:
            out["uncalibrated"] = run("monitor-uncalibrated", in_flight_calibration=False)
    # a comparison with the former design (3 deg shift throughout) when one was run on the
    # same flights (MonitorConfig(bias_calibrated_deg=3.0) into monitor-former-design/)
    former = root / "monitor-former-design" / "summary.json"
    if former.is_file():
        out["former"] = json.loads(former.read_text())
    log(f"{sc.name} seed {sc.seed}: monitored in {time.perf_counter() - t0:.0f} s")
    return out


def finished(report: Path, data: Path) -> dict[str, Any] | None:
    """The summary of a monitor report already written for ``data`` with today's default
    monitor design (a cell run earlier, e.g. while the other campaigns were flown), else None."""
    path = report / "summary.json"
    if not path.is_file():
        return None
    s = json.loads(path.read_text())
    split = data / f"regime={s.get('regime')}" / "split=validation"
    n = sum(1 for _ in split.glob("*.parquet"))
    # the calibration window is the model's (monitor_dataset sets it)
    design = {k: v for k, v in json.loads(json_text(asdict(MonitorConfig()))).items()
              if k != "calibrated_after_s"}
    used = {k: v for k, v in s.get("config", {}).items() if k != "calibrated_after_s"}
    # ... and each test's own inflation (summaries before it lack variance_inflation)
    same = (design == used and s.get("flights", {}).get("total") == n
            and "variance_inflation" in s.get("noise_model", {}))
    return s if same else None


def seed_row(s: dict[str, Any]) -> dict[str, Any]:
    """The figures of one regime and seed from a monitor summary."""
    t = s["targets"]
    ifc = s.get("in_flight_calibration", {})
    row: dict[str, Any] = {"flights": s["flights"]["total"], "faulty": s["flights"]["faulty"]}
    for key in ("stuck_2deg_within_1s", "drift_1dps_within_2s"):
        row[key] = {"n": t[key]["n"], "rate": t[key]["monitor"]["rate"],
                    "met": t[key]["monitor"]["met"]}
    fa = t["no_false_alarm_light"]
    row["no_false_alarm_light"] = {"n": fa["flights"], "met": fa["monitor"]["met"],
                                   "false_alarms": fa["monitor"]["false_alarms"]}
    if "stuck_from_start_caught_or_refused" in t:
        sfs = ifc["stuck_from_start"]
        row["stuck_from_start_caught_or_refused"] = {
            "n": sfs["flights"], "rate": sfs["rate"], "met": sfs["target"]["met"],
            "caught": sfs["caught"], "refused": sfs["refused"], "absorbed": sfs["absorbed"]}
    if ifc:
        row["cal_states"] = ifc["states"]
        row["fault_free_refused"] = ifc["fault_free_refused"]
        row["faults_in_window"] = ifc["faults_in_window"]
    row["drift_median_delay_s"] = s["monitor"]["detection"].get("drift", {}).get(
        "delay", {}).get("median_s")
    return row


def combine(rows: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """Median and worst seed of each target (rates: lowest is worst; alarms: highest)."""
    out: dict[str, Any] = {}
    for key, _ in TARGETS:
        vals = [r[key] for r in rows.values() if key in r]
        if not vals:
            continue
        if key == "no_false_alarm_light":
            x = np.array([v["false_alarms"] for v in vals], float)
            out[key] = {"median": float(np.median(x)), "worst": float(x.max()),
                        "met_every_seed": all(v["met"] for v in vals)}
        else:
            x = np.array([np.nan if v["rate"] is None else v["rate"] for v in vals], float)
            out[key] = {"median": float(np.nanmedian(x)) if np.isfinite(x).any() else None,
                        "worst": float(np.nanmin(x)) if np.isfinite(x).any() else None,
                        "met_every_seed": all(v["met"] for v in vals)}
    return out


def _cell(key: str, v: dict[str, Any] | None) -> str:
    if v is None:
        return "-"
    if key == "no_false_alarm_light":
        return f"{v['false_alarms']} / {v['n']}"
    if v["rate"] is None:
        return "n/a (0 flights)"
    return f"{100 * v['rate']:.1f} % of {v['n']}"


def markdown(payload: dict[str, Any]) -> str:
    kind = payload["seeds"]["kind"]
    lines = [
        "# The vane monitor with the in-flight calibrated sensor, over seeds",
        "",
        f"`python bench/bench_monitor_seeds.py --seeds {kind}` "
        f"({'REPORTED' if kind == 'reported' else 'DEVELOPMENT'} seeds: scenario seed + "
        f"{payload['seeds']['step']} k, k = {', '.join(map(str, payload['seeds']['k']))}). "
        "Per regime and seed: `scenarios/faults-<regime>.toml` at that seed"
        + (f" (the first {payload['validation_flights']} of its validation flights, or of "
           "an earlier flight of the same seed with more: the flights column)"
           if payload["validation_flights"] else "")
        + ", sensor `scenarios/fit-monitor.toml` (clean: `fit-monitor-clean.toml`) + "
        "`examples/calibration.toml`'s "
        "`[calibration]`, `aoa-vs monitor` defaults (5-fold out-of-fold calibration, "
        "extreme-value inflation) with the in-flight calibrated sensor"
        + (f"; mean test design shift {payload['monitor_config']['bias_deg']:g} deg in the "
           f"calibration window, {payload['monitor_config']['bias_calibrated_deg']:g} deg "
           "after it" + ("; in the window the residual is centred on its running mean"
                         if payload["monitor_config"].get("centre_window") else "")
           + ("; the mean and variance tests each with their own extreme-value inflation"
              if payload.get("per_test_inflation") else "")
           if "monitor_config" in payload else "")
        + ". Stuck from t = 0: "
        "every fault-free validation flight again with its vane stuck at its first value."
        + (f" Load average (1, 5, 15 min) when written: {payload['load_average']}"
           " (shared 2-core machine; no timing is claimed)." if "load_average" in payload
           else ""),
        "",
    ]
    for r, res in payload["results"].items():
        lines += [f"## {r}", "", "| seed | validation flights (faulty) | "
                  + " | ".join(lab for _, lab in TARGETS)
                  + " | calibration states | fault-free refused |",
                  "|---|" + "---|" * (len(TARGETS) + 3)]
        for k, row in res["seeds"].items():
            states = ", ".join(f"{a} {b}" for a, b in sorted(row.get("cal_states", {}).items()))
            lines.append(f"| {row['seed']} (k={k}) | {row['flights']} ({row['faulty']}) | "
                         + " | ".join(_cell(key, row.get(key)) for key, _ in TARGETS)
                         + f" | {states} | {row.get('fault_free_refused', '-')} |")
        c = res["combined"]
        med = [("-" if key not in c else
                (f"{c[key]['median']:g}" if key == "no_false_alarm_light"
                 else f"{100 * c[key]['median']:.1f} %")) for key, _ in TARGETS]
        worst = [("-" if key not in c else
                  (f"{c[key]['worst']:g}" if key == "no_false_alarm_light"
                   else f"{100 * c[key]['worst']:.1f} %")
                  + (" (met every seed)" if c[key]["met_every_seed"] else " (NOT met)"))
                 for key, _ in TARGETS]
        lines += ["| median | | " + " | ".join(med) + " | | |",
                  "| worst | | " + " | ".join(worst) + " | | |", ""]
        if "uncalibrated" in res:
            lines += ["Without the calibration (same models and flights): "
                      + "; ".join(f"k={k}: " + ", ".join(_cell(key, row.get(key))
                                                          for key, _ in TARGETS[:3])
                                  for k, row in res["uncalibrated"].items()), ""]
        if "former_design" in res:
            lines += ["The former design (mean test shift 3 deg throughout; the same models "
                      "and flights, a comparison run after the design was fixed): "
                      + "; ".join(f"k={k}: " + ", ".join(_cell(key, row.get(key))
                                                          for key, _ in TARGETS[:3])
                                  for k, row in res["former_design"].items()), ""]
        if "previous_design" in res:
            pc = res["previous_design"].get("monitor_config") or {}
            per_test = res["previous_design"].get("per_test_inflation", False)
            fit = res["previous_design"].get("fit_config") or "scenarios/fit-monitor.toml"
            was = _aircraft_sha(res["previous_design"].get("aircraft"))
            now = _aircraft_sha(payload.get("aircraft", {}).get(r))
            craft = ("" if was == now else
                     f"; aircraft description {_sha(was)}, this run's {_sha(now)}")
            was = res["previous_design"].get("fit_config_sha256")
            now = (payload.get("fit_config_sha256") or {}).get(r)
            if was != now:
                fit += f" (design {_sha(was)}, this run's {_sha(now)})"
            lines += [f"The results this run replaced (mean test shift {pc.get('bias_deg', '?')}"
                      f" deg in the window, {pc.get('bias_calibrated_deg', '?')} deg after it, "
                      + ("each test its own inflation" if per_test else
                         "one inflation for the mean and variance tests")
                      + (", the window centred" if pc.get("centre_window") else ", no centring")
                      + f"; sensor {fit}{craft}; the same seeds, with the campaigns and models of "
                      "that run): "
                      + "; ".join(f"k={k}: " + ", ".join(_cell(key, row.get(key))
                                                          for key, _ in TARGETS[:3])
                                  for k, row in res["previous_design"]["seeds"].items()), ""]
        absorbed = {k: row["stuck_from_start_caught_or_refused"]["absorbed"]
                    for k, row in res["seeds"].items()
                    if row.get("stuck_from_start_caught_or_refused", {}).get("absorbed")}
        if absorbed:
            lines += [f"Stuck from t = 0 neither caught nor refused: {absorbed}", ""]
    return "\n".join(lines)


def _aircraft_sha(identity: dict[str, str] | None) -> str | None:
    """The aircraft hash of an :func:`aircraft_identity` record, new or old form."""
    identity = identity or {}
    return identity.get("sha256") or identity.get("description_sha256")


def _sha(digest: str | None) -> str:
    return digest[:12] if digest else "not recorded"


@click.command()
@click.option("--seeds", "kind", type=click.Choice(list(SEED_STEPS)), default="development",
              show_default=True)
@click.option("--k", "ks", default="1,2,3", show_default=True,
              help="Seeds k (1,2,3 or 4-7); development k not a multiple of 10.")
@click.option("--regimes", default=",".join(REGIMES), show_default=True)
@click.option("--validation-flights", type=click.IntRange(min=1), default=None,
              help="Fly only the first N validation flights of each campaign.")
@click.option("--jobs", type=int, default=2, show_default=True)
@click.option("--compare/--no-compare", default=False, show_default=True,
              help="Also run the monitor without the calibration.")
@click.option("--generate-only", is_flag=True, help="Fly the campaigns only (no fit, no monitor).")
@click.option("--markdown-only", is_flag=True,
              help="Write the table again from the JSON of a finished run.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=REPO / "out" / "monitor-seeds", show_default=True)
@click.option("--results", type=click.Path(file_okay=False, path_type=Path),
              default=REPO / "bench" / "results", show_default=True)
def main(kind, ks, regimes, validation_flights, jobs, compare, generate_only, markdown_only,
         out, results) -> None:
    """The monitor's targets with the in-flight calibrated sensor, per regime and seed."""
    def log(m):
        click.echo(m, err=True)

    try:
        k_list = development_ks(ks, "--k") if kind == "development" else parse_ks(ks, "--k")
        regs = [r.strip() for r in regimes.split(",") if r.strip()]
        bad = [r for r in regs if r not in REGIMES]
        # k = 0 (the scenario's own seed) is a development seed, never a reported one
        k_min = 1 if kind == "reported" else 0
        if bad or min(k_list) < k_min:
            raise ConfigError(f"--regimes {regimes!r} / --k {ks!r}: regimes of "
                              f"{', '.join(REGIMES)}, k >= {k_min}")
        step = SEED_STEPS[kind]
        t0 = time.perf_counter()
        where = results if kind == "reported" else out / kind
        if markdown_only:
            table = markdown(json.loads((where / "monitor-calibrated.json").read_text()))
            write_text_atomic(where / "monitor-calibrated.md", table + "\n")
            click.echo(table)
            return
        if generate_only:
            for r in regs:
                for k in k_list:
                    generate(out / kind / f"{r}-k{k}", campaign(r, k, step, validation_flights),
                             jobs, log)
            return
        # the results the run replaces, when their design differs: quoted side by side
        aircraft = {r: aircraft_identity(r) for r in regs}
        sensors = {r: fit_config_sha256(r) for r in regs}
        previous = None
        if (where / "monitor-calibrated.json").is_file():
            prev = json.loads((where / "monitor-calibrated.json").read_text())
            same = all((prev.get("aircraft") or {}).get(r) == aircraft[r]
                       and (prev.get("fit_config_sha256") or {}).get(r) == sensors[r]
                       for r in regs)
            if (prev.get("monitor_config") != json.loads(json_text(asdict(MonitorConfig())))
                    or not same):
                previous = prev
        payload: dict[str, Any] = {
            "seeds": {"kind": kind, "step": step, "k": k_list},
            "validation_flights": validation_flights,
            "fit_config": {r: str(fit_config_path(r).relative_to(REPO)) for r in regs},
            "fit_config_sha256": sensors,
            "monitor_config": json.loads(json_text(asdict(MonitorConfig()))),
            "calibration": "examples/calibration.toml", "per_test_inflation": True,
            "aircraft": aircraft,
            "results": {}}
        for r in regs:
            res: dict[str, Any] = {"seeds": {}}
            for k in k_list:
                sc = campaign(r, k, step, validation_flights)
                got = run_one(out / kind / f"{r}-k{k}", r, sc, jobs, compare, log)
                res["seeds"][str(k)] = {"seed": got["seed"], **seed_row(got["calibrated"])}
                if compare:
                    res.setdefault("uncalibrated", {})[str(k)] = seed_row(got["uncalibrated"])
                if "former" in got:
                    res.setdefault("former_design", {})[str(k)] = seed_row(got["former"])
            res["combined"] = combine({int(k): v for k, v in res["seeds"].items()})
            if previous is not None and r in previous.get("results", {}):
                fit = previous.get("fit_config")
                res["previous_design"] = {
                    "monitor_config": previous.get("monitor_config"),
                    "per_test_inflation": previous.get("per_test_inflation", False),
                    "fit_config": fit.get(r) if isinstance(fit, dict) else fit,
                    "fit_config_sha256": (previous.get("fit_config_sha256") or {}).get(r),
                    "aircraft": (previous.get("aircraft") or {}).get(r),
                    "seeds": previous["results"][r]["seeds"]}
            payload["results"][r] = res
        # a development run is not a result to quote: it stays with its data
        payload["load_average"] = [round(x, 2) for x in os.getloadavg()]
        stem = "monitor-calibrated"
        table = markdown(payload)
        write_text_atomic(where / f"{stem}.md", table + "\n")
        write_text_atomic(where / f"{stem}.json", json_text(payload))
        log(f"wrote {where / stem}.md/.json ({(time.perf_counter() - t0) / 60:.1f} min)")
    except (AoaVsError, ValueError) as exc:
        click.echo(f"bench_monitor_seeds: error: {exc}", err=True)
        sys.exit(2)
    click.echo(table)


if __name__ == "__main__":
    main()
