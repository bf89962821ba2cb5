import numpy as np

from aoa_vs.ident import FitConfig
from aoa_vs.ident.inputs import rank_inputs
from aoa_vs.ident.synthetic import make_flights

from .helpers import LEVELS

NAMES = ("az_g", "ax_g", "tas_kt", "theta_deg")


def _system(s, rng):
    return (3.0 * s["ax_g"] - 1.0 * s["az_g"] + 0.2 * s["az_g"] * s["tas_kt"]
            + 0.01 * rng.standard_normal(len(s["az_g"])))


def test_inputs_are_ranked_by_what_they_add():
    flights = make_flights(_system, 4, 600, seed=4, inputs=NAMES, pole=0.6, levels=LEVELS)
    cfg = FitConfig.paper_table1(inputs=NAMES, nu=0, max_terms=6, scheduling={})
    rows = rank_inputs(flights[:2], cfg, validation_flights=flights[2:])
    assert [r["input"] for r in rows[:3]] == ["ax_g", "az_g", "tas_kt"]
    gains = [r["gain_pct"] for r in rows]
    assert gains[0] > gains[1] > gains[2] > 0
    assert abs(gains[3]) < 1e-3  # theta_deg adds nothing
    assert rows[2]["nmse_pct"] < 0.01
    no_val = rank_inputs(flights[:2], cfg, max_inputs=2)
    assert [r["input"] for r in no_val] == ["ax_g", "az_g"]
    assert np.isfinite([r["nmse_pct"] for r in no_val]).all()
