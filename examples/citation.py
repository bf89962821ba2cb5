"""Leave-one-flight-out AoA virtual sensors on the Cessna Citation II flight-test records.

    .venv/bin/python examples/citation.py [CITATION_DIR] [--attas ATTAS_DIR] [--out DIR]

Imports both whole flights (``reference-2019``, ``b23-2019``) with ``mappings/citation.toml``
(the airborne part above 3000 ft), then for every configuration below fits on one flight and
simulates the other (both ways), and fits on both (in sample). The configuration reported as
"chosen" for a held-out flight is the one with the best within-flight cross-validation score on
the *training* flight (:func:`within_flight_cv`), so the held-out flight plays no part in the
choice; ``scenarios/fit-citation.toml`` is the one with the best score over both flights' own
cross-validation. Errors are also broken down by manoeuvre kind (:func:`manoeuvre_kinds`) and
compared with the plain lift equation fitted on the same flight. Writes ``citation.md``,
``citation.json`` and ``citation_*.png`` into ``--out``. See docs/flight-test.md.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import click
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from aoa_vs import dataset  # noqa: E402
from aoa_vs.assess.baselines import LiftEquationAoA  # noqa: E402
from aoa_vs.assess.figures import error_vs, save_png, vs_performance  # noqa: E402
from aoa_vs.assess.loo import finite_or_none, in_sample, leave_one_out  # noqa: E402
from aoa_vs.assess.metrics import simulation_error  # noqa: E402
from aoa_vs.dataset import Flight, FlightMeta  # noqa: E402
from aoa_vs.fileio import write_text_atomic  # noqa: E402
from aoa_vs.ident import FPNARX, FitConfig  # noqa: E402
from aoa_vs.ingest.importer import import_logs  # noqa: E402

FLIGHTS = ("reference-2019", "b23-2019")
MAPPING = REPO / "mappings" / "citation.toml"
RECOMMENDED_FILE = REPO / "scenarios" / "fit-citation.toml"
TARGET = "alpha_vane_deg"
#: The issue's goal, per held-out flight over its airborne part above 3000 ft, against the vane.
GOAL_MSE_DEG, GOAL_PSE_DEG = 0.12, 1.1
#: Within-flight cross-validation: the flight cut into blocks of BLOCK_S, dealt round-robin into
#: CV_FOLDS folds (so that every fold has blocks from the whole flight), each fold held out once.
BLOCK_S, CV_FOLDS = 120.0, 5

#: Signals computed from the contract columns (``[derived]`` of a fit configuration): the lift
#: coefficient up to the constant wing area (W n / qbar), the same with the Prandtl-Glauert
#: factor, the rates over TAS (q c / 2V, p b / 2V, r b / 2V up to constants) and the side-force
#: coefficient W ay / qbar (a sideslip proxy: the vane reads sideslip in the Dutch roll).
DERIVED = {
    "cl_norm": "gross_weight_lbs * az_g / qbar_psf / 1000",
    "clpg_norm": "gross_weight_lbs * az_g / qbar_psf / 1000 * sqrt(1 - mach_mach**2)",
    "qhat_norm": "q_dps / tas_kt",
    "phat_norm": "p_dps / tas_kt",
    "rhat_norm": "r_dps / tas_kt",
    "cy_norm": "gross_weight_lbs * ay_g / qbar_psf / 1000",
    # the same from the inputs low-passed at 2 Hz (causal) by mappings/citation.toml
    "cl_lp_norm": "gross_weight_lbs * az_lp_g / qbar_lp_psf / 1000",
    "qhat_lp_norm": "q_lp_dps / tas_lp_kt",
    "phat_lp_norm": "p_lp_dps / tas_lp_kt",
    "rhat_lp_norm": "r_lp_dps / tas_lp_kt",
    "cy_lp_norm": "gross_weight_lbs * ay_lp_g / qbar_lp_psf / 1000",
}
LON = ("cl_norm", "elevator_deg", "stabilizer_deg", "qhat_norm")
LAT = ("phat_norm", "rhat_norm", "cy_norm")
#: without the trim tab: it moves little lift; the crew sets it to zero the stick force, so its
#: position says CG, speed and habit, which differ from flight to flight
NO_TAB = ("cl_norm", "elevator_deg", "qhat_norm")
#: the same inputs low-passed at 2 Hz: the deliveries differ above 3 Hz (mappings/citation.toml)
LP = ("cl_lp_norm", "elevator_lp_deg", "qhat_lp_norm", "phat_lp_norm", "rhat_lp_norm",
      "cy_lp_norm")


def _linear(inputs: Sequence[str], nu, **changes) -> FitConfig:
    """Degree 1, every candidate (least squares), no pooling, vane target."""
    base = {"target": TARGET, "inputs": tuple(inputs), "ny": 0, "nu": nu, "degree": 1,
            "selection": "all", "scheduling": {},
            "derived": {k: v for k, v in DERIVED.items() if k in inputs}}
    return FitConfig.paper_table1(**{**base, **changes})


def _rj90_design() -> FitConfig:
    """The rj90's recommended design (scenarios/fit-paper.toml) with the Citation's weight (no
    FMS weight here: ramp mass minus fuel used) and the vane as target."""
    cfg = FitConfig.from_toml(REPO / "scenarios" / "fit-paper.toml")
    return cfg.replace(target=TARGET,
                       derived={"cls_norm": "gross_weight_lbs * az_g / qbar_psf / 1000"})


#: label -> configuration, in the order tried. The first is the lift equation as an FP-NARX.
CONFIGS: dict[str, FitConfig] = {
    "lift equation W n/qbar, lag 0": _linear(["cl_norm"], 0),
    "lift, lags 0..5 (the vane lags ~0.3 s)": _linear(["cl_norm"], 5),
    "lift + elevator + trim tab + pitch rate, lags 0..5": _linear(LON, 5),
    "the same, lags 0..10": _linear(LON, 10),
    "+ roll rate, yaw rate, side force, lags 0..10": _linear((*LON, *LAT), 10),
    "+ roll rate, yaw rate, side force, lags 0..20": _linear((*LON, *LAT), 20),
    "lags 0..10 + Mach (lag 0)": _linear((*LON, *LAT, "mach_mach"),
                                         {**dict.fromkeys((*LON, *LAT), 10), "mach_mach": 0}),
    "lags 0..10, Prandtl-Glauert lift": _linear(("clpg_norm", *LON[1:], *LAT), 10),
    "lags 0..10 + ax_g": _linear((*LON, *LAT, "ax_g"), 10),
    "lags 0..10, FP on tas_kt (order 1)": _linear((*LON, *LAT), 10, scheduling={"tas_kt": 1}),
    "lags 0..10, FP on mach_mach (order 1)": _linear((*LON, *LAT), 10,
                                                     scheduling={"mach_mach": 1}),
    "no trim tab, lags 0..10": _linear((*NO_TAB, *LAT), 10),
    "no trim tab, lags 0..5 (lateral 0..10)": _linear(
        (*NO_TAB, *LAT), {**dict.fromkeys(NO_TAB, 5), **dict.fromkeys(LAT, 10)}),
    "no trim tab, lags 0..10, FROLS (ERR) 30 terms": _linear((*NO_TAB, *LAT), 10,
                                                            selection="err", max_terms=30),
    "no trim tab, lags 0..10, FROLS (ERR) 15 terms": _linear((*NO_TAB, *LAT), 10,
                                                            selection="err", max_terms=15),
    "no trim tab, low-passed 2 Hz, lags 0..10": _linear(LP, 10),
    "no trim tab, low-passed 2 Hz, lags 0..5 (lateral 0..10)": _linear(
        LP, {**dict.fromkeys(LP[:3], 5), **dict.fromkeys(LP[3:], 10)}),
    "no trim tab, low-passed 2 Hz, lags 0..10, FROLS (ERR) 30 terms": _linear(
        LP, 10, selection="err", max_terms=30),
    "paper Table 1 (SDC 22 terms, FP on ax_g, tas_kt), vane target": FitConfig.paper_table1(
        target=TARGET, inputs=dataset.PAPER_INPUTS, ny=0, nu=1, degree=2, selection="sdc",
        max_terms=22, scheduling={"ax_g": 1, "tas_kt": 2}),
    "rj90 recommended design (fit-paper.toml), vane target": _rj90_design(),
}

#: The configurations with inputs low-passed at 2 Hz (causal): protocol B chooses among them.
LOWPASSED = tuple(label for label, c in CONFIGS.items() if any("_lp_" in i for i in c.inputs))
#: How the sensor reported for a held-out flight is chosen: by the within-flight CV score on the
#: training flight (:func:`within_flight_cv`), among these candidates.
PROTOCOLS = {"A, every configuration": tuple(CONFIGS), "B, low-passed inputs": LOWPASSED}
PROTOCOL_NOTES = {
    "A, every configuration": "as planned: the best within-flight CV score on the training "
                              "flight among every configuration tried",
    "B, low-passed inputs": "the same among the configurations whose inputs are low-passed at "
                            "2 Hz; added after protocol A's sensor for reference-2019 "
                            "(lags 0..20 fitted on b23-2019) was seen to amplify the reference "
                            "delivery's rounding steps on the held-out flight, so this choice "
                            "of candidates has seen that flight",
}

KINDS = ("high AoA", "short period", "lateral", "phugoid", "stationary", "other")
KIND_NOTES = {
    "high AoA": "vane AoA above 10 deg, +-5 s: the lowest-speed stationary points and the "
                "stall",
    "short period": "a fast elevator input (more than 1 deg off its 30-s median while moving "
                    "faster than 2 deg/s), from 2 s before to 10 s after",
    "lateral": "an aileron or rudder input (more than 1.5 deg off its 30-s median), from 2 s "
               "before to 20 s after (aperiodic roll, Dutch roll, spiral entry), or a bank "
               "beyond 15 deg (spiral, turns)",
    "phugoid": "three or more alternating extrema beyond +-3 kt, 8 to 40 s apart, of CAS "
               "band-passed to periods of 20-90 s",
    "stationary": "20 s or more of steady flight: CAS within 1.5 kt of its 30-s median, climb "
                  "rate (10-s mean) within 5 ft/s, bank within 5 deg, pitch rate within 1 deg/s",
    "other": "the rest (climb, descent, speed changes, transitions)",
}
#: The accuracy issue's in-flight calibrated sensor (a per-flight offset and weight scale
#: estimated from the vane over the first 30 s) is not in aoa-vs yet (aoa_vs/runtime/
#: calibration.py). When it lands, :func:`calibrated_rows` returns its held-out errors and
#: the report shows them beside the chosen sensor; until then the report says it is absent.
CALIBRATION_MODULE = "aoa_vs.runtime.calibration"


def load_flights(citation: Path, work: Path) -> list[Flight]:
    """Import both flights (the importer's selection and checks included) and read them back."""
    res = import_logs([citation / f for f in FLIGHTS], MAPPING, work, "clean", "estimation")
    return [dataset.read_flight(r.path) for r in res]


# -- manoeuvre windows -------------------------------------------------------------------------

def _widen(mask: np.ndarray, before: int, after: int) -> np.ndarray:
    """``mask`` widened to [i - before, i + after] around every true sample."""
    n = len(mask)
    d = np.zeros(n + 1, dtype=int)
    idx = np.flatnonzero(mask)
    np.add.at(d, np.clip(idx - before, 0, n), 1)
    np.add.at(d, np.clip(idx + after + 1, 0, n), -1)
    return np.cumsum(d)[:n] > 0


def _phugoid(cas_bp: np.ndarray, fs: float) -> np.ndarray:
    """Samples between the first and last of >= 3 alternating extrema of the band-passed CAS."""
    from scipy.signal import find_peaks

    gap = int(8 * fs)
    ext = sorted([(int(i), 1) for i in find_peaks(cas_bp, height=3.0, distance=gap)[0]]
                 + [(int(i), -1) for i in find_peaks(-cas_bp, height=3.0, distance=gap)[0]])
    out = np.zeros(len(cas_bp), dtype=bool)
    group: list[tuple[int, int]] = []
    for i, sign in [*ext, (len(cas_bp) + 10**6, 0)]:
        if group and (sign == 0 or sign == group[-1][1] or i - group[-1][0] > 40 * fs):
            if len(group) >= 3:
                out[group[0][0]:group[-1][0] + 1] = True
            group = []
        if sign:
            group.append((i, sign))
    return out


def manoeuvre_kinds(d, fs: float) -> np.ndarray:
    """The manoeuvre kind of every sample (one of :data:`KINDS`, rules in :data:`KIND_NOTES`).

    The records carry no event marks (the measurement flags were left out of the delivery), so
    the windows are found from the control inputs and the flight state; where rules overlap the
    earlier kind in :data:`KINDS` wins.
    """
    from scipy.ndimage import median_filter, uniform_filter1d
    from scipy.signal import butter, sosfiltfilt

    n = len(d)
    w = int(30 * fs) | 1

    def off_median(col: str) -> np.ndarray:
        x = d[col].to_numpy()
        return x - median_filter(x, size=w, mode="nearest")

    de_rate = uniform_filter1d(np.gradient(d["elevator_deg"].to_numpy()) * fs, 3)
    short = _widen((np.abs(off_median("elevator_deg")) > 1.0) & (np.abs(de_rate) > 2.0),
                   int(2 * fs), int(10 * fs))
    lat_in = (np.abs(off_median("aileron_deg")) > 1.5) | (np.abs(off_median("rudder_deg")) > 1.5)
    lateral = _widen(lat_in, int(2 * fs), int(20 * fs)) | (np.abs(d["phi_deg"].to_numpy()) > 15)
    sos = butter(2, [1 / 90, 1 / 20], btype="band", fs=fs, output="sos")
    phugoid = _phugoid(sosfiltfilt(sos, d["cas_kt"].to_numpy()), fs)
    steady = ((np.abs(off_median("cas_kt")) < 1.5)
              & (np.abs(uniform_filter1d(d["hdot_fps"].to_numpy(), int(10 * fs))) < 5.0)
              & (np.abs(d["phi_deg"].to_numpy()) < 5.0) & (np.abs(d["q_dps"].to_numpy()) < 1.0))
    held = uniform_filter1d(steady.astype(float), int(20 * fs)) > 0.999  # steady 20 s around
    stationary = _widen(held, int(10 * fs), int(10 * fs)) & steady
    high = _widen(d[TARGET].to_numpy() > 10.0, int(5 * fs), int(5 * fs))
    kinds = np.full(n, "other", dtype=object)
    for kind, mask in (("stationary", stationary), ("phugoid", phugoid), ("lateral", lateral),
                       ("short period", short), ("high AoA", high)):
        kinds[mask] = kind
    return kinds


def windows(kinds: np.ndarray, t: np.ndarray) -> list[tuple[str, float, float]]:
    """(kind, start s, end s) of every contiguous run of one kind."""
    change = np.flatnonzero(kinds[1:] != kinds[:-1]) + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [len(kinds)]])
    return [(str(kinds[a]), float(t[a]), float(t[b - 1])) for a, b in zip(starts, stops,
                                                                          strict=True)]


