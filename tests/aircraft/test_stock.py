"""Stock JSBSim aircraft through their descriptions: same regimes, same API as the rj90."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from aoa_vs.flightgen.airframe import known_airframes, load_airframe
from aoa_vs.flightgen.characterise import fly_doublets
from aoa_vs.flightgen.trim import aircraft_path, trim_flight

from .conftest import mid_condition

CASES = [(name, regime) for name in known_airframes()
         for regime in ("landing", "takeoff", "clean")]
#: Which shipped aircraft have slats: stated here, so that a description that loses (or gains)
#: its slats fails this test instead of skipping its slat check.
HAS_SLATS = {"rj90": True, "fokker100": False, "737": False}


@pytest.mark.parametrize(("name", "regime"), CASES)
def test_every_description_trims_mid_envelope_in_its_configuration(name: str,
                                                                   regime: str) -> None:
    af = load_airframe(name)
    reg = af.regime(regime)
    tr = trim_flight(af, regime, mid_condition(af, regime), 100.0)
    f = tr.fdm
    assert f[af.properties.flap_pos] == pytest.approx(reg.flap_deg * af.scaling.flap_pos_per_deg,
                                                      abs=1e-6)
    assert af.has_slats is HAS_SLATS[name]
    if HAS_SLATS[name]:
        assert f[af.properties.slat_pos_deg] == pytest.approx(reg.slat_deg)
        assert (reg.slat_deg > 0) is (regime != "clean")  # slats out below the clean regime
    else:
        assert reg.slat_deg == 0.0 and af.properties.slat_pos_deg == ""
    assert f[af.properties.gear_pos_norm] == (1.0 if reg.gear_down else 0.0)
    assert reg.limits.min_alpha_deg < tr.alpha_deg < reg.limits.max_alpha_deg
    assert tr.gamma_deg == pytest.approx(reg.gamma_deg, abs=0.05)


def test_737_is_loaded_from_a_derived_copy_without_sockets() -> None:
    af = load_airframe("737")
    path = aircraft_path(af) / "737" / "737.xml"
    root = ET.parse(path).getroot()
    assert root.findall("input") == [] and root.findall("output") == []
    names = [pm.get("name") for pm in root.iter("pointmass")]
    assert names == ["aoa_vs_payload"]
    assert "jsbsim" not in str(path.parent.parent)  # never the installed stock directory


def test_stock_aircraft_log_pitch_trim_as_stabilizer() -> None:
    af = load_airframe("fokker100")
    assert not af.has_stabilizer and not af.has_slats
    tr = trim_flight(af, "clean", mid_condition(af, "clean"), 100.0)
    assert tr.stabilizer_deg == pytest.approx(tr.pitch_trim_norm * 20.0535)


@pytest.mark.parametrize("name", ["fokker100", "737"])
def test_stock_aircraft_fly_light_turbulence_doublets(name: str) -> None:
    af = load_airframe(name)
    d = fly_doublets(af, "clean", mid_condition(af, "clean"), "light", seed=2)
    assert d.controlled, d.reason
