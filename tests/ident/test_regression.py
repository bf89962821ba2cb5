"""Results pinned to the identification code as it was before the engine rework (issue 15).

``data/regression.json`` was written by ``python -m tests.ident.test_regression`` run on the
code of main at d5432ad (Householder/CholeskyQR2 ``frols.compress`` on explicit Kronecker
blocks; ``git archive d5432ad aoa_vs | tar -x -C OLD`` and ``PYTHONPATH=OLD``), never by the
code it checks. Each case fits a short synthetic campaign with an
explicit configuration covering one path of the method (Table-1 SDC with a rank-deficient pooled
matrix, SDC with an AR term, the recommended design's derived regressor and lags, per-flight
offsets with WLS and cross-validated orders) and records the terms, the pooled coefficients,
the per-flight variances, the rank and dependent columns, the selection history and the
simulation errors on held-out flights. Where the method is unchanged the results must be the
same: terms and rank exactly, every number to 1e-12 relative to its array's largest entry.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from aoa_vs.dataset import PAPER_INPUTS
from aoa_vs.ident import FPNARX, FitConfig
from aoa_vs.ident.synthetic import make_flights

FIXTURE = Path(__file__).parent / "data" / "regression.json"
TOL = 1e-12

#: campaign-like levels: slow TAS and qbar (highly correlated lags), a stabilizer that is
#: constant within a flight (its two lags are exact twins), small ax
LEVELS = {
    "az_g": (-1.0, 0.05, 0.12),
    "ax_g": (0.03, 0.02, 0.03),
    "qbar_psf": (55.0, 8.0, 3.0),
    "tas_kt": (128.0, 8.0, 2.5),
    "elevator_deg": (-3.0, 1.0, 1.5),
    "stabilizer_deg": (-2.0, 1.0, 0.0),
    "theta_deg": (3.0, 1.0, 2.5),
    "gross_weight_fms_lbs": (75000.0, 6000.0, 0.0),
    "q_dps": (0.0, 0.2, 2.0),
}


def aoa_like(s, rng):
    """A smooth nonlinear AoA of the paper's inputs plus 0.02 deg vane noise."""
    az, ax, q, v = s["az_g"], s["ax_g"], s["qbar_psf"], s["tas_kt"]
    alpha = 57.3 * np.arctan2(ax, -az) + 4.0 * (-az) * 60.0 / q
    alpha += 0.02 * s["elevator_deg"] * v / 130 + 0.03 * s["theta_deg"] + 0.1 * s["stabilizer_deg"]
    return alpha + 0.02 * rng.standard_normal(len(az))


def lift_like(s, rng):
    """AoA from the lift equation, W nz / qbar, with a pitch-rate and elevator share."""
    cls = s["gross_weight_fms_lbs"] * (-s["az_g"]) / s["qbar_psf"] / 1000.0
    return 0.6 * cls - 1.0 + 0.1 * s["elevator_deg"] + 0.05 * s["q_dps"] \
        + 0.02 * rng.standard_normal(len(cls))


def campaign(system, inputs, seed, levels, n=1200, splits=(3, 4, 2)):
    """Structure, estimation and validation flights of one synthetic campaign."""
    out = []
    for k, (split, count) in enumerate(zip(("structure", "estimation", "validation"), splits,
                                           strict=True)):
        out.append(make_flights(system, count, n, seed=seed + k, split=split, inputs=inputs,
                                pole=0.98, levels={**LEVELS, **levels}, prefix=f"{split[0]}"))
    return out


#: a moving stabilizer where selection runs: with a fixed one, ``ax_g[t]*stabilizer_deg[t]`` is
#: ``ax_g[t]`` times a constant in every flight, an exact tie of ERR that rounding breaks
MOVING_STAB = {"stabilizer_deg": (-2.0, 1.0, 0.3)}