# -- assessment ---------------------------------------------------------------------------------

def _quiet_fit(model, structure, estimation):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rank warnings: the tables are the result here
        return model.fit(structure, estimation)


def error_on(model, flight: Flight) -> np.ndarray:
    """e = vane - sensor (eq. 4) on every sample of ``flight``; NaN for the first max_lag_."""
    e = np.full(len(flight), np.nan)
    y = flight.data[TARGET].to_numpy()
    e[model.max_lag_:] = simulation_error(y[model.max_lag_:], model.simulate(flight))
    return e


def blocks(flight: Flight, block_s: float = BLOCK_S, folds: int = CV_FOLDS
           ) -> list[list[Flight]]:
    """The flight cut into blocks of ``block_s``, dealt round-robin into ``folds`` folds."""
    step = int(round(block_s * flight.meta.sample_rate_hz))
    out: list[list[Flight]] = [[] for _ in range(folds)]
    for j, a in enumerate(range(0, len(flight), step)):
        part = flight.data.iloc[a:a + step].reset_index(drop=True)
        meta = FlightMeta(flight_id=f"{flight.flight_id}_block{j}", regime=flight.regime,
                          split=flight.split, sample_rate_hz=flight.meta.sample_rate_hz,
                          aircraft=flight.meta.aircraft)
        out[j % folds].append(Flight(data=part, meta=meta))
    return out


