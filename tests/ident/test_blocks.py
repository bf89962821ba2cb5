import pickle

import numpy as np

from aoa_vs.dataset import flight_path, write_flight
from aoa_vs.ident import FitConfig
from aoa_vs.ident.blocks import BlockSpec, estimation_block
from aoa_vs.ident.candidates import fit_scaling, lagged_signals, monomials
from aoa_vs.ident.pooling import kron_rows

from .helpers import fp_flights


def test_estimation_block_is_the_qr_factor_of_the_flights_pooled_regressors(tmp_path):
    f = fp_flights(n_flights=1, n=300, noise=0.1)[0]
    cfg = FitConfig.paper_table1(inputs=("az_g", "ax_g"), degree=1, scheduling={"tas_kt": 2})
    signals = tuple(lagged_signals(cfg))
    monos = tuple(monomials(len(signals), 1))
    arr = {c: f.data[c].to_numpy() for c in cfg.columns}
    spec = BlockSpec(cfg, signals, monos, fit_scaling([arr], ["alpha_vane_deg", "az_g", "ax_g"]),
                     fit_scaling([arr], ["tas_kt"], center=True))
    spec = pickle.loads(pickle.dumps(spec))  # travels to a worker
    res = estimation_block(f, spec)
    # independent: raw Omega = p kron ell from the data, scaled the same way
    z = {n: arr[n] / spec.scaling.scale[n] for n in ("alpha_vane_deg", "az_g", "ax_g")}
    v = (arr["tas_kt"][1:] - spec.sched_scaling.center["tas_kt"]) / \
        spec.sched_scaling.scale["tas_kt"]
    p = np.column_stack([np.ones(299), z["az_g"][1:], z["az_g"][:-1], z["ax_g"][1:],
                         z["ax_g"][:-1]])
    om = np.column_stack([kron_rows(p, np.column_stack([np.ones(299), v, v**2])),
                          z["alpha_vane_deg"][1:]])
    np.testing.assert_allclose(res.block.T @ res.block, om.T @ om, rtol=1e-9, atol=1e-9)
    assert res.n_rows == 299 and res.meta.flight_id == f.flight_id
    path = write_flight(flight_path(tmp_path, "landing", "estimation", f.flight_id), f.data,
                        f.meta, required=list(f.data.columns))
    from_file = estimation_block(path, spec)
    np.testing.assert_array_equal(from_file.block, res.block)
    assert from_file.digest == res.digest
