"""Training envelope: bounds, margin and per-flight fractions on flights with known ranges."""

import math

import numpy as np
import pandas as pd
import pytest

from aoa_vs.assess.envelope import (
    Envelope,
    envelope_of,
    envelope_of_signals,
    flight_envelope,
    model_signals,
    outside,
)
from aoa_vs.assess.validate import validate
from aoa_vs.dataset import Flight, FlightMeta, flight_path, load_flights, write_flight
from aoa_vs.errors import DataError
from aoa_vs.ident import FPNARX, FitConfig

from . import synth


def _flight(fid: str, **cols: np.ndarray) -> Flight:
    n = len(next(iter(cols.values())))
    data = pd.DataFrame({"time_s": np.arange(n) / 50.0, **cols})
    meta = FlightMeta(flight_id=fid, regime="clean", split="validation", sample_rate_hz=50.0,
                      aircraft="synthetic", seed=0)
    return Flight(data=data, meta=meta)


def _unit_envelope(margin=0.05) -> Envelope:
    """tas_kt over [100, 200] and az_g over [0.5, 1.5] exactly (no percentile trimming)."""
    return Envelope(("tas_kt", "az_g"), (100.0, 0.5), (200.0, 1.5), margin=margin)


def test_bounds_are_the_robust_percentiles_of_the_pooled_training_samples():
    # two flights, 0..999 and 1000..1999 (steps of 1): pooled percentiles by linear interpolation
    a = _flight("a", tas_kt=np.arange(1000.0), az_g=np.full(1000, 1.0))
    b = _flight("b", tas_kt=np.arange(1000.0, 2000.0), az_g=np.full(1000, 1.0))
    env = envelope_of_signals(["tas_kt", "az_g"], [a, b])
    assert env.low[0] == pytest.approx(0.001 * 1999) and env.high[0] == pytest.approx(0.999 * 1999)
    assert env.low[1] == env.high[1] == 1.0
    assert env.flights == ("a", "b") and env.n_samples == 2000


def test_a_single_spike_does_not_widen_the_envelope():
    x = np.linspace(0.0, 1.0, 5001)
    x[2500] = 50.0  # one bad sample of a measured channel
    env = envelope_of_signals(["az_g"], [_flight("a", az_g=x)])
    assert env.high[0] < 1.0 and env.low[0] == pytest.approx(0.001, abs=1e-3)


def test_known_fractions_per_signal_and_overall():
    n = 100
    tas = np.full(n, 150.0)
    tas[:20] = 80.0  # 20 % below 100 - 5 = 95
    az = np.full(n, 1.0)
    az[10:40] = 2.0  # 30 % above 1.5 + 0.05; samples 10..19 overlap with the TAS ones
    f = _flight("x", tas_kt=tas, az_g=az)
    mask, frac = outside(_unit_envelope(), f)
    assert frac == {"tas_kt": pytest.approx(0.2), "az_g": pytest.approx(0.3)}
    assert mask.sum() == 40 and mask[:40].all() and not mask[40:].any()
    s = flight_envelope(_unit_envelope(), f)
    assert s.outside_frac == pytest.approx(0.4)
    assert s.signal == "az_g"  # more often outside than tas_kt
    # az 2.0 is 0.5 spans above 1.5; tas 80 is 0.2 spans below 100
    assert s.excess_span == pytest.approx(0.5)


def test_inside_flight_is_all_clear():
    f = _flight("in", tas_kt=np.linspace(100, 200, 50), az_g=np.linspace(0.5, 1.5, 50))
    s = flight_envelope(_unit_envelope(), f)
    assert s.outside_frac == 0.0 and s.signal is None and s.excess_span == 0.0
    assert s.fractions == {"tas_kt": 0.0, "az_g": 0.0}


@pytest.mark.parametrize(("margin", "is_outside"), [(0.0, True), (0.03, True), (0.05, False),
                                                    (0.10, False)])
def test_margin_is_a_fraction_of_the_span(margin, is_outside):
    # 204 kt is 4 % of the 100 kt span above the highest training TAS
    f = _flight("m", tas_kt=np.array([150.0, 204.0]), az_g=np.array([1.0, 1.0]))
    mask, frac = outside(_unit_envelope(margin), f)
    assert bool(mask[1]) is is_outside and not mask[0]
    assert frac["tas_kt"] == (0.5 if is_outside else 0.0)


def test_excess_is_measured_from_the_bound_not_the_widened_limit():
    f = _flight("e", tas_kt=np.array([150.0, 80.0]), az_g=np.array([1.0, 1.0]))
    assert flight_envelope(_unit_envelope(0.1), f).excess_span == pytest.approx(0.2)


def test_signal_constant_in_training():
    env = Envelope(("flap_deg",), (0.0,), (0.0,))
    f = _flight("c", flap_deg=np.array([0.0, 0.0, 5.0, 0.0]))
    s = flight_envelope(env, f)
    assert s.outside_frac == 0.25 and s.signal == "flap_deg" and math.isinf(s.excess_span)


def test_missing_signal_raises_naming_the_column():
    f = _flight("nope", tas_kt=np.full(10, 150.0))
    with pytest.raises(DataError, match="az_g"):
        outside(_unit_envelope(), f)
    with pytest.raises(DataError, match="az_g"):
        envelope_of_signals(["tas_kt", "az_g"], [f])


