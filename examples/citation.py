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
from aoa_vs.calibration import (  # noqa: E402
    CalibrationDesign,
    CalibrationSpec,
    calibrate_flight,
    estimate_and_sensitivity,
    learn_calibration,
    model_sensor,
    read_design,
)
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
    return cfg.replace(target=TARGET, derived={
        k: v.replace("gross_weight_fms_lbs", "gross_weight_lbs") for k, v in cfg.derived.items()})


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

#: FP-aware structure selection (aoa_vs/ident/grouped.py: each candidate scored with its pooled
#: block, BIC stop) next to the paper's two-phase selection (structure without the pooling, then
#: pooled) on the same candidates and scheduling. Not among the protocols' candidates (those
#: were fixed before): assessed and reported on their own.
TABLE1 = dict(target=TARGET, inputs=dataset.PAPER_INPUTS, ny=0, nu=1, degree=2,
              scheduling={"ax_g": 1, "tas_kt": 2})
LP_NU = {**dict.fromkeys(LP[:3], 5), **dict.fromkeys(LP[3:], 10)}
TWO_PHASE_TABLE1 = "paper Table 1 (SDC 22 terms, FP on ax_g, tas_kt), vane target"
TWO_PHASE_RJ90 = "rj90 recommended design (fit-paper.toml), vane target"
SELECTION: dict[str, dict[str, FitConfig]] = {
    "paper Table 1 candidates, FP on ax_g (1), tas_kt (1, 2)": {
        "two-phase SDC, 22 terms (paper)": CONFIGS[TWO_PHASE_TABLE1],
        "fp-sdc, BIC stop (<= 22 terms)": FitConfig.paper_table1(
            **TABLE1, selection="fp-sdc", stop="bic", max_terms=22),
        "fp-err, BIC stop (<= 22 terms)": FitConfig.paper_table1(
            **TABLE1, selection="fp-err", stop="bic", max_terms=22)},
    "rj90 design (fit-paper.toml) candidates, FP on tas_kt (1)": {
        "two-phase, every candidate": CONFIGS[TWO_PHASE_RJ90],
        "fp-sdc, BIC stop": _rj90_design().replace(selection="fp-sdc", stop="bic",
                                                   max_terms=29),
        "fp-err, BIC stop": _rj90_design().replace(selection="fp-err", stop="bic",
                                                   max_terms=29)},
    "low-passed 2 Hz, lags 0..5 (lateral 0..10), FP on tas_lp_kt (1)": {
        "two-phase ERR, 30 terms": _linear(LP, LP_NU, selection="err", max_terms=30,
                                           scheduling={"tas_lp_kt": 1}),
        "fp-sdc, BIC stop (<= 30 terms)": _linear(LP, LP_NU, selection="fp-sdc", stop="bic",
                                                  max_terms=30, scheduling={"tas_lp_kt": 1}),
        "fp-err, BIC stop (<= 30 terms)": _linear(LP, LP_NU, selection="fp-err", stop="bic",
                                                  max_terms=30, scheduling={"tas_lp_kt": 1})},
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
#: The in-flight calibration (aoa_vs/calibration.py, docs/calibration.md) of the
#: protocol-B sensor on each held-out flight: the recommended design (examples/calibration.toml)
#: with the Citation's columns. Its window is the first 30 s of the imported part: the sensor is
#: the clean-configuration one, valid from the flaps-up climb through 3000 ft on, which is when
#: an aircraft would start it (the airborne segment before is take-off with the flaps out).
CALIBRATION_DESIGN = REPO / "examples" / "calibration.toml"
#: The weight the sensor reads (ramp mass - fuel used), and the truth kept beside it on the
#: training blocks (where the ordinary entry errors below are put).
WEIGHT, TRUE_WEIGHT = "gross_weight_lbs", "gross_weight_true_lbs"
#: alpha_true_deg is the vane's signal too (mappings/citation.toml): the calibration's
#: reference AoA, so that the vane column can carry the training blocks' offsets below.
REFERENCE = "alpha_true_deg"
#: What the calibration learns at fit time as per-flight spreads, these records cannot show:
#: their masses are the load sheets' (no entry error) and the vane is the reference (no offset
#: to itself); learn_calibration needs both spreads non-zero. The training flight is cut into
#: CAL_BLOCK_S blocks (the "flights" of the learning: at least 3 are needed, there is one
#: training flight), and the blocks carry an ordinary weight-entry error of sd CAL_WEIGHT_SD
#: (the rj90's FMS error; a load sheet's) and a vane offset of sd CAL_VANE_SD_DEG (small: the
#: vane is the reference here, so any offset it is given is left uncorrected), spread as normal
#: quantiles in a fixed shuffled order. The sensor estimates each block out of fold
#: (CAL_FOLDS, the model refitted on the other blocks, unperturbed).
CAL_BLOCK_S, CAL_FOLDS = 120.0, 5
CAL_WEIGHT_SD, CAL_VANE_SD_DEG = 0.01, 0.01
#: Ramp masses deliberately mis-entered (``--set ramp_mass_kg=...``): the weight check must flag
#: them.
MISENTRY = (0.05, -0.05)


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


def calibration_design() -> CalibrationDesign:
    """The recommended calibration design with the Citation's columns, learned out of fold.

    Both records are flights of one airframe (PH-LAB): the held-out flight's vane and static
    source are the training flight's, so no airframe shift is expected (spreads 0)."""
    return CalibrationDesign(**{**read_design(CALIBRATION_DESIGN), "folds": CAL_FOLDS,
                                "weight_column": WEIGHT, "true_weight_column": TRUE_WEIGHT,
                                "vane_column": TARGET, "airframe_offset_std_deg": 0.0,
                                "airframe_slope_std": 0.0})


def spread(n: int, sd: float, seed: int) -> np.ndarray:
    """``n`` values of mean 0 and sample sd ``sd``: normal quantiles in a fixed shuffled order."""
    from scipy.stats import norm

    z = norm.ppf((np.arange(n) + 0.5) / n)
    z = (z - z.mean()) / z.std(ddof=1) if n > 1 else z * 0.0
    return sd * np.random.default_rng(seed).permutation(z)


def training_blocks(train: Flight) -> tuple[list[Flight], list[Flight]]:
    """The training flight in CAL_BLOCK_S blocks, as they are and as the calibration learns on
    them: the true weight kept in TRUE_WEIGHT, the sensor's weight with an ordinary entry
    error, the vane with an offset (CAL_WEIGHT_SD, CAL_VANE_SD_DEG)."""
    plain = blocks(train, CAL_BLOCK_S, 1)[0]
    eps = spread(len(plain), CAL_WEIGHT_SD, 1)
    beta = spread(len(plain), CAL_VANE_SD_DEG, 2)
    marked = []
    for blk, e, o in zip(plain, eps, beta, strict=True):
        d = blk.data.copy()
        d[TRUE_WEIGHT] = d[WEIGHT]
        d[WEIGHT] = d[WEIGHT] * (1.0 + e)
        d[TARGET] = d[TARGET] + o
        marked.append(Flight(data=d, meta=blk.meta))
    return plain, marked


def learn_on(train: Flight, model: FPNARX) -> CalibrationSpec:
    """The calibration's figures learned on the training flight's blocks (out of fold: each
    block estimated by the model refitted on the other folds' blocks, without the marks)."""
    cfg = model.config_
    plain, marked = training_blocks(train)
    by_id = {blk.flight_id: blk for blk in plain}

    def refit(structure, estimation):
        fs = [by_id[f.flight_id] for f in (*structure, *estimation)]
        return model_sensor(_quiet_fit(FPNARX(cfg), fs, fs), WEIGHT)

    return learn_calibration(calibration_design(), marked, [], model_sensor(model, WEIGHT),
                             REFERENCE, train.meta.sample_rate_hz, refit=refit)


def entered_error(flight: Flight, true_ramp_kg: float, n: int) -> float:
    """The entered weight's relative error over the first ``n`` samples, from the ramp mass the
    flight was imported with against the true one (the fuel used is the same in both)."""
    entered = flight.meta.extra["constants"]["ramp_mass_kg"]["value"]
    fuel_kg = 0.45359237 * flight.data["fuel_used_lbs"].to_numpy()[:n]
    return float(np.mean((entered - fuel_kg) / (true_ramp_kg - fuel_kg)) - 1.0)


def calibrate_on(cal: CalibrationSpec, model: FPNARX, flight: Flight, true_ramp_kg: float,
                 start: int = 0, sensed: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[dict, np.ndarray]:
    """The calibration run on a held-out flight from sample ``start`` on: what it estimated and
    decided, and the error of the sensor after the freeze with and without it (e = vane -
    sensor, NaN up to the freeze). ``sensed``: the model's estimate and sensitivity on the
    flight, if already computed."""
    y_all, s_all = sensed or estimate_and_sensitivity(model, flight, WEIGHT)
    d = flight.data
    v_all = d[TARGET].to_numpy()
    y, s, v = y_all[start:], s_all[start:], v_all[start:]
    track = calibrate_flight(cal, y, s, v, d["q_dps"].to_numpy()[start:],
                             d["tas_kt"].to_numpy()[start:])
    st = track.final
    after = np.isfinite(track.calibrated_deg)
    e_cal = np.full(len(v_all), np.nan)
    e_cal[start:] = np.where(after, v - track.calibrated_deg, np.nan)
    n_window = int(round(cal.design.window_s * cal.rate_hz))
    cut = Flight(data=d.iloc[start:].reset_index(drop=True), meta=flight.meta)
    true_eps = entered_error(cut, true_ramp_kg, n_window)
    return {
        "window_start_s": float(d["time_s"].iloc[start] - d["time_s"].iloc[0]),
        "ramp_mass_entered_kg": flight.meta.extra["constants"]["ramp_mass_kg"]["value"],
        "weight_error_true_pct": 100 * true_eps,
        "weight_error_estimated_pct": 100 * st.weight_error,
        "weight_error_std_pct": 100 * st.weight_error_std,
        "weight_error_miss_pct": 100 * (st.weight_error - true_eps),
        "p_entry": st.p_entry, "p_vane": st.p_vane,
        "weight_flag": st.weight_flag,
        "weight_flag_time_s": st.weight_flag_time_s if st.weight_flag else None,
        "weight_flag_error_pct": 100 * st.weight_flag_error if st.weight_flag else None,
        "status": st.status, "reason": st.reason, "frozen_at_s": st.time_s,
        "correction_scale": st.correction_scale, "correction_deg": st.correction_deg,
        "vane_offset_deg": st.vane_offset_deg,
        "window_residual_rms_deg": st.residual_rms_deg,
        "window_mean_sensitivity_deg": float(np.nanmean(s[:n_window])),
        # the uncalibrated sensor's mean error in the window: what the calibration sees
        "window_uncalibrated_bias_deg": float(np.nanmean((v - y)[:n_window])),
        "scored_s": float(after.sum()) / cal.rate_hz,
        "uncalibrated_after_window": stats(np.where(after, v - y, np.nan)),
        "calibrated_after_window": stats(e_cal[start:]),
    }, e_cal


#: The weight check and the calibration with the window started every SWEEP_S through the
#: held-out flight (as if the sensor were started there): rates over many windows of real
#: flight, where the part's start gives one window per flight and entry.
SWEEP_S = 60.0


def window_sweep(cal: CalibrationSpec, model: FPNARX, flights: dict[str, Flight],
                 true_ramp_kg: float) -> dict:
    """:func:`calibrate_on` from every SWEEP_S of each of ``flights`` (an entry name -> the
    flight imported with that ramp mass): per entry the windows' estimates, flags, refusals
    and the mean |e| after each window with and without the calibration, and their summary."""
    fs = cal.rate_hz
    out = {}
    for name, f in flights.items():
        sensed = estimate_and_sensitivity(model, f, WEIGHT)
        n_end = len(f) - int(round(2 * cal.design.window_s * fs))
        rows = [calibrate_on(cal, model, f, true_ramp_kg, k0, sensed)[0]
                for k0 in range(0, max(n_end, 1), int(round(SWEEP_S * fs)))]
        ok = [x for x in rows if x["status"] == "calibrated"]
        miss = np.array([x["weight_error_miss_pct"] for x in ok])
        cal_mse = np.array([x["calibrated_after_window"]["mse_deg"] for x in ok])
        unc_mse = np.array([x["uncalibrated_after_window"]["mse_deg"] for x in ok])
        out[name] = {
            "windows": len(rows), "refused": len(rows) - len(ok),
            "flagged": sum(x["weight_flag"] for x in rows),
            "weight_error_true_pct": float(np.mean([x["weight_error_true_pct"] for x in rows])),
            "weight_error_miss_rms_pct": float(np.sqrt(np.mean(miss**2))) if len(ok) else None,
            "weight_error_miss_median_pct": float(np.median(miss)) if len(ok) else None,
            "calibrated_mse_median_deg": float(np.median(cal_mse)) if len(ok) else None,
            "calibrated_mse_worst_deg": float(np.max(cal_mse)) if len(ok) else None,
            "uncalibrated_mse_median_deg": float(np.median(unc_mse)) if len(ok) else None,
            "calibrated_better": int(np.sum(cal_mse < unc_mse)),
            "refusals": sorted({x["reason"].split(":")[0] for x in rows if x["reason"]}),
            "per_window": [{k: x[k] for k in ("window_start_s", "weight_error_estimated_pct",
                                              "weight_flag", "status")} for x in rows]}
    return out


#: Where the calibration window starts: the imported part's first sample (the design), and,
#: as a diagnostic added after the design's result was seen, the first stationary point
#: (steady level flight, :func:`manoeuvre_kinds`), where a crew could ask for the calibration.
CAL_STARTS = ("part start", "first stationary point (diagnostic)")


def calibrated_rows(held: Flight, train: Flight, model: FPNARX, entries: dict[str, Flight],
                    true_ramp_kg: float, kinds: np.ndarray) -> tuple[dict, np.ndarray]:
    """The in-flight calibrated sensor on one held-out flight: its figures learned on the
    training flight, run on the held-out flight as imported and with each mis-entered ramp
    mass, from each of :data:`CAL_STARTS`; the per-sample error as imported from the part's
    start."""
    cal = learn_on(train, model)
    starts = dict(zip(CAL_STARTS, (0, int(np.argmax(kinds == "stationary"))), strict=True))
    rows, e_cal = {}, None
    for where, k0 in starts.items():
        for name, f in {"as loaded": held, **entries}.items():
            key = name if where == CAL_STARTS[0] else f"{name}, window at the {where}"
            rows[key], e = calibrate_on(cal, model, f, true_ramp_kg, k0)
            if e_cal is None:
                e_cal = e
    sweep = window_sweep(cal, model, {"as loaded": held, **entries}, true_ramp_kg)
    train_rec = {k: cal.training[k] for k in ("flights", "weight_error_std", "slope_std",
                                               "offset_std_deg", "vane_offset_std_deg",
                                               "window_residual_rms_deg_max",
                                               "window_weight_error_rms")}
    return {"trained_on": train.flight_id, "label": None, "training": train_rec,
            "residual_limit_deg": cal.residual_limit_deg,
            "noise_sd_deg": math.sqrt(cal.noise_var_deg2), "entries": rows,
            "sweep": sweep}, e_cal


def attas_status(attas: Path) -> dict | None:
    """The ATTAS example's chosen sensor, its per-flight-offsets variant and its selection
    comparison (two-phase against FP-aware), leave one manoeuvre out, computed here with the
    unchanged ATTAS pipeline (examples/attas_loo.py)."""
    if not attas.is_dir():
        return None
    sys.path.insert(0, str(REPO / "examples"))
    import attas_loo

    with tempfile.TemporaryDirectory() as tmp:
        flights = attas_loo.load_manoeuvres(attas, Path(tmp))
    out = {}
    for label in (attas_loo.CHOSEN, attas_loo.OFFSETS, attas_loo.TWO_PHASE, *attas_loo.SELECTION):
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
    lines += _calibration_lines(r["calibrated_sensor"])
    lines += _selection_lines(r.get("selection"), ids)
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


def _calibration_lines(cal: dict | None) -> list[str]:
    """Markdown: the in-flight calibrated sensor on each held-out flight."""
    lines = ["", "## In-flight calibrated sensor (held out)", ""]
    if not cal:
        return [*lines, "Not run."]
    d = calibration_design()
    lines += [
        f"Protocol B's sensor with the in-flight calibration (`aoa_vs/calibration.py`, "
        f"design `examples/calibration.toml`): per-flight weight scale and offset estimated "
        f"from the vane over the first {d.window_s:g} s of the held-out flight's imported part "
        f"(flaps up, climbing through 3000 ft: where this clean-configuration sensor starts), "
        f"then frozen. Its figures are learned on the training flight cut into "
        f"{CAL_BLOCK_S:g}-s blocks, estimated out of fold ({CAL_FOLDS} folds), the blocks "
        f"given an ordinary weight-entry error of sd {CAL_WEIGHT_SD:.0%} and a vane offset of "
        f"sd {CAL_VANE_SD_DEG:g} deg (the records have neither: exact load-sheet masses, the "
        "vane is the reference). Each flight is also imported with its ramp mass mis-entered "
        "(`--set ramp_mass_kg=...`); the weight error's truth is the load-sheet mass. Errors "
        "after the freeze (the first window and the model's first lags excluded), mean |e| / "
        "peak |e|, bias, deg:", "",
        "| held out | window from, s | ramp mass entered, kg | weight error true / estimated "
        "(sd), % | P(entry error) | flagged | status | correction: scale, offset deg | "
        "uncalibrated: in the window (bias) | after | calibrated, after |",
        "|---|---|---|---|---|---|---|---|---|---|---|"]
    for held, c in cal.items():
        for name, x in c["entries"].items():
            u, k = x["uncalibrated_after_window"], x["calibrated_after_window"]
            flag = (f"yes, t = {x['weight_flag_time_s']:.1f} s at "
                    f"{x['weight_flag_error_pct']:+.1f} %" if x["weight_flag"] else "no")
            lines.append(
                f"| {held} ({name}) | {x['window_start_s']:.0f} | "
                f"{x['ramp_mass_entered_kg']:.1f} | "
                f"{x['weight_error_true_pct']:+.2f} / {x['weight_error_estimated_pct']:+.2f} "
                f"({x['weight_error_std_pct']:.2f}) | {x['p_entry']:.3f} | {flag} | "
                f"{x['status']}{': ' + x['reason'] if x['reason'] else ''} | "
                f"{x['correction_scale']:+.4f}, {x['correction_deg']:+.3f} | "
                f"{x['window_uncalibrated_bias_deg']:+.3f} | "
                f"{_cell(u['mse_deg'], u['pse_deg'])}, {u['bias_deg']:+.3f} | "
                f"{_cell(k['mse_deg'], k['pse_deg'])}, {k['bias_deg']:+.3f} |")
    lines += ["", "Scored: " + ", ".join(
        f"{h}: {c['entries']['as loaded']['scored_s']:.0f} s" for h, c in cal.items())
        + " after the window. The learned figures (training blocks): "
        + "; ".join(f"{h} (trained on {c['trained_on']}): {c['training']['flights']} blocks, "
                    f"offset sd {c['training']['offset_std_deg']:.3f} deg, slope sd "
                    f"{c['training']['slope_std']:.3f}, residual limit "
                    f"{c['residual_limit_deg']:.3f} deg" for h, c in cal.items())
        + ". Sensors: " + "; ".join(f"{h}: {c['label']}" for h, c in cal.items()) + "."]
    lines += ["", f"The same with the window started every {SWEEP_S:g} s through the held-out "
              "flight (as if the sensor were started there; the last window 30 s before the "
              "end), figure `citation_weight_check.png`: windows flagged and refused; the "
              "weight-error estimate's miss (estimate - truth) over the windows calibrated; "
              "the mean |e| after each window, calibrated and not:", "",
              "| held out | ramp mass | windows | flagged | refused | true error, % | miss: "
              "median, RMS, % | mean abs e calibrated: median, worst | uncalibrated: median | "
              "calibrated better |", "|---|---|---|---|---|---|---|---|---|---|"]
    for held, c in cal.items():
        for name, x in c["sweep"].items():
            if x["weight_error_miss_rms_pct"] is None:
                cells = "- | - | - | 0"
            else:
                cells = (f"{x['weight_error_miss_median_pct']:+.2f}, "
                         f"{x['weight_error_miss_rms_pct']:.2f} | "
                         f"{x['calibrated_mse_median_deg']:.3f}, "
                         f"{x['calibrated_mse_worst_deg']:.3f} | "
                         f"{x['uncalibrated_mse_median_deg']:.3f} | "
                         f"{x['calibrated_better']} of {x['windows'] - x['refused']}")
            why = f" ({', '.join(x['refusals'])})" if x["refusals"] else ""
            lines.append(f"| {held} | {name} | {x['windows']} | {x['flagged']} | "
                         f"{x['refused']}{why} | {x['weight_error_true_pct']:+.2f} | {cells} |")
    return lines


def _selection_lines(sel: dict | None, ids: Sequence[str]) -> list[str]:
    """Markdown: FP-aware structure selection against the paper's two-phase selection."""
    lines = ["", "## FP-aware selection against the paper's two-phase selection", ""]
    if not sel:
        return [*lines, "Not run."]
    lines += ["Same candidates and scheduling; the FP-aware selections score each candidate "
              "with its pooled block and stop by BIC (`aoa_vs/ident/grouped.py`). Not among the "
              "protocols' candidates. Mean |e| / peak |e| (deg), CV score in brackets:", "",
              "| candidates | selection | terms | CV " + " | CV ".join(ids)
              + " | in sample (both) " + "".join(f"| {i} held out " for i in ids) + "|",
              "|---|---|---|" + "---|" * (2 * len(ids) + 1)]
    for family, rows in sel.items():
        for label, c in rows.items():
            cv = " | ".join(f"{_cell(c['cv'][i]['max_mse_deg'], c['cv'][i]['max_pse_deg'])} "
                            f"({c['cv'][i]['score']:.2f})" for i in ids)
            ins = ", ".join(_cell(h["mse_deg"], h["pse_deg"]) for h in c["in_sample"])
            held = " | ".join(_cell(h["mse_deg"], h["pse_deg"]) for h in c["held_out"])
            lines.append(f"| {family} | {label} | {c['terms']} | {cv} | {ins} | {held} |")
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
        lines += ["", "The first two rows are the ATTAS example's chosen sensor and its per-flight-"
                  "offsets variant; the others compare the paper's two-phase selection with the "
                  "FP-aware one on the same candidates (examples/results/attas_loo.md). "
                  "The stall approach fAttas_qst01 is the open case (its own offset and "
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


def weight_check_figure(cal: dict):
    """The weight-error estimate of every window of the sweep, per held-out flight and entry,
    against the truth (dashed); flagged windows filled."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 2.6 * len(cal)), dpi=100, layout="constrained")
    axes = fig.subplots(len(cal), 1, squeeze=False)[:, 0]
    for ax, (held, c) in zip(axes, cal.items(), strict=True):
        for (name, x), colour in zip(c["sweep"].items(), ("k", "#c44e52", "#4c72b0"),
                                     strict=False):
            w = x["per_window"]
            t = np.array([p["window_start_s"] for p in w])
            est = np.array([p["weight_error_estimated_pct"] for p in w])
            flag = np.array([p["weight_flag"] for p in w])
            ax.plot(t, est, "o-", ms=3, lw=0.7, color=colour, mfc="none", label=name)
            ax.plot(t[flag], est[flag], "o", ms=4, color=colour)
            ax.axhline(x["weight_error_true_pct"], color=colour, ls="--", lw=0.8)
        ax.axhspan(-100 * calibration_design().flag_error, 100 * calibration_design().flag_error,
                   color="0.9", lw=0)
        ax.set_ylabel("weight error [%]")
        ax.set_title(f"{held} held out: estimated in the 30-s window starting at t (filled: "
                     "flagged; dashed: truth; grey: below the flag threshold)", fontsize=9)
    axes[-1].set_xlabel("window start, s after the part's start")
    axes[0].legend(loc="upper right", fontsize=7, ncols=3)
    return fig


def assess_configurations(flights: Sequence[Flight], configs: dict[str, FitConfig] | None = None
                          ) -> dict[str, dict]:
    """Every configuration (of :data:`CONFIGS`): within-flight CV on each flight, held out both
    ways, in sample."""
    out = {}
    for label, cfg in (CONFIGS if configs is None else configs).items():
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


def summarise(flights: Sequence[Flight], configurations: dict, attas: Path | None,
              selection: dict | None = None, entries: dict[str, dict[str, Flight]] | None = None
              ) -> tuple[dict, dict]:
    """The report's numbers from the configurations' results (and the arrays for figures).

    ``selection``: :func:`assess_selection`'s results; ``entries``: per flight, the flight
    imported with mis-entered ramp masses (:func:`load_misentered`), for the calibration."""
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
    arrays = {"flights": flights, "kinds": kinds, "held_out": {}, "calibrated": {}}
    r["calibrated_sensor"] = None if entries is None else {}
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
        if entries is not None:  # the last protocol's sensor, calibrated in flight
            cal, e_cal = calibrated_rows(held, train, model, entries[held.flight_id],
                                         r["flights"][held.flight_id]["ramp_mass_kg"], k)
            cal["label"] = ch["label"]
            r["calibrated_sensor"][held.flight_id] = cal
            rows[f"protocol {protocol[0]} + in-flight calibration, held out (after the "
                 f"{calibration_design().window_s:g}-s window)"] = by_kind(e_cal, k, fs)
            arrays["calibrated"][held.flight_id] = e_cal
        rec = _quiet_fit(FPNARX(CONFIGS[rec_label]), flights, flights)
        rows["recommended, in sample (fitted on both)"] = by_kind(error_on(rec, held), k, fs)
        rows["lift equation, same flight (baseline)"] = by_kind(y - lift_same[held.flight_id],
                                                                k, fs)
        rows["lift equation, other flight"] = by_kind(y - lift_other[held.flight_id], k, fs)
        r["by_kind"][held.flight_id] = rows
    r["selection"] = selection
    r["attas"] = attas_status(attas) if attas is not None else None
    return _round(r), arrays


def load_misentered(citation: Path, flights: Sequence[Flight], work: Path
                    ) -> dict[str, dict[str, Flight]]:
    """Each flight imported again with its ramp mass mis-entered by each of :data:`MISENTRY`
    (``aoa-vs import --set ramp_mass_kg=...``)."""
    out: dict[str, dict[str, Flight]] = {}
    for f in flights:
        mass = f.meta.extra["constants"]["ramp_mass_kg"]["value"]
        out[f.flight_id] = {}
        for m in MISENTRY:
            (res,) = import_logs([citation / f.flight_id], MAPPING, work / f"ramp{m:+.2f}",
                                 "clean", "validation", constants={"ramp_mass_kg": mass * (1 + m)})
            out[f.flight_id][f"ramp mass {m:+.0%}"] = dataset.read_flight(res.path)
    return out


def assess_selection(flights: Sequence[Flight], configurations: dict) -> dict:
    """:data:`SELECTION`'s families: each selection assessed as :func:`assess_configurations`
    (the two-phase rows that are :data:`CONFIGS` entries reuse their results), with the terms
    each held-out sensor chose."""
    out = {}
    for family, configs in SELECTION.items():
        out[family] = {}
        for label, cfg in configs.items():
            known = next((k for k, c in CONFIGS.items() if c is cfg), None)
            res = configurations[known] if known else assess_configurations(
                flights, {f"{family}: {label}": cfg})[f"{family}: {label}"]
            out[family][label] = {**res, "same_as": known}
    return out


def run(citation: Path, attas: Path | None) -> tuple[dict, dict]:
    """Every number of the report (and the arrays the figures need)."""
    with tempfile.TemporaryDirectory() as tmp:
        flights = load_flights(citation, Path(tmp))
        entries = load_misentered(citation, flights, Path(tmp))
    configurations = assess_configurations(flights)
    return summarise(flights, configurations, attas, assess_selection(flights, configurations),
                     entries)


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
    if r["calibrated_sensor"]:
        save_png(weight_check_figure(r["calibrated_sensor"]), out / "citation_weight_check.png")
    print(f"wrote {out}/citation.md, citation.json and citation_*.png")


if __name__ == "__main__":
    main()