def within_flight_cv(flight: Flight, cfg: FitConfig) -> dict[str, float]:
    """Cross-validation inside one flight: each fold of blocks held out once, the model fitted
    on the other folds; max over folds of mean |e| and of peak |e|, and their goal score."""
    folds = blocks(flight)
    mse, pse = [], []
    for i, held in enumerate(folds):
        train = [b for j, fold in enumerate(folds) if j != i for b in fold]
        model = _quiet_fit(FPNARX(cfg), train, train)
        e = np.concatenate([error_on(model, b) for b in held])
        e = e[np.isfinite(e)]
        mse.append(float(np.mean(np.abs(e))))
        pse.append(float(np.max(np.abs(e))))
    return {"max_mse_deg": max(mse), "max_pse_deg": max(pse),
            "score": goal_score(max(mse), max(pse))}


def goal_score(mse: float, pse: float) -> float:
    """The worse of the two goal ratios: <= 1 meets both (mean |e| 0.12, peak |e| 1.1 deg)."""
    return max(mse / GOAL_MSE_DEG, pse / GOAL_PSE_DEG)


def choose(cv: dict[str, dict[str, float]]) -> str:
    """The configuration with the lowest score (the first of equals)."""
    return min(cv, key=lambda label: cv[label]["score"])


def stats(e: np.ndarray) -> dict[str, float | None]:
    """Mean |e|, peak |e|, RMS and bias over the finite samples of ``e``."""
    e = e[np.isfinite(e)]
    if not len(e):
        return {"mse_deg": None, "pse_deg": None, "rms_deg": None, "bias_deg": None}
    return {"mse_deg": float(np.mean(np.abs(e))), "pse_deg": float(np.max(np.abs(e))),
            "rms_deg": float(np.sqrt(np.mean(e**2))), "bias_deg": float(np.mean(e))}


