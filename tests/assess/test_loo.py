"""Leave-one-out on synthetic manoeuvres: the envelope fraction of each held-out flight."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aoa_vs.assess.loo import HeldOut, in_sample, leave_one_out
from aoa_vs.dataset import Flight, FlightMeta
from aoa_vs.errors import DataError
from aoa_vs.ident import FitConfig
from tests.ingest.flight_test_data import ATTAS, needs

N = 500
LINEAR = FitConfig.paper_table1(
    inputs=("az_g", "qbar_psf"), nu=0, degree=1, selection="all", scheduling={})


def _manoeuvre(fid: str, qbar_range: tuple[float, float], seed: int) -> Flight:
    """AoA from the lift equation 2 + 300 Nz / qbar: linear in Nz, qbar only over a small range."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / 25.0
    az = 1.0 + 0.1 * np.sin(0.8 * t + rng.uniform(0, 6))
    qbar = np.linspace(*qbar_range, N)
    data = pd.DataFrame({"time_s": t, "az_g": az, "qbar_psf": qbar,
                         "alpha_vane_deg": 2.0 + 300.0 * az / qbar})
    meta = FlightMeta(flight_id=fid, regime="clean", split="estimation", sample_rate_hz=25.0,
                      aircraft="synthetic", seed=seed)
    return Flight(data=data, meta=meta)


@pytest.fixture(scope="module")
def flights():
    return [_manoeuvre("fast1", (100.0, 200.0), 1), _manoeuvre("fast2", (100.0, 200.0), 2),
            _manoeuvre("slow", (40.0, 80.0), 3)]


def test_held_out_envelope_fraction(flights):
    res = {r.flight_id: r for r in leave_one_out(flights, LINEAR)}
    # fast1 held out: fast2 + slow span qbar 40..200, so fast1 lies inside
    assert res["fast1"].outside_envelope_frac == 0.0
    assert res["fast2"].outside_envelope_frac == 0.0
    # slow held out: every sample's qbar (<= 80 psf) is below 100 - 5 % of the 100 psf span
    assert res["slow"].outside_envelope_frac == 1.0
    # and that is where the linear sensor's error is large: extrapolating 1/qbar
    assert res["slow"].mean_abs_error_deg > 3 * res["fast1"].mean_abs_error_deg


def test_in_sample_flights_are_inside_their_own_envelope(flights):
    assert [r.outside_envelope_frac for r in in_sample(flights, LINEAR)] == [0.0, 0.0, 0.0]


def test_held_out_without_a_model_input_is_refused(flights):
    broken = Flight(data=flights[2].data.drop(columns=["qbar_psf"]), meta=flights[2].meta)
    with pytest.raises(DataError, match="qbar_psf"):
        leave_one_out([*flights[:2], broken], LINEAR)


def test_default_keeps_existing_callers_working():
    r = HeldOut("x", 0.1, 0.5, 0.0, 3)
    assert math.isnan(r.outside_envelope_frac) and r.cell() == "0.100 / 0.50"


@needs(ATTAS, "ATTAS")
def test_attas_stall_approach_lies_outside_the_cruise_envelope(tmp_path):
    from aoa_vs import dataset
    from aoa_vs.ingest.importer import import_logs

    files = ("fAttasElv1.mat", "fAttasAil1.mat", "fAttasRud1.mat", "fAttas_qst01.asc")
    mapping = Path(__file__).resolve().parents[2] / "mappings" / "attas.toml"
    res = import_logs([ATTAS / f for f in files], mapping, tmp_path, "clean", "estimation")
    flights = [dataset.read_flight(r.path) for r in res]
    lift = FitConfig.paper_table1(inputs=("cl_norm", "elevator_deg", "qhat_norm"), nu=0, degree=1,
                     selection="all", scheduling={})
    frac = {r.flight_id: r.outside_envelope_frac for r in leave_one_out(flights, lift)}
    # measured: Elv1 0.187 (its elevator inputs exceed the other manoeuvres'), Ail1 0, Rud1 0,
    # qst01 0.848 (cl_norm: the low-speed, high-AoA lift coefficients were never flown)
    assert frac["fAttasAil1"] == 0.0 and frac["fAttasRud1"] == 0.0
    assert 0.15 < frac["fAttasElv1"] < 0.25
    assert frac["fAttas_qst01"] > 0.8
