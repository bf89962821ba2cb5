"""The rj90 JSBSim files: generated from their source, engines, surfaces, auto-trim law."""

from __future__ import annotations

import importlib.util
import sys

import pytest

from aoa_vs.flightgen.trim import Condition, new_fdm, trim_flight
from aoa_vs.resources import shipped_dir

from .conftest import mid_condition


def _builder():
    script = shipped_dir("aircraft") / "rj90" / "build_rj90.py"
    spec = importlib.util.spec_from_file_location("build_rj90", script)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("build_rj90", mod)  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_committed_xml_is_what_the_generator_writes() -> None:
    for path, text in _builder().outputs().items():
        assert path.read_text(encoding="utf-8") == text, f"{path} is stale: run build_rj90.py"


def test_engines_run_standalone_with_class_thrust(rj90) -> None:
    fdm = new_fdm(rj90, 100.0)
    assert fdm["propulsion/engine[0]/set-running"] == 1  # no FlightGear properties needed
    fdm = _airborne(rj90, "takeoff").fdm
    for i in range(2):
        fdm[f"fcs/throttle-cmd-norm[{i}]"] = 1.0
    _run(fdm, 15.0)  # spool up
    mach, h = fdm["velocities/mach"], fdm["atmosphere/density-altitude"]
    sigma = (1 - 6.8756e-6 * h) ** 4.2559
    expected = 14500 * sigma**0.8 * (1 - 0.75 * mach + 0.45 * mach**2)
    for i in range(2):
        assert fdm[f"propulsion/engine[{i}]/n1"] > 95
        assert fdm[f"propulsion/engine[{i}]/thrust-lbs"] == pytest.approx(expected, rel=0.06)


def _airborne(rj90, regime: str = "clean"):
    return trim_flight(rj90, regime, mid_condition(rj90, regime), 100.0)


def _run(fdm, seconds: float) -> None:
    for _ in range(round(seconds / fdm.get_delta_t())):
        fdm.run()


def test_flaps_and_slats_move_separately_at_actuator_rates(rj90) -> None:
    fdm = _airborne(rj90, "clean").fdm
    fdm["fcs/flap-cmd-norm"] = 0.5  # 20 deg: 10 s from 0
    _run(fdm, 5.0)
    assert fdm["fcs/flap-pos-deg"] == pytest.approx(10.0, abs=0.3)
    assert fdm["fcs/slat-pos-deg"] == 0.0
    fdm["fcs/slat-cmd-norm"] = 1.0  # 25 deg in 8 s
    _run(fdm, 4.0)
    assert fdm["fcs/slat-pos-deg"] == pytest.approx(12.5, abs=0.3)
    _run(fdm, 6.0)
    assert fdm["fcs/flap-pos-deg"] == pytest.approx(20.0)
    assert fdm["fcs/slat-pos-deg"] == pytest.approx(25.0)


def test_pitch_trim_command_moves_the_stabilizer_not_the_elevator(rj90) -> None:
    tr = _airborne(rj90)
    fdm = tr.fdm
    fdm["fcs/autotrim-enable"] = 0.0
    fdm["fcs/pitch-trim-cmd-norm"] = tr.pitch_trim_norm - 0.25  # 3 deg more nose-up
    _run(fdm, 2.0)
    moved = tr.stabilizer_deg - fdm["fcs/stabilizer-pos-deg"]
    assert moved == pytest.approx(1.0, abs=0.02)  # rate limited to 0.5 deg/s
    assert fdm["fcs/elevator-pos-deg"] == pytest.approx(0.0, abs=1e-9)
    _run(fdm, 6.0)
    assert tr.stabilizer_deg - fdm["fcs/stabilizer-pos-deg"] == pytest.approx(3.0, abs=0.01)


def test_auto_trim_unloads_a_held_elevator_slowly(rj90) -> None:
    tr = _airborne(rj90, "landing")
    fdm = tr.fdm
    fdm["fcs/elevator-cmd-norm"] = -0.08  # 2 deg trailing edge up, held
    stab, rates = [], []
    for _ in range(30):
        _run(fdm, 1.0)
        stab.append(fdm["fcs/stabilizer-pos-deg"])
    rates = [b - a for a, b in zip(stab, stab[1:], strict=False)]
    assert stab[-1] < tr.stabilizer_deg - 0.5  # stabilizer went nose-up
    assert max(abs(r) for r in rates) <= 0.3 + 1e-6  # deg/s, FBW auto-trim rate limit
    assert abs(fdm["fcs/elevator-pos-deg"]) < 0.6  # unloaded to about the deadband


@pytest.mark.parametrize("setting", ["disabled", "below 50 ft"])
def test_auto_trim_only_when_enabled_and_airborne(rj90, setting: str) -> None:
    if setting == "disabled":
        tr = _airborne(rj90, "landing")
        tr.fdm["fcs/autotrim-enable"] = 0.0
    else:
        tr = trim_flight(rj90, "landing", Condition(66000, 25, 30.0, 140.0, gamma_deg=0.0),
                         100.0)
    tr.fdm["fcs/elevator-cmd-norm"] = -0.08
    _run(tr.fdm, 2.0)
    assert tr.fdm["fcs/stabilizer-pos-deg"] == pytest.approx(tr.stabilizer_deg, abs=1e-9)


def test_stands_on_its_gear_and_rolls_with_thrust(rj90) -> None:
    from aoa_vs.flightgen.trim import set_mass

    fdm = new_fdm(rj90, 100.0)
    fdm["ic/h-agl-ft"] = 0.0
    fdm["ic/vc-kts"] = 0.0
    fdm["gear/gear-cmd-norm"] = 1.0
    set_mass(fdm, rj90, 70000.0, 25.0)
    fdm.run_ic()
    _run(fdm, 10.0)
    assert [fdm[f"gear/unit[{i}]/WOW"] for i in range(3)] == [1.0, 1.0, 1.0]
    assert abs(fdm["attitude/theta-deg"]) < 1.0
    assert fdm["forces/fbz-gear-lbs"] == pytest.approx(-70000.0, rel=0.01)
    for i in range(2):
        fdm[f"fcs/throttle-cmd-norm[{i}]"] = 1.0
    _run(fdm, 20.0)
    assert fdm["velocities/vc-kts"] > 80.0
    assert abs(fdm["attitude/phi-deg"]) < 0.5