def by_kind(e: np.ndarray, kinds: np.ndarray, fs: float) -> dict[str, dict]:
    """Error statistics per manoeuvre kind (and over the whole flight)."""
    out = {}
    for kind in (*KINDS, "all"):
        m = np.ones(len(e), bool) if kind == "all" else kinds == kind
        s = stats(e[m])
        s["seconds"] = round(float(np.isfinite(e[m]).sum()) / fs, 1)
        out[kind] = s
    return out


def events(e: np.ndarray, flight: Flight, kinds: np.ndarray, lift_alpha: np.ndarray,
           threshold: float = GOAL_PSE_DEG, top: int = 4) -> list[dict]:
    """The worst error events: runs of |e| > ``threshold`` (merged within 5 s), or the ``top``
    largest peaks if none exceeds it; each with where (time, kind, AoA, speed) and the signals
    that say why (the lift equation's AoA, load factor, rates, side force)."""
    d = flight.data
    fs = flight.meta.sample_rate_hz
    a = np.where(np.isfinite(e), np.abs(e), 0.0)
    over = np.flatnonzero(a > threshold)
    if len(over):
        groups = np.split(over, np.flatnonzero(np.diff(over) > 5 * fs) + 1)
    else:
        groups, taken = [], np.zeros(len(a), bool)
        for _ in range(top):
            k = int(np.argmax(np.where(taken, 0.0, a)))
            groups.append(np.array([k]))
            taken[max(0, k - int(10 * fs)):k + int(10 * fs)] = True
    out = []
    for g in groups:
        k = int(g[np.argmax(a[g])])
        out.append({
            "time_s": float(d["time_s"].iloc[k]), "kind": str(kinds[k]),
            "over_s": round(len(g) / fs, 1) if len(over) else 0.0,
            "error_deg": float(e[k]), "vane_aoa_deg": float(d[TARGET].iloc[k]),
            "lift_equation_aoa_deg": float(lift_alpha[k]),
            "cas_kt": float(d["cas_kt"].iloc[k]), "load_factor_g": float(d["az_g"].iloc[k]),
            "q_dps": float(d["q_dps"].iloc[k]), "p_dps": float(d["p_dps"].iloc[k]),
            "r_dps": float(d["r_dps"].iloc[k]), "ay_g": float(d["ay_g"].iloc[k]),
            "elevator_deg": float(d["elevator_deg"].iloc[k]),
        })
    return sorted(out, key=lambda ev: -abs(ev["error_deg"]))[:10]


def binned(e: np.ndarray, x: np.ndarray, edges: Sequence[float]) -> list[dict]:
    """Mean error and peak |e| in bins of ``x`` (where the error lies against AoA or speed)."""
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (x >= lo) & (x < hi) & np.isfinite(e)
        if m.sum() >= 10:
            rows.append({"lo": lo, "hi": hi, "seconds": round(float(m.sum()) / 10.0, 1),
                         "mse_deg": float(np.mean(np.abs(e[m]))),
                         "bias_deg": float(np.mean(e[m])), "pse_deg": float(np.max(np.abs(e[m])))})
    return rows


def lift_baseline(train: Flight, flights: Sequence[Flight]) -> tuple[LiftEquationAoA,
                                                                     dict[str, np.ndarray]]:
    """The plain lift equation alpha = a + b W n / qbar fitted on ``train``; its error and AoA
    on each flight."""
    lift = LiftEquationAoA(target=TARGET).fit([train], [])
    return lift, {f.flight_id: lift.simulate(f) for f in flights}


def calibrated_rows(flights: Sequence[Flight]) -> dict | None:
    """Held-out errors of the in-flight calibrated sensor, None while it does not exist.

    This is the place for that comparison row: when ``aoa_vs.runtime.calibration`` lands, fit
    the chosen sensor on the training flight, calibrate it on the first 30 s of the held-out
    flight and return its errors per manoeuvre kind like ``by_kind``.
    """
    import importlib

    try:
        importlib.import_module(CALIBRATION_MODULE)
    except ImportError:
        return None
    return {"status": f"{CALIBRATION_MODULE} exists but this example does not use it yet"}


