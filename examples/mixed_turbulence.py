"""A virtual sensor trained across turbulence levels, validated in light, moderate and severe.

    .venv/bin/python examples/mixed_turbulence.py [--out out/mixed] [--reuse-data]

The models of ``make paper`` are trained in light turbulence only; in severe turbulence their
peak error (2-3 deg) comes from AoA beyond the training range. This study asks whether
training on flights of several turbulence levels brings the moderate/severe peaks under the
paper's 1.1 deg without hurting light turbulence, and whether a structure that can bend helps
once training reaches high AoA. Per regime it fits

(a) the recipe (``scenarios/fit-paper.toml``) on the light campaign only (= ``make paper``);
(b) the same recipe on the light campaign plus the TRAINING campaigns
    ``scenarios/<regime>-train-moderate.toml`` and ``<regime>-train-severe.toml`` (own seeds);
(c) the candidate of :func:`candidates` chosen by 3-fold cross-validation over the estimation
    flights of (b) (structure flights always in training; validation flights never looked at);

and validates each on the validation flights of ``<regime>.toml``, ``<regime>-moderate.toml``
and ``<regime>-severe.toml`` (the paper's validation campaigns, untouched). Writes
``mixed_turbulence.md`` and ``mixed_turbulence.json`` into ``--results``; the same inputs give
the same bytes (run time goes to the log only).
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import click
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs.assess.assessment import (  # noqa: E402
    PAPER_PSE_DEG,
    VS,
    VS_NOISE_FREE,
    Assessment,
    assess,
)
from aoa_vs.assess.metrics import FlightMetrics, aggregate_metrics, flight_metrics  # noqa: E402
from aoa_vs.assess.paper import (  # noqa: E402
    REGIMES,
    TURBULENCE,
    machine,
    parse_regimes,
    run_command,
    scenario_files,
)
from aoa_vs.dataset import Flight, load_flights  # noqa: E402
from aoa_vs.errors import (  # noqa: E402
    AoaVsError,
    ConfigError,
    DataError,
    SimulationDivergedError,
)
from aoa_vs.fileio import json_text, write_text_atomic  # noqa: E402
from aoa_vs.flightgen.campaign import campaign_flown  # noqa: E402
from aoa_vs.flightgen.scenario import load_scenario  # noqa: E402
from aoa_vs.ident import FPNARX, FitConfig, fit_dataset  # noqa: E402
from aoa_vs.ident.candidates import signal_arrays  # noqa: E402

#: data set label -> scenario-file level (``<regime>[-<level>].toml``).
VALIDATION_SETS: dict[str, str | None] = {"light": None, **{t: t for t in TURBULENCE}}
TRAINING_SETS: dict[str, str] = {f"train-{t}": f"train-{t}" for t in TURBULENCE}
MODELS = {
    "a": "recipe, light-turbulence training (= make paper)",
    "b": "recipe, light + moderate + severe training",
    "c": "CV-chosen candidate, light + moderate + severe training",
}
FOLDS = 3
#: a candidate replaces the recipe in (c) only if its CV max PSE is lower by more than this
#: (differences below it are within the fold-to-fold scatter; the recipe is the simpler model)
CV_MARGIN_DEG = 0.02
RECIPE = "recipe"


#: hinge candidates: knee at these percentiles of the training flights' cls_norm
KNEE_PERCENTILES = (95.0, 99.0)


def candidates(base: FitConfig, cls_values: np.ndarray | None = None) -> dict[str, FitConfig]:
    """The structures (c) chooses from: the recipe and ways for it to bend at high AoA.

    The lift regressor ``cls_norm`` (W Nz / qbar) is linear in AoA only below the stall; its
    square (and cube) at lag 0 let the model follow the lift curve's bend; a squared hinge
    ``max(0, cls_norm - k)^2`` bends only above a knee ``k`` (a percentile of ``cls_values``,
    the training flights' ``cls_norm``), leaving the linear range alone; parameters scheduled
    on ``cls_norm`` let every coefficient (the lift-curve slope among them) vary with the lift
    coefficient. The full degree-2 expansion of every candidate was already worse in light
    turbulence (``scenarios/fit-paper.toml``, study) and is not retried.
    """
    expr = base.derived.get("cls_norm")
    if expr is None:
        raise ConfigError("fit configuration: no derived 'cls_norm' (the lift regressor) to bend")
    nu = {i: base.nu_of(i) for i in base.inputs}

    def extra(terms: Mapping[str, str]) -> FitConfig | None:
        # a term the recipe already has (the recommended design carries cls2_norm) is not added
        # twice; a candidate with nothing new is no candidate
        new = {n: e for n, e in terms.items()
               if n not in base.inputs and e not in base.derived.values()}
        if not new:
            return None
        return base.replace(inputs=(*base.inputs, *new),
                            derived={**base.derived, **new},
                            nu={**nu, **{n: 0 for n in new}})

    out: dict[str, FitConfig | None] = {
        RECIPE: base,
        "+ cls_norm^2 (lag 0)": extra({"cls2_norm": f"({expr}) ** 2"}),
        "+ cls_norm^2, cls_norm^3 (lag 0)": extra({"cls2_norm": f"({expr}) ** 2",
                                                   "cls3_norm": f"({expr}) ** 3"}),
    }
    if cls_values is not None:
        for pct in KNEE_PERCENTILES:
            k = float(np.percentile(cls_values, pct))
            out[f"+ max(0, cls_norm - k)^2, k = its {pct:g}th percentile (lag 0)"] = extra(
                {"clsknee_norm": f"max(0, {expr} - {k:.6g}) ** 2"})
    out["+ parameters scheduled on cls_norm (order 1)"] = \
        base.replace(scheduling={**base.scheduling, "cls_norm": 1})
    return {name: cfg for name, cfg in out.items() if cfg is not None}


def signal_values(cfg: FitConfig, flights: Sequence[Flight], name: str) -> np.ndarray:
    """Every sample of signal ``name`` (a column or one of ``cfg.derived``) over ``flights``."""
    return np.concatenate([signal_arrays(f.data, (name,), f.source, DataError,
                                         cfg.derived)[name] for f in flights])


# ----------------------------------------------------------------------------- data


def data_roots(out: Path) -> dict[str, Path]:
    """Where each campaign goes: ``OUT/data/<label>``."""
    return {label: out / "data" / label for label in (*VALIDATION_SETS, *TRAINING_SETS)}


def generate(out: Path, scenarios: Path, regimes: Sequence[str], jobs: int, reuse: bool,
             log: Callable[[str], None]) -> dict[str, Path]:
    """Generate (or reuse) every campaign with ``aoa-vs generate``; return the data roots."""
    levels = {**VALIDATION_SETS, **TRAINING_SETS}
    files = {label: scenario_files(scenarios, regimes, lv) for label, lv in levels.items()}
    roots = data_roots(out)
    for label, root in roots.items():
        if reuse and campaign_flown([load_scenario(p) for p in files[label]], root):
            log(f"reusing {root}")
            continue
        # --force: flights of another version of a scenario or aircraft in this study's own
        # folder are stale, replaced rather than refused
        run_command(["generate", *files[label], "--out", root, "--jobs", jobs, "--force"], log)
    return roots


def training_flights(roots: Sequence[Path], regime: str) -> tuple[list[Flight], list[Flight]]:
    """(structure, estimation) flights of ``regime`` pooled over ``roots``, sorted by id."""
    def split(name: str) -> list[Flight]:
        fs = [f for r in roots for f in load_flights(r, regime, name)]
        return sorted(fs, key=lambda f: f.flight_id)
    return split("structure"), split("estimation")


def fit_noted(cfg: FitConfig, structure: Sequence[Flight], estimation: Sequence[Flight],
              notes: list[str], what: str) -> FPNARX:
    """Fit one model; its warnings (e.g. rank-deficient pooled columns) become notes."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = FPNARX(cfg).fit(list(structure), list(estimation))
    notes.extend(f"{what}: {w.message}" for w in caught)
    return model


# ----------------------------------------------------------------------------- cross-validation


def fold_of(n: int, folds: int = FOLDS) -> np.ndarray:
    """Flight ``i`` (flights sorted by id) goes to fold ``i mod folds``: each fold mixes levels."""
    return np.arange(n) % folds


def cross_validate(cfg: FitConfig, structure: Sequence[Flight], estimation: Sequence[Flight],
                   folds: int = FOLDS, notes: list[str] | None = None,
                   what: str = "CV") -> dict[str, FlightMetrics]:
    """Held-out metrics of every estimation flight (eqs. 21-22 per flight), against the target.

    Fold ``k`` is fitted on the structure flights (phase a) and the estimation flights not in
    ``k`` (phase b), then simulated free-run on the flights of ``k``.
    """
    k_of = fold_of(len(estimation), folds)
    out: dict[str, FlightMetrics] = {}
    for k in range(folds):
        train = [f for f, kk in zip(estimation, k_of, strict=True) if kk != k]
        model = fit_noted(cfg, structure, train, [] if notes is None else notes, what)
        for f, kk in zip(estimation, k_of, strict=True):
            if kk == k:
                y = f.data[cfg.target].to_numpy(dtype=float)[model.max_lag_:]
                try:
                    out[f.flight_id] = flight_metrics(y, model.simulate(f))
                except SimulationDivergedError:
                    # A candidate that leaves the physical range on a held-out flight loses.
                    inf = float("inf")
                    out[f.flight_id] = replace(flight_metrics(y, y), mean_abs_error_deg=inf,
                                               peak_abs_error_deg=inf, rms_error_deg=inf)
    return dict(sorted(out.items()))


def level_of(flight_id: str) -> str:
    """Turbulence level of a flight from its scenario name (``<regime>[-train-<level>]-...``)."""
    for t in TURBULENCE:
        if f"-train-{t}-" in flight_id:
            return t
    return "light"


def cv_summary(per: Mapping[str, FlightMetrics]) -> dict[str, dict[str, float]]:
    """CV max MSE / max PSE over the held-out flights of each level and of all of them."""
    groups: dict[str, list[FlightMetrics]] = {}
    for fid, m in per.items():
        groups.setdefault(level_of(fid), []).append(m)
        groups.setdefault("all", []).append(m)
    order = ["light", *TURBULENCE, "all"]
    return {g: {"n_flights": len(groups[g]),
                "max_mean_abs_error_deg": max(m.mean_abs_error_deg for m in groups[g]),
                "max_peak_abs_error_deg": max(m.peak_abs_error_deg for m in groups[g])}
            for g in order if g in groups}


def choose(cv: Mapping[str, Mapping[str, Mapping[str, float]]],
           margin: float = CV_MARGIN_DEG) -> str:
    """The candidate with the lowest CV max PSE over all held-out flights (max MSE breaks
    ties); the recipe unless that candidate beats it by more than ``margin`` deg."""
    def key(name: str) -> tuple[float, float, str]:
        a = cv[name]["all"]
        return (a["max_peak_abs_error_deg"], a["max_mean_abs_error_deg"], name)
    best = min(cv, key=key)
    if RECIPE in cv and cv[RECIPE]["all"]["max_peak_abs_error_deg"] - \
            cv[best]["all"]["max_peak_abs_error_deg"] <= margin:
        return RECIPE
    return best


# ----------------------------------------------------------------------------- validation


def alpha_range(flights: Sequence[Flight], column: str = "alpha_true_deg") -> tuple[float, float]:
    """The AoA range a model was trained over: min and max over its estimation flights."""
    return (float(min(f.data[column].min() for f in flights)),
            float(max(f.data[column].max() for f in flights)))


def validation_rows(a: Assessment, model: str) -> list[dict[str, Any]]:
    """One row per (regime, turbulence level): eqs. 21-22 over the validation flights."""
    rows = []
    for label in a.datasets:
        for regime in a.regimes:
            sel = a.select(dataset=label, regime=regime, split="validation")
            if sel:
                rows.append({"model": model, "regime": regime, "turbulence": label,
                             **aggregate_metrics([r.metrics[VS] for r in sel])})
    return rows


def where_limited(a: Assessment, model: str, trained: Mapping[str, tuple[float, float]]
                  ) -> list[dict[str, Any]]:
    """Per (regime, level): the worst flight and where its peak sits against the trained AoA
    range; the share of validation samples outside that range and the peak |e| inside and
    outside it (is the peak error an extrapolation?)."""
    rows = []
    for label in a.datasets:
        for regime in a.regimes:
            sel = a.select(dataset=label, regime=regime, split="validation")
            if not sel:
                continue
            lo, hi = trained[regime]
            worst = max(sel, key=lambda r: (r.metrics[VS].peak_abs_error_deg, r.flight_id))
            e = worst.error()
            k = int(np.argmax(np.abs(e)))
            n_out, n_all, pk_in, pk_out, flights_out = 0, 0, 0.0, 0.0, 0
            for r in sel:
                al, er = r.column("alpha_true_deg"), np.abs(r.error())
                out = (al < lo) | (al > hi)
                n_out, n_all = n_out + int(out.sum()), n_all + out.size
                flights_out += bool(out.any())
                pk_in = max(pk_in, float(er[~out].max()) if (~out).any() else 0.0)
                pk_out = max(pk_out, float(er[out].max()) if out.any() else 0.0)
            rows.append({
                "model": model, "regime": regime, "turbulence": label,
                "trained_alpha_deg": [lo, hi],
                "worst_flight_id": worst.flight_id,
                "peak_abs_error_deg": worst.metrics[VS].peak_abs_error_deg,
                "at_time_s": float(worst.time_s[k]),
                "alpha_true_at_peak_deg": float(worst.column("alpha_true_deg")[k]),
                "error_at_peak_deg": float(e[k]),
                "outside_trained_alpha_frac": n_out / n_all,
                "flights_outside_trained_alpha": flights_out,
                "peak_abs_error_inside_deg": pk_in,
                "peak_abs_error_outside_deg": pk_out if n_out else None,
                # the same model on the noise-free (and lag-free) sensor signals: what is left
                # is the structure's own error (e.g. the lift curve's bend), not the sensors'
                "noise_free_inputs_max_peak_abs_error_deg": max(
                    (r.metrics[VS_NOISE_FREE].peak_abs_error_deg for r in sel
                     if VS_NOISE_FREE in r.metrics), default=None),
                "noise_free_inputs_max_mean_abs_error_deg": max(
                    (r.metrics[VS_NOISE_FREE].mean_abs_error_deg for r in sel
                     if VS_NOISE_FREE in r.metrics), default=None),
            })
    return rows


#: AoA band edges (deg) of :func:`error_by_alpha`: the lift curves of the rj90 bend from 11-13
#: deg on (aircraft/rj90/rj90.xml, aero/table/CL), so the bands are finer there
ALPHA_EDGES_DEG = (8.0, 10.0, 12.0, 14.0, 16.0, 18.0)


def alpha_band_names(edges: Sequence[float] = ALPHA_EDGES_DEG) -> list[str]:
    return [f"< {edges[0]:g}", *(f"{lo:g}-{hi:g}" for lo, hi in zip(edges, edges[1:],
                                                                   strict=False)),
            f">= {edges[-1]:g}"]


def error_by_alpha(a: Assessment, model: str, edges: Sequence[float] = ALPHA_EDGES_DEG,
                   limit: float = PAPER_PSE_DEG) -> list[dict[str, Any]]:
    """Per (regime, level): max |e| and sample count in bands of the true AoA, and the flights
    whose peak |e| exceeds ``limit`` with the AoA at their peak."""
    names = alpha_band_names(edges)
    rows = []
    for label in a.datasets:
        for regime in a.regimes:
            sel = a.select(dataset=label, regime=regime, split="validation")
            if not sel:
                continue
            al = np.concatenate([r.column("alpha_true_deg") for r in sel])
            er = np.abs(np.concatenate([r.error() for r in sel]))
            band = np.digitize(al, edges)
            over = []
            for r in sorted(sel, key=lambda r: r.flight_id):
                e = np.abs(r.error())
                k = int(np.argmax(e))
                if e[k] > limit:
                    over.append({"flight_id": r.flight_id, "peak_abs_error_deg": float(e[k]),
                                 "alpha_true_at_peak_deg": float(r.column("alpha_true_deg")[k]),
                                 "alpha_true_max_deg": float(r.column("alpha_true_deg").max())})
            rows.append({
                "model": model, "regime": regime, "turbulence": label,
                "bands": {n: {"n_samples": int((band == i).sum()),
                              "max_abs_error_deg": float(er[band == i].max())
                              if (band == i).any() else None}
                          for i, n in enumerate(names)},
                "flights_over_limit": over,
            })
    return rows


# ----------------------------------------------------------------------------- tables


def _f(v: float | None, nd: int = 3) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def markdown(payload: Mapping[str, Any]) -> str:
    """The result tables: validation per regime/level/model, the CV behind (c), what limits."""
    by = {(r["model"], r["regime"], r["turbulence"]): r for r in payload["validation"]}
    regimes, levels = payload["regimes"], list(VALIDATION_SETS)
    sizes = payload["training_flights"]
    lines = [
        "# A virtual sensor trained across turbulence levels (`examples/mixed_turbulence.py`)",
        "",
        "Errors against the true aerodynamic AoA on the VALIDATION flights of the paper's "
        "campaigns (`<regime>.toml`, `<regime>-moderate.toml`, `<regime>-severe.toml`); MSE = "
        "max over flights of mean |e| (eq. 21), PSE = max over flights and time of |e| (eq. 22), "
        f"deg. Paper: PSE <= {PAPER_PSE_DEG} deg.",
        "",
        *[f"- ({k}) {v}" for k, v in MODELS.items()],
        "",
        "Training flights (structure + estimation) per regime: "
        + "; ".join(f"{r}: (a) {sizes[r]['a'][0]} + {sizes[r]['a'][1]}, (b)/(c) "
                    f"{sizes[r]['b'][0]} + {sizes[r]['b'][1]}" for r in regimes)
        + ". Candidate chosen for (c): "
        + "; ".join(f"{r}: {payload['chosen'][r]}" for r in regimes) + ".",
        "",
        "| regime | turbulence | flights | (a) MSE | (a) PSE | (b) MSE | (b) PSE | (c) MSE | "
        "(c) PSE | (c) PSE <= 1.1 |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|:---:|",
    ]
    for reg in regimes:
        for lv in levels:
            cells = [by.get((m, reg, lv)) for m in MODELS]
            if cells[0] is None:
                continue
            vals = " | ".join(f"{_f(c['max_mean_abs_error_deg'])} | "
                              f"{_f(c['max_peak_abs_error_deg'])}" for c in cells)
            ok = "yes" if cells[2]["max_peak_abs_error_deg"] <= PAPER_PSE_DEG else "no"
            lines.append(f"| {reg} | {lv} | {cells[0]['n_flights']} | {vals} | {ok} |")
    lines += [
        "",
        f"{FOLDS}-fold cross-validation over the estimation flights of (b) (flight i of the "
        f"id-sorted list in fold i mod {FOLDS}, so every fold mixes the levels; structure "
        "flights always in training; validation flights not used). CV max MSE / max PSE (deg) "
        "over the held-out flights of each level and of all; (c) takes the lowest 'all' PSE "
        f"unless the recipe is within {CV_MARGIN_DEG} deg of it:",
        "",
        "| regime | candidate | coefficients | light | moderate | severe | all | chosen |",
        "|---|---|---:|---:|---:|---:|---:|:---:|",
    ]
    for reg in regimes:
        for name, cv in payload["cv"][reg].items():
            cells = " | ".join(
                f"{_f(cv[g]['max_mean_abs_error_deg'])} / {_f(cv[g]['max_peak_abs_error_deg'])}"
                if g in cv else "-" for g in ("light", *TURBULENCE, "all"))
            mark = "yes" if payload["chosen"][reg] == name else ""
            lines.append(f"| {reg} | {name} | {payload['n_coefficients'][reg][name]} | "
                         f"{cells} | {mark} |")
    lines += [
        "",
        "Where the peak error sits (validation flights): the worst flight, the true AoA at its "
        "peak against the AoA range of the model's estimation flights, the share of validation "
        "samples outside that range (and flights touching it), the largest |e| inside and "
        "outside it, and the max MSE / PSE of the same model fed the noise-free sensor signals "
        "(what is left is the structure's error, not the sensors'; the model was fitted on "
        "lagged sensor signals and its lags partly undo those lags, so fed lag-free signals "
        "its PSE can also rise):",
        "",
        "| model | regime | turbulence | trained AoA | worst flight | PSE | at t (s) | AoA at "
        "peak | e at peak | outside (samples, flights) | PSE inside | PSE outside | noise-free "
        "MSE / PSE |",
        "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in payload["limits"]:
        lo, hi = r["trained_alpha_deg"]
        lines.append(
            f"| ({r['model']}) | {r['regime']} | {r['turbulence']} | {lo:+.1f} .. {hi:+.1f} | "
            f"{r['worst_flight_id']} | {_f(r['peak_abs_error_deg'])} | {r['at_time_s']:.1f} | "
            f"{r['alpha_true_at_peak_deg']:+.1f} | {r['error_at_peak_deg']:+.2f} | "
            f"{100 * r['outside_trained_alpha_frac']:.2f} %, {r['flights_outside_trained_alpha']}"
            f" | {_f(r['peak_abs_error_inside_deg'])} | {_f(r['peak_abs_error_outside_deg'])} | "
            f"{_f(r['noise_free_inputs_max_mean_abs_error_deg'])} / "
            f"{_f(r['noise_free_inputs_max_peak_abs_error_deg'])} |")
    names = alpha_band_names()
    lines += [
        "",
        "Severe turbulence, validation flights: max |e| (deg) by band of the true AoA (deg; "
        "sample count in brackets), and the flights whose PSE exceeds "
        f"{PAPER_PSE_DEG} deg (AoA at their peak / their max AoA):",
        "",
        "| model | regime | " + " | ".join(names) + f" | flights over {PAPER_PSE_DEG} |",
        "|---|---|" + "---:|" * len(names) + "---|",
    ]
    for r in payload["error_by_alpha"]:
        if r["turbulence"] != "severe":
            continue
        cells = " | ".join(f"{_f(b['max_abs_error_deg'], 2)} ({b['n_samples']})"
                           for b in r["bands"].values())
        over = ", ".join(f"{o['flight_id'].rsplit('-', 1)[-1]}: {o['peak_abs_error_deg']:.2f} at "
                         f"{o['alpha_true_at_peak_deg']:+.1f} / {o['alpha_true_max_deg']:+.1f}"
                         for o in r["flights_over_limit"]) or "none"
        lines.append(f"| ({r['model']}) | {r['regime']} | {cells} | {over} |")
    if payload["notes"]:
        lines += ["", "Notes: " + "; ".join(payload["notes"])]
    lines.append("")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- driver


def shown(path: Path) -> str:
    """``path`` relative to the repository when inside it (the results do not name the
    machine's directories)."""
    try:
        return Path(path).resolve().relative_to(REPO).as_posix()
    except ValueError:
        return str(path)


def run(out: Path, *, scenarios: Path, results: Path, fit_config: Path, jobs: int = 2,
        regimes: Sequence[str] = REGIMES, reuse_data: bool = False,
        log: Callable[[str], None] = print) -> dict[str, Any]:
    """The whole study into ``out``; writes and returns the results (``payload``)."""
    t0 = time.perf_counter()
    base = FitConfig.from_toml(fit_config)
    candidates(base)  # refuse a configuration without the lift regressor before any work
    roots = generate(out, scenarios, regimes, jobs, reuse_data, log)
    t_gen = time.perf_counter()
    mixed_roots = [roots["light"], *(roots[k] for k in TRAINING_SETS)]
    models: dict[str, dict[str, FPNARX]] = {m: {} for m in MODELS}
    trained: dict[str, dict[str, tuple[float, float]]] = {m: {} for m in MODELS}
    cv: dict[str, dict[str, Any]] = {}
    n_coef: dict[str, dict[str, int]] = {}
    chosen: dict[str, str] = {}
    sizes: dict[str, dict[str, tuple[int, int]]] = {}
    notes: list[str] = []
    configs: dict[str, dict[str, Any]] = {}
    for reg in regimes:
        light_s, light_e = training_flights([roots["light"]], reg)
        struct, est = training_flights(mixed_roots, reg)
        sizes[reg] = {"a": (len(light_s), len(light_e)), "b": (len(struct), len(est))}
        models["a"][reg] = fit_dataset(roots["light"], reg, base)
        trained["a"][reg] = alpha_range(light_e)
        cands = candidates(base, signal_values(base, [*struct, *est], "cls_norm"))
        configs[reg] = {k: v.to_dict() for k, v in cands.items()}
        cv[reg], n_coef[reg], fitted = {}, {}, {}
        for name, cfg in cands.items():
            log(f"{reg}: {FOLDS}-fold CV of '{name}' over {len(est)} estimation flights")
            cv[reg][name] = cv_summary(cross_validate(cfg, struct, est, notes=notes,
                                                      what=f"{reg} '{name}'"))
            fitted[name] = fit_noted(cfg, struct, est, notes, f"{reg} '{name}'")
            n_coef[reg][name] = int(fitted[name].coef_.size)
        chosen[reg] = choose(cv[reg])
        models["b"][reg], models["c"][reg] = fitted[RECIPE], fitted[chosen[reg]]
        trained["b"][reg] = trained["c"][reg] = alpha_range(est)
        del light_s, light_e, struct, est
    t_fit = time.perf_counter()
    for m, by_reg in models.items():
        for reg, model in by_reg.items():
            model.save(out / "models" / m / f"{reg}.json")
    validation: list[dict[str, Any]] = []
    limits: list[dict[str, Any]] = []
    by_alpha: list[dict[str, Any]] = []
    for m in MODELS:
        log(f"validating model ({m}) on {', '.join(VALIDATION_SETS)} turbulence")
        a = assess(list(models[m].values()), roots["light"],
                   extra_data={t: roots[t] for t in TURBULENCE}, baselines=False,
                   splits=("validation",), main_label="light", noise_study=True)
        validation += validation_rows(a, m)
        limits += where_limited(a, m, trained[m])
        by_alpha += error_by_alpha(a, m)
        notes += [f"({m}) {n}" for n in a.notes if "training envelope" not in n]
        del a
    t_val = time.perf_counter()
    payload: dict[str, Any] = {
        "what": __doc__.strip().splitlines()[0],
        "models": MODELS,
        "fit_config": shown(fit_config),
        "candidates": configs,
        "regimes": list(regimes),
        "training_flights": sizes,
        "cv_folds": FOLDS,
        "cv_margin_deg": CV_MARGIN_DEG,
        "cv": cv,
        "n_coefficients": n_coef,
        "chosen": chosen,
        "validation": validation,
        "limits": limits,
        "alpha_band_edges_deg": list(ALPHA_EDGES_DEG),
        "error_by_alpha": by_alpha,
        "paper_pse_deg": PAPER_PSE_DEG,
        "notes": list(dict.fromkeys(notes)),  # a CV fold's warning repeats the full fit's
    }
    table = markdown(payload)
    write_text_atomic(results / "mixed_turbulence.md", table)
    write_text_atomic(results / "mixed_turbulence.json", json_text(payload))
    log(f"run time {(t_val - t0) / 60:.1f} min (generate {t_gen - t0:.0f} s, fit + CV "
        f"{t_fit - t_gen:.0f} s, validate {t_val - t_fit:.0f} s) on {machine()}")
    payload["table_md"] = table
    return payload


@click.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default="out/mixed",
              show_default=True, help="Data sets and models go here.")
@click.option("--scenarios", type=click.Path(file_okay=False, path_type=Path),
              default=REPO / "scenarios", show_default=True)
@click.option("--results", type=click.Path(file_okay=False, path_type=Path),
              default=REPO / "examples" / "results", show_default=True)
@click.option("--fit-config", type=click.Path(dir_okay=False, path_type=Path),
              default=REPO / "scenarios" / "fit-paper.toml", show_default=True)
@click.option("--jobs", type=int, default=2, show_default=True)
@click.option("--regimes", default=",".join(REGIMES), show_default=True)
@click.option("--reuse-data/--regenerate", default=False, show_default=True,
              help="Keep existing generated data sets under OUT/data.")
def main(out, scenarios, results, fit_config, jobs, regimes, reuse_data) -> None:
    """Train the recipe across turbulence levels and validate it in light/moderate/severe."""
    try:
        regs = parse_regimes(regimes)
        payload = run(out, scenarios=scenarios, results=results, fit_config=fit_config,
                      jobs=jobs, regimes=regs, reuse_data=reuse_data,
                      log=lambda m: click.echo(m, err=True))
    except AoaVsError as exc:
        click.echo(f"mixed_turbulence: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    click.echo(payload["table_md"])


if __name__ == "__main__":  # pragma: no cover
    main()
