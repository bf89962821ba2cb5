import warnings

import numpy as np
import pytest

from aoa_vs.dataset import PAPER_INPUTS
from aoa_vs.errors import ConfigError
from aoa_vs.ident import FPNARX, FitConfig
from aoa_vs.ident.grouped import select_blocks
from aoa_vs.ident.kernel import r_factor
from aoa_vs.ident.synthetic import FP_NOISE_DEG, FP_SYSTEM, fp_flights

#: paper Table 1: inputs, lags 0..1, degree 2 (120 candidates), scheduling ax (1), TAS (1, 2)
TABLE1 = dict(target="alpha_vane_deg", inputs=PAPER_INPUTS, ny=0, nu=1, delay=0, degree=2,
              alpha=0.2, beta=0.8, max_terms=22, scheduling={"ax_g": 1, "tas_kt": 2})


def _errors(model, flights):
    """Max over flights of the peak and of the mean |error| against the noise-free truth."""
    e = [model.simulate(f) - f.data["alpha_true_deg"].to_numpy()[model.max_lag_:]
         for f in flights]
    return max(np.abs(x).max() for x in e), max(np.abs(x).mean() for x in e)


@pytest.fixture(scope="module")
def campaign():
    return (fp_flights(4, 1200, seed=1, split="structure", prefix="s"),
            fp_flights(8, 1200, seed=2, prefix="e"),
            fp_flights(4, 1200, seed=3, split="validation", prefix="v"))


@pytest.fixture(scope="module")
def two_phase(campaign):
    struct, est, val = campaign
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rank-deficient pooled matrix: part of the finding
        m = FPNARX(FitConfig.paper_table1(**TABLE1, selection="sdc")).fit(struct, est)
    return m, _errors(m, val)


@pytest.mark.parametrize("selection", ["fp-sdc", "fp-err"])
def test_fp_selection_recovers_the_known_fp_system(campaign, two_phase, selection):
    struct, est, val = campaign
    m = FPNARX(FitConfig.paper_table1(**TABLE1, selection=selection, stop="bic")).fit(struct, est)
    assert set(m.terms_) == set(FP_SYSTEM)
    assert m.rank_ == m.coef_.size == 24 and not m.dependent_columns_
    peak, mean = _errors(m, val)
    assert peak <= 0.02 and mean <= 0.005  # the noise is 0.02 deg on the vane
    # the paper's two-phase selection on the same flights: 22 terms, stand-ins for the
    # parameter dependence, a rank-deficient pooled matrix, and (measured) 0.019 / 0.0019 deg
    old, (old_peak, old_mean) = two_phase
    assert len(old.terms_) == 22 and old.rank_ < old.coef_.size
    assert 0.01 < old_peak < 0.03 and 0.001 < old_mean < 0.003
    assert peak < old_peak / 2.5 and mean < old_mean / 2


def test_a_block_that_adds_nothing_is_never_taken_and_bic_stops_on_noise():
    rng = np.random.default_rng(0)
    n, nb = 2000, 2
    x1, x2, z = rng.normal(size=(3, n))
    ell = np.column_stack([np.ones(n), z])
    p = np.column_stack([np.ones(n), x1, x2, 2 * x1 - x2])  # term 3: in the span of 1 and 2
    omega = (p[:, :, None] * ell[:, None, :]).reshape(n, -1)
    y = (1 + 0.5 * z) * x1 + 0.01 * rng.normal(size=n)
    blocks = [r_factor(np.column_stack([omega[k::2], y[k::2]])) for k in range(2)]
    names = ["1", "x1", "x2", "x1-x2"]
    sel = select_blocks(blocks, names, nb, n_rows=[n // 2] * 2, criterion="fp-sdc",
                        stop="max_terms", max_terms=4, forced=[0])
    assert sel.terms[:2] == [0, 1] and len(sel.terms) == 3
    assert len({2, 3} & set(sel.terms)) == 1  # with x2 (or x1-x2) in, the other adds nothing
    bic = select_blocks(blocks, names, nb, n_rows=[n // 2] * 2, stop="bic", forced=[0])
    assert bic.terms == [0, 1]  # x2 only fits noise: BIC stops
    assert bic.history[1].err_pct > 99.0


def test_fp_sdc_needs_a_static_model():
    with pytest.raises(ConfigError, match="fp-sdc.*ny = 0"):
        FitConfig.paper_table1(**{**TABLE1, "ny": 1}, selection="fp-sdc")
    FitConfig.paper_table1(**{**TABLE1, "ny": 1}, selection="fp-err")  # ERR needs no simulation


def test_fp_flights_are_the_documented_system():
    f = fp_flights(1, 400, seed=5)[0].data
    noise = f["alpha_vane_deg"] - f["alpha_true_deg"]
    assert abs(noise.std() - FP_NOISE_DEG) < 0.003
    u, v = (f["ax_g"] - 0.05) / 0.03, (f["tas_kt"] - 130) / 10
    a = FP_SYSTEM["az_g[t-1]"]
    want = sum(c * b for c, b in zip(FP_SYSTEM["1"], (1, u, v, v**2), strict=True)) \
        + sum(c * b for c, b in zip(a, (1, u, v, v**2), strict=True)) * f["az_g"].shift(1)
    for term in ("qbar_psf[t]", "elevator_deg[t]", "theta_deg[t-1]", "az_g[t]*qbar_psf[t]"):
        th = sum(c * b for c, b in zip(FP_SYSTEM[term], (1, u, v, v**2), strict=True))
        mono = {"qbar_psf[t]": f["qbar_psf"], "elevator_deg[t]": f["elevator_deg"],
                "theta_deg[t-1]": f["theta_deg"].shift(1),
                "az_g[t]*qbar_psf[t]": f["az_g"] * f["qbar_psf"]}[term]
        want = want + th * mono
    np.testing.assert_allclose(f["alpha_true_deg"][1:], want[1:], rtol=1e-12)