def attas_status(attas: Path) -> dict | None:
    """The ATTAS example's chosen sensor and its per-flight-offsets variant, leave one
    manoeuvre out, computed here with the unchanged ATTAS pipeline (examples/attas_loo.py)."""
    if not attas.is_dir():
        return None
    sys.path.insert(0, str(REPO / "examples"))
    import attas_loo

    with tempfile.TemporaryDirectory() as tmp:
        flights = attas_loo.load_manoeuvres(attas, Path(tmp))
    out = {}
    for label in (attas_loo.CHOSEN, attas_loo.OFFSETS):
        res = leave_one_out(flights, attas_loo.CONFIGS[label])
        out[label] = [{"flight_id": r.flight_id, "mse_deg": finite_or_none(r.mean_abs_error_deg),
                       "pse_deg": finite_or_none(r.peak_abs_error_deg)} for r in res]
    return out


# -- report -------------------------------------------------------------------------------------

def _cell(mse, pse) -> str:
    if mse is None or not math.isfinite(mse):
        return "diverged"
    return f"{mse:.3f} / {pse:.2f}"


def _round(obj):
    """JSON-ready: floats to 6 significant digits, inf/NaN to None."""
    if isinstance(obj, float):
        return float(f"{obj:.6g}") if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_round(v) for v in obj]
    return obj


def report_markdown(r: dict) -> str:
    """The report (Markdown) from the numbers of :func:`summarise` (or its JSON)."""
    lines = [*_main_lines(r), *_attas_lines(r["attas"])]
    return "\n".join(lines) + "\n"


def _main_lines(r: dict) -> list[str]:
    ids = list(r["flights"])
    g = r["goal"]
    lines = ["# Cessna Citation II: leave-one-flight-out AoA virtual sensors", "",
             "Written by `python examples/citation.py` (docs/flight-test.md). Errors e = vane - "
             "virtual sensor, deg, over each flight's imported part (airborne above 3000 ft, "
             "`mappings/citation.toml`); mean |e| / peak |e| (eqs. 21-22). Goal per held-out "
             f"flight: mean |e| <= {g['mse_deg']} and peak |e| <= {g['pse_deg']} deg.", "",
             "## The flights", "", "| flight | imported | ramp mass, kg | " + " | ".join(KINDS)
             + " |", "|---|---|---|" + "---|" * len(KINDS)]
    for fid, f in r["flights"].items():
        lines.append(f"| {fid} | {f['kept_s']:.0f} s of {f['source_duration_s']:.0f} s | "
                     f"{f['ramp_mass_kg']:g} | "
                     + " | ".join(f"{f['kinds_s'][k]:.0f} s" for k in KINDS) + " |")
    lines += ["", "How each delivery stores its signals (share of samples repeating the previous "
              "value / RMS above 3 Hz):", "",
              "| flight | " + " | ".join(DELIVERY_COLUMNS) + " |",
              "|---|" + "---|" * len(DELIVERY_COLUMNS)]
    for fid, f in r["flights"].items():
        lines.append(f"| {fid} | " + " | ".join(
            f"{f['delivery'][c]['repeats']:.1%} / {f['delivery'][c]['above_3hz_rms']:.1e}"
            for c in DELIVERY_COLUMNS) + " |")
    lines += ["", "Manoeuvre windows (the records carry no event marks; found by "
              "`manoeuvre_kinds`, the first rule that applies wins, figure "
              "`citation_windows.png`):", ""]
    lines += [f"- {k}: {KIND_NOTES[k]}" for k in KINDS]
    lines += ["", "## Every configuration tried", "",
              f"Within-flight CV: each flight cut into {BLOCK_S:g}-s blocks dealt round-robin "
              f"into {CV_FOLDS} folds, each fold held out once; max over folds of mean |e| / "
              "peak |e|; score = max(mean/0.12, peak/1.1), <= 1 meets the goal. Held out: fitted "
              "on the other flight.", "",
              "| configuration | terms | CV " + " | CV ".join(ids) + " | in sample (both) "
              + "".join(f"| {i} held out " for i in ids) + "|",
              "|---|---|" + "---|" * (2 * len(ids) + 1)]
    for label, c in r["configurations"].items():
        cv = " | ".join(f"{_cell(c['cv'][i]['max_mse_deg'], c['cv'][i]['max_pse_deg'])} "
                        f"({c['cv'][i]['score']:.2f})" for i in ids)
        ins = ", ".join(_cell(h["mse_deg"], h["pse_deg"]) for h in c["in_sample"])
        held = " | ".join(_cell(h["mse_deg"], h["pse_deg"]) for h in c["held_out"])
        lines.append(f"| {label} | {c['terms']} | {cv} | {ins} | {held} |")
    lines += ["", "## The chosen sensor, each flight held out once", "",
              "The sensor reported for a held-out flight is chosen on the training flight's "
              "within-flight CV score alone:", ""]
    for protocol, p in r["protocols"].items():
        lines.append(f"- protocol {protocol}: {p['note']}.")
    lines.append("")
    for protocol, chosen in r["chosen"].items():
        for held, ch in chosen.items():
            lines.append(f"- protocol {protocol[0]}, {held} held out: trained on "
                         f"{ch['trained_on']} (CV score {ch['cv_score']:.2f}): **{ch['label']}**"
                         f": mean |e| {ch['all']['mse_deg']:.3f}, peak |e| "
                         f"{ch['all']['pse_deg']:.2f} deg "
                         f"({_goal_words(ch['all']['mse_deg'], ch['all']['pse_deg'])}); "
                         f"error RMS above 3 Hz {ch['error_above_3hz_rms_deg']:.1e} deg; "
                         f"{ch['outside_envelope_frac']:.1%} of the samples outside the training "
                         "envelope.")
    rec = r["recommended"]
    lines += ["", "The recommendation for other flights, `scenarios/fit-citation.toml`, is chosen "
              f"on both held-out results instead: **{rec['label']}** (worse goal score of the "
              f"two held-out flights {rec['lofo_score']:.2f}; the file "
              f"{'holds it' if rec['file_matches'] else 'DOES NOT hold it'}). Its held-out "
              "numbers in the table above are in-selection, hence optimistic.", ""]
    lines += ["Per manoeuvre kind, mean |e| / peak |e| (deg); baseline: the lift equation "
              "a + b W n/(qbar S) fitted on the same flight (in sample), and on the other "
              "flight (held out):", "",
              "| flight | estimator | " + " | ".join(KINDS) + " | whole flight | RMS |",
              "|---|---|" + "---|" * (len(KINDS) + 2)]
    for held in ids:
        for name, rows in r["by_kind"][held].items():
            cells = " | ".join(_cell(rows[k]["mse_deg"], rows[k]["pse_deg"]) for k in KINDS)
            lines.append(f"| {held} | {name} | {cells} | "
                         f"{_cell(rows['all']['mse_deg'], rows['all']['pse_deg'])} | "
                         f"{rows['all']['rms_deg']:.3f} |")
    cal = r["calibrated_sensor"]
    lines += ["", "In-flight calibrated sensor (the accuracy issue: per-flight offset and weight "
              "scale from the vane over the first 30 s): "
              + ("not in aoa-vs yet, so no row; `calibrated_rows` in the example fills it in "
                 "when it lands." if cal is None else cal.get("status", "see the JSON."))]
    lines += ["", "## Goal", ""]
    for protocol, chosen in r["chosen"].items():
        met = [h for h, ch in chosen.items()
               if ch["all"]["mse_deg"] <= GOAL_MSE_DEG and ch["all"]["pse_deg"] <= GOAL_PSE_DEG]
        lines.append(f"- protocol {protocol}: met on {len(met)} of {len(chosen)} held-out "
                     f"flights ({', '.join(met) or 'none'}).")
    lines += ["", "## Where the error is (chosen sensor, held out)", ""]
    for protocol, chosen in r["chosen"].items():
        for held, ch in chosen.items():
            lines += _where(f"protocol {protocol[0]}, {held}", ch)
    return lines