def test_bad_margin_and_empty_training():
    with pytest.raises(DataError, match="margin"):
        Envelope(("a_g",), (0.0,), (1.0,), margin=-0.1)
    with pytest.raises(DataError, match="no training flights"):
        envelope_of_signals(["a_g"], [])


def _lin_flight(fid, n, seed, tas_range):
    rng = np.random.default_rng(seed)
    az = 1.0 + 0.1 * rng.standard_normal(n)
    qbar = np.linspace(*tas_range, n) ** 2 / 300.0
    tas = np.linspace(*tas_range, n)
    return _flight(fid, az_g=az, qbar_psf=qbar, tas_kt=tas,
                   ax_g=0.05 * rng.standard_normal(n),
                   alpha_vane_deg=2.0 + 3.0 * az * 300.0 / qbar)


def test_envelope_of_a_fitted_model_uses_its_signals_and_derived_ones():
    cfg = FitConfig.paper_table1(target="alpha_vane_deg", inputs=("cl_norm", "ax_g"),
                    derived={"cl_norm": "az_g / qbar_psf * 100"}, ny=0, nu=0, degree=1,
                    selection="all", scheduling={"tas_kt": 1})
    train = [_lin_flight("t1", 400, 1, (150.0, 200.0)), _lin_flight("t2", 400, 2, (150.0, 200.0))]
    model = FPNARX(cfg).fit(train, train)
    signals, derived = model_signals(model)
    assert set(signals) == {"cl_norm", "ax_g", "tas_kt"} and "alpha_vane_deg" not in signals
    assert derived == {"cl_norm": "az_g / qbar_psf * 100"}
    env = envelope_of(model, train)
    cl = np.concatenate([(f.data.az_g / f.data.qbar_psf * 100).to_numpy() for f in train])
    i = env.signals.index("cl_norm")
    assert env.low[i] == pytest.approx(np.percentile(cl, 0.1))
    assert env.high[i] == pytest.approx(np.percentile(cl, 99.9))
    # a slow flight: every sample's TAS (and cl_norm, at low qbar) below the training range
    slow = _lin_flight("slow", 200, 3, (80.0, 120.0))
    s = flight_envelope(env, slow)
    assert s.outside_frac == 1.0 and s.fractions["tas_kt"] == 1.0
    # the derived column is computed from the flight, so a flight lacking qbar_psf is refused
    with pytest.raises(DataError, match="qbar_psf"):
        outside(env, _flight("noq", az_g=np.ones(5), ax_g=np.zeros(5), tas_kt=np.ones(5)))


# ------------------------------------------------------------------ in the validate report


def _heavy(root):
    """One validation flight at twice the training weight: qbar twice the training range."""
    meta = FlightMeta(flight_id="lheavy", regime="landing", split="validation",
                      sample_rate_hz=synth.RATE_HZ, aircraft="synthetic", seed=99,
                      conditions={"gross_weight_lbs": 150000.0})
    write_flight(flight_path(root, "landing", "validation", "lheavy"),
                 synth.flight_frame(400, 99, 150000.0), meta)
    return root


def test_validate_reports_the_envelope_per_flight_and_regime(tmp_path):
    data = synth.write_dataset(tmp_path / "d")
    heavy = _heavy(tmp_path / "heavy")
    ids = [f"lstr{i:03d}" for i in range(2)] + [f"lest{i:03d}" for i in range(3)]
    model = synth.StandInModel("landing", 0.1, ids)
    s = validate([model], data, tmp_path / "r", extra_data={"heavy": heavy}, figures=False,
                 baselines=False)
    env = s["envelope"]["landing"]
    assert env["available"] and set(env["signals"]) == {"ax_g", "az_g", "qbar_psf"}
    # the envelope is that of the estimation flights (where phase (b) fits the coefficients)
    est = load_flights(data, "landing", "estimation")
    ref = envelope_of_signals(["ax_g", "az_g", "qbar_psf"], est)
    assert env["training_flights"] == ["lest000", "lest001", "lest002"]
    assert env["signals"]["qbar_psf"]["high"] == ref.high[2]
    ft = pd.read_parquet(tmp_path / "r" / "flights.parquet").set_index("flight_id")
    for f in load_flights(data, "landing", "validation"):
        assert ft.loc[f.flight_id, "envelope_outside_frac"] == pytest.approx(
            flight_envelope(ref, f).outside_frac, abs=0)
    # qbar = B W Nz / (alpha - A): twice the weight, twice the qbar, above the training range
    h = ft.loc["lheavy"]
    assert h["envelope_outside_frac"] > 0.9 and h["envelope_signal"] == "qbar_psf"
    listed = {f["flight_id"]: f for f in env["flights_outside"]}
    assert set(listed) == set(ft.index[ft["envelope_outside_frac"] > 0.05])
    assert listed["lheavy"]["dataset"] == "heavy" and "lest000" not in listed
    assert "Training envelope" in (tmp_path / "r" / "report.html").read_text()


def test_validate_without_the_training_flights_leaves_the_columns_empty(tmp_path):
    data = synth.write_dataset(tmp_path / "d")
    model = synth.StandInModel("landing", 0.1, ["not-in-this-data-set"])
    s = validate([model], data, tmp_path / "r", figures=False, baselines=False)
    assert s["envelope"] == {"landing": {"available": False}}
    assert any("training envelope not computed" in n for n in s["notes"])
    ft = pd.read_parquet(tmp_path / "r" / "flights.parquet")
    assert ft["envelope_outside_frac"].isna().all() and ft["envelope_signal"].isna().all()