CASES = {
    "table1_sdc": (dict(target="alpha_vane_deg", inputs=PAPER_INPUTS, ny=0, nu=1, delay=0,
                        degree=2, selection="sdc", alpha=0.2, beta=0.8, max_terms=22,
                        scheduling={"ax_g": 1, "tas_kt": 2}), aoa_like, PAPER_INPUTS, 11,
                   MOVING_STAB),
    "sdc_ar": (dict(target="alpha_vane_deg", inputs=("az_g", "ax_g", "qbar_psf", "elevator_deg"),
                    ny=1, nu=1, degree=2, selection="sdc", max_terms=8, stop="max_terms",
                    scheduling={"tas_kt": 1}), aoa_like, PAPER_INPUTS, 21, {}),
    "lift_all": (dict(target="alpha_true_deg",
                      inputs=("cls_norm", "elevator_deg", "stabilizer_deg", "q_dps", "ax_g"),
                      ny=0, nu={"cls_norm": 15, "ax_g": 5}, degree=1, selection="all",
                      derived={"cls_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000"},
                      scheduling={"tas_kt": 1}),
                 lift_like, (*PAPER_INPUTS, "gross_weight_fms_lbs", "q_dps"), 31, {}),
    "offsets_wls_cv": (dict(target="alpha_vane_deg", inputs=("az_g", "ax_g", "elevator_deg"),
                            ny=0, nu=1, degree=2, selection="err", max_terms=8, stop="bic",
                            scheduling={"tas_kt": 2, "ax_g": 1}, scheduling_orders="cv",
                            cv_folds=2, estimator="wls", flight_offsets="median"),
                       aoa_like, PAPER_INPUTS, 41, {}),
}


def record(name: str) -> dict:
    """Fit one case and return what the fixture pins."""
    kwargs, system, inputs, seed, levels = CASES[name]
    struct, est, val = campaign(system, inputs, seed, levels)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rank-deficient pooled matrix: expected in table1
        m = FPNARX(FitConfig.paper_table1(**kwargs)).fit(struct, est)
    errors = []
    for f in val:
        e = m.simulate(f) - f.data[m.target_].to_numpy()[m.max_lag_:]
        errors.append([float(np.max(np.abs(e))), float(np.mean(np.abs(e)))])
    hist = [[h[k] for k in ("err_pct", "delta_nmse_pct", "criterion", "cumulative_err_pct",
                            "nmse_pct")] for h in m.history_]
    return {
        "terms": list(m.terms_),
        "basis": list(m.basis_),
        "rank": int(m.rank_),
        "dependent_columns": list(m.dependent_columns_),
        "coef": m.coef_.tolist(),
        "sigma2": [m.sigma2_[f.flight_id] for f in est],
        "offsets": [m.flight_offsets_.get(f.flight_id, 0.0) for f in est],
        "history": np.nan_to_num(np.array(hist, dtype=float).reshape(-1, 5), nan=0.0).tolist(),
        "order_scores": [r["score"] for r in m.order_table_],
        "validation_peak_mean": errors,
    }


@pytest.fixture(scope="module")
def expected():
    return json.loads(FIXTURE.read_text())


def _close(got, want, what):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    scale = max(float(np.abs(want).max(initial=0.0)), 1e-300)
    err = float(np.abs(got - want).max(initial=0.0)) / scale
    assert err <= TOL, f"{what}: relative difference {err:.3g} > {TOL:g}"


@pytest.mark.parametrize("name", sorted(CASES))
def test_results_identical_to_before_the_engine_rework(name, expected):
    got, want = record(name), expected[name]
    assert got["terms"] == want["terms"]
    assert got["basis"] == want["basis"]
    assert got["rank"] == want["rank"]
    assert got["dependent_columns"] == want["dependent_columns"]
    for key in ("coef", "sigma2", "offsets", "history", "order_scores", "validation_peak_mean"):
        _close(got[key], want[key], f"{name}: {key}")


if __name__ == "__main__":  # regenerate (only ever from the code the fixture pins)
    FIXTURE.parent.mkdir(exist_ok=True)
    doc = {name: record(name) for name in sorted(CASES)}
    FIXTURE.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {FIXTURE}", file=sys.stderr)