def _goal_words(mse: float, pse: float) -> str:
    words = [("mean met" if mse <= GOAL_MSE_DEG else "mean missed"),
             ("peak met" if pse <= GOAL_PSE_DEG else "peak missed")]
    return ", ".join(words)


def _where(title: str, ch: dict) -> list[str]:
    """Markdown: the worst events of one held-out flight, and its error by AoA and CAS."""
    over = [ev for ev in ch["events"] if abs(ev["error_deg"]) > GOAL_PSE_DEG]
    lo, hi = ch["training_aoa_deg"]
    vlo, vhi = ch["training_cas_kt"]
    lines = [f"{title} ({ch['label']}; the training flight spans AoA {lo:.1f} .. {hi:.1f} deg, "
             f"CAS {vlo:.0f} .. {vhi:.0f} kt): "
             + (f"{len(over)} event(s) above {GOAL_PSE_DEG} deg" if over else
                "no sample above 1.1 deg; the largest peaks")
             + " (e = vane - sensor; lift eq. = the plain lift equation of the training "
             "flight):", "",
             "| t, s | kind | e, deg | over 1.1 deg | vane AoA | lift eq. AoA | CAS, kt | n, g | "
             "q, p, r deg/s | ay, g | elevator |", "|---|---|---|---|---|---|---|---|---|---|"
             "---|"]
    for ev in ch["events"]:
        lines.append(f"| {ev['time_s']:.1f} | {ev['kind']} | {ev['error_deg']:+.2f} | "
                     f"{ev['over_s']:.1f} s | {ev['vane_aoa_deg']:.1f} | "
                     f"{ev['lift_equation_aoa_deg']:.1f} | {ev['cas_kt']:.0f} | "
                     f"{ev['load_factor_g']:.2f} | {ev['q_dps']:+.1f}, {ev['p_dps']:+.1f}, "
                     f"{ev['r_dps']:+.1f} | {ev['ay_g']:+.3f} | {ev['elevator_deg']:+.1f} |")
    lines += ["", "By vane AoA and by CAS (mean |e| / peak |e|, bias):", "",
              "| AoA, deg | s | error | | CAS, kt | s | error |", "|---|---|---|---|---|---|---|"]
    a, c = ch["by_aoa"], ch["by_cas"]
    for i in range(max(len(a), len(c))):
        cells = []
        for rows in (a, c):
            cells.append(f"{rows[i]['lo']:g} .. {rows[i]['hi']:g} | {rows[i]['seconds']:.0f} | "
                         f"{rows[i]['mse_deg']:.3f} / {rows[i]['pse_deg']:.2f}, "
                         f"{rows[i]['bias_deg']:+.3f}" if i < len(rows) else " | | ")
        lines.append(f"| {cells[0]} | | {cells[1]} |")
    return [*lines, ""]


def _attas_lines(at: dict | None) -> list[str]:
    lines = ["## ATTAS, the same pipeline (examples/attas_loo.py, unchanged)", ""]
    if at is None:
        lines.append("ATTAS records not found: not run.")
    else:
        lines += ["Leave one manoeuvre out, mean |e| / peak |e| (deg); goal: PSE < 1.1 and MSE < "
                  "0.12 on every held-out manoeuvre:", "",
                  "| configuration | " + " | ".join(h["flight_id"] for h in next(iter(
                      at.values()))) + " | goal |", "|---|" + "---|" * (len(next(iter(
                          at.values()))) + 1)]
        for label, rows in at.items():
            ok = all(h["mse_deg"] is not None and h["mse_deg"] < GOAL_MSE_DEG
                     and h["pse_deg"] < GOAL_PSE_DEG for h in rows)
            lines.append(f"| {label} | " + " | ".join(_cell(h["mse_deg"], h["pse_deg"])
                                                      for h in rows)
                         + f" | {'met' if ok else 'open'} |")
        lines += ["", "The stall approach fAttas_qst01 is the open case (its own offset and "
                  "AoA up to 15.7 deg outside the cruise manoeuvres' envelope: "
                  "examples/results/attas_loo.md)."]
    return lines


def windows_figure(flights: Sequence[Flight], kinds: dict[str, np.ndarray]):
    from matplotlib.figure import Figure

    colours = {"high AoA": "#c44e52", "short period": "#dd8452", "lateral": "#55a868",
               "phugoid": "#4c72b0", "stationary": "#ccb974", "other": "#ffffff"}
    fig = Figure(figsize=(10, 2.2 * len(flights)), dpi=100, layout="constrained")
    axes = fig.subplots(len(flights), 1, squeeze=False)[:, 0]
    for ax, f in zip(axes, flights, strict=True):
        t = f.data["time_s"].to_numpy()
        ax.plot(t, f.data[TARGET], color="k", lw=0.5)
        for kind in KINDS[:-1]:
            ax.fill_between(t, 0, 1, where=kinds[f.flight_id] == kind, color=colours[kind],
                            alpha=0.5, lw=0, transform=ax.get_xaxis_transform(), label=kind)
        ax.set_ylabel("vane AoA [deg]")
        ax.set_title(f.flight_id, fontsize=9)
        ax.set_xlim(t[0], t[-1])
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(loc="upper right", fontsize=7, ncols=len(KINDS) - 1)
    return fig


def assess_configurations(flights: Sequence[Flight]) -> dict[str, dict]:
    """Every configuration: within-flight CV on each flight, held out both ways, in sample."""
    out = {}
    for label, cfg in CONFIGS.items():
        print(f"  {label}", flush=True)
        cv = {f.flight_id: within_flight_cv(f, cfg) for f in flights}
        held = leave_one_out(flights, cfg)
        ins = in_sample(flights, cfg)
        out[label] = {
            "config": cfg.to_dict(), "terms": "/".join(sorted({str(h.n_terms) for h in held})),
            "cv": cv,
            "in_sample": [{"flight_id": h.flight_id, "mse_deg": h.mean_abs_error_deg,
                           "pse_deg": h.peak_abs_error_deg} for h in ins],
            "held_out": [{"flight_id": h.flight_id, "mse_deg": h.mean_abs_error_deg,
                          "pse_deg": h.peak_abs_error_deg, "bias_deg": h.bias_deg,
                          "outside_envelope_frac": h.outside_envelope_frac} for h in held]}
    return out


#: Columns whose deliveries differ above 3 Hz (rounded bus values against a smooth 10 Hz grid).
DELIVERY_COLUMNS = ("tas_kt", "elevator_deg", "az_g", "alpha_vane_deg")


def above_3hz_rms(x: np.ndarray, fs: float) -> float:
    """RMS of ``x`` between 3 Hz and the Nyquist frequency (Welch, Hann windows of 102.4 s, so
    the slow swings of a whole flight do not leak into the band)."""
    from scipy.signal import welch

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    f, p = welch(x - x.mean(), fs=fs, nperseg=1024)
    return float(np.sqrt(np.sum(p[f > 3.0]) * (f[1] - f[0])))


def delivery(f: Flight) -> dict[str, dict[str, float]]:
    """How a delivery stores its signals: the share of samples repeating the previous value
    (rounding) and the RMS above 3 Hz."""
    d, fs = f.data, f.meta.sample_rate_hz
    return {c: {"repeats": float(np.mean(np.diff(d[c].to_numpy()) == 0.0)),
                "above_3hz_rms": above_3hz_rms(d[c].to_numpy(), fs)} for c in DELIVERY_COLUMNS}


def held_out_of(configurations: dict, label: str, flight_id: str) -> dict:
    return next(h for h in configurations[label]["held_out"] if h["flight_id"] == flight_id)


def chosen_sensor(protocol: str, held: Flight, train: Flight, configurations: dict,
                  kinds: np.ndarray, lift_alpha: np.ndarray) -> tuple[dict, FPNARX, np.ndarray]:
    """The configuration ``protocol`` chooses on the training flight's CV, fitted there and run
    on the held-out flight: its errors overall, by event, AoA and airspeed."""
    cv = {label: configurations[label]["cv"][train.flight_id] for label in PROTOCOLS[protocol]}
    label = choose(cv)
    model = _quiet_fit(FPNARX(CONFIGS[label]), [train], [train])
    e = error_on(model, held)
    return {
        "trained_on": train.flight_id, "label": label, "cv_score": cv[label]["score"],
        "all": stats(e),
        "error_above_3hz_rms_deg": above_3hz_rms(e, held.meta.sample_rate_hz),
        "training_aoa_deg": [float(train.data[TARGET].min()), float(train.data[TARGET].max())],
        "training_cas_kt": [float(train.data["cas_kt"].min()), float(train.data["cas_kt"].max())],
        "outside_envelope_frac": held_out_of(configurations, label,
                                             held.flight_id)["outside_envelope_frac"],
        "events": events(e, held, kinds, lift_alpha),
        "by_aoa": binned(e, held.data[TARGET].to_numpy(), [-2, 0, 2, 4, 6, 8, 10, 12, 14, 16]),
        "by_cas": binned(e, held.data["cas_kt"].to_numpy(),
                         [80, 120, 140, 160, 180, 200, 220, 240, 260]),
    }, model, e


def summarise(flights: Sequence[Flight], configurations: dict, attas: Path | None
              ) -> tuple[dict, dict]:
    """The report's numbers from the configurations' results (and the arrays for figures)."""
    fs = flights[0].meta.sample_rate_hz
    kinds = {f.flight_id: manoeuvre_kinds(f.data, fs) for f in flights}
    r: dict = {"goal": {"mse_deg": GOAL_MSE_DEG, "pse_deg": GOAL_PSE_DEG,
                        "over": "each held-out flight's imported part (above 3000 ft), vs vane"},
               "flights": {}, "configurations": configurations,
               "protocols": {p: {"note": PROTOCOL_NOTES[p], "candidates": list(c)}
                             for p, c in PROTOCOLS.items()}}
    for f in flights:
        sel = f.meta.extra["selection"]
        r["flights"][f.flight_id] = {
            "samples": len(f), "kept_s": sel["kept_s"],
            "source_duration_s": sel["source_duration_s"], "where": sel["where"],
            "ramp_mass_kg": f.meta.extra["constants"]["ramp_mass_kg"]["value"],
            "delivery": delivery(f),
            "kinds_s": {k: float((kinds[f.flight_id] == k).sum()) / fs for k in KINDS},
            "windows": [w for w in windows(kinds[f.flight_id], f.data["time_s"].to_numpy())
                        if w[0] != "other"]}
    # The recommendation for other flights is chosen on the only cross-flight evidence there
    # is, both leave-one-flight-out results; its numbers are therefore in-selection.
    lofo = {label: {"score": max(goal_score(h["mse_deg"], h["pse_deg"]) for h in c["held_out"])}
            for label, c in configurations.items()}
    rec_label = choose(lofo)
    rec_file = FitConfig.from_toml(RECOMMENDED_FILE)
    r["recommended"] = {"label": rec_label, "lofo_score": lofo[rec_label]["score"],
                        "file": "scenarios/fit-citation.toml",
                        "file_matches": rec_file.to_dict() == CONFIGS[rec_label].to_dict()}
    r["chosen"] = {p: {} for p in PROTOCOLS}
    r["by_kind"] = {}
    arrays = {"flights": flights, "kinds": kinds, "held_out": {}}
    for held in flights:
        train = next(f for f in flights if f is not held)
        _, lift_same = lift_baseline(held, [held])
        _, lift_other = lift_baseline(train, [held])
        y = held.data[TARGET].to_numpy()
        k = kinds[held.flight_id]
        rows = {}
        for protocol in PROTOCOLS:
            ch, model, e = chosen_sensor(protocol, held, train, configurations, k,
                                         lift_other[held.flight_id])
            r["chosen"][protocol][held.flight_id] = ch
            rows[f"protocol {protocol[0]}: {ch['label']}, held out"] = by_kind(e, k, fs)
            arrays["held_out"][held.flight_id] = (model, e, ch["label"])  # the last protocol
        rec = _quiet_fit(FPNARX(CONFIGS[rec_label]), flights, flights)
        rows["recommended, in sample (fitted on both)"] = by_kind(error_on(rec, held), k, fs)
        rows["lift equation, same flight (baseline)"] = by_kind(y - lift_same[held.flight_id],
                                                                k, fs)
        rows["lift equation, other flight"] = by_kind(y - lift_other[held.flight_id], k, fs)
        r["by_kind"][held.flight_id] = rows
    r["calibrated_sensor"] = calibrated_rows(flights)
    r["attas"] = attas_status(attas) if attas is not None else None
    return _round(r), arrays


def run(citation: Path, attas: Path | None) -> tuple[dict, dict]:
    """Every number of the report (and the arrays the figures need)."""
    with tempfile.TemporaryDirectory() as tmp:
        flights = load_flights(citation, Path(tmp))
    return summarise(flights, assess_configurations(flights), attas)


@click.command()
@click.argument("citation", type=click.Path(path_type=Path),
                default=REPO.parent / "shared" / "flight-test" / "citation")
@click.option("--attas", type=click.Path(path_type=Path),
              default=REPO.parent / "shared" / "flight-test" / "attas",
              help="ATTAS records, for the ATTAS rows quoted beside the Citation results.")
@click.option("--out", type=click.Path(path_type=Path), default=REPO / "examples" / "results")
def main(citation: Path, attas: Path, out: Path) -> None:
    r, arrays = run(citation, attas)
    text = report_markdown(r)
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "citation.md", text)
    write_text_atomic(out / "citation.json", json.dumps(r, indent=1) + "\n")
    flights, kinds = arrays["flights"], arrays["kinds"]
    save_png(windows_figure(flights, kinds), out / "citation_windows.png")
    series_aoa, series_cas = {}, {}
    for f in flights:  # protocol B's sensors
        model, e, label = arrays["held_out"][f.flight_id]
        d = f.data.iloc[model.max_lag_:]
        y = d[TARGET].to_numpy()
        fig = vs_performance(d["time_s"].to_numpy(), y, y - e[model.max_lag_:],
                             title=f"Citation {f.flight_id} held out: {label}",
                             target_column=TARGET)
        save_png(fig, out / f"citation_{f.flight_id}.png")
        series_aoa[f"{f.flight_id} held out"] = (y, e[model.max_lag_:])
        series_cas[f"{f.flight_id} held out"] = (d["cas_kt"].to_numpy(), e[model.max_lag_:])
    save_png(error_vs(series_aoa, xlabel="vane AoA [deg]", title="Citation, protocol B's sensor "
                      "held out: error against AoA"), out / "citation_error_vs_aoa.png")
    save_png(error_vs(series_cas, xlabel="CAS [kt]", title="Citation, protocol B's sensor held "
                      "out: error against airspeed"), out / "citation_error_vs_cas.png")
    print(f"wrote {out}/citation.md, citation.json and citation_*.png")


if __name__ == "__main__":
    main()
