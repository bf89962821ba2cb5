import json

import numpy as np
import pytest

from aoa_vs.cli import main
from aoa_vs.dataset import flight_path, write_flight
from aoa_vs.ident import load_model
from aoa_vs.ident.synthetic import make_flights


def _system(s, rng):
    return 4 + 20 * s["ax_g"] - 2 * s["az_g"] + 0.01 * rng.standard_normal(len(s["az_g"]))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    for regime, splits in (("landing", ("structure", "estimation", "validation")),
                           ("clean", ("estimation",))):
        for k, split in enumerate(splits):
            for f in make_flights(_system, 2, 300, seed=10 * k, regime=regime, split=split,
                                  prefix=f"{regime[0]}{split[0]}"):
                write_flight(flight_path(root, regime, split, f.flight_id), f.data, f.meta)
    return root


@pytest.fixture
def config(tmp_path):
    p = tmp_path / "fit.toml"
    # the paper's Table-1 candidates, written out (the package default is another design)
    p.write_text('target = "alpha_vane_deg"\ninputs = ["az_g", "ax_g", "qbar_psf", "tas_kt", '
                 '"elevator_deg", "stabilizer_deg", "theta_deg"]\nny = 0\nnu = 1\n'
                 'degree = 2\nselection = "sdc"\nmax_terms = 4\n[scheduling]\ntas_kt = 1\n')
    return p


def run(args, capsys):
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.err


def test_fit_every_regime_into_a_folder(dataset, config, tmp_path, capsys):
    out = tmp_path / "models"
    code, err = run(["fit", dataset, "--out", out, "--config", config], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["clean.json", "landing.json"]
    landing = load_model(out / "landing.json")
    assert landing.structure_flights_ == ["ls0000", "ls0001"]
    assert all(fid.startswith("le") for fid in landing.estimation_flights_)
    clean = load_model(out / "clean.json")  # no structure split: estimation serves
    assert clean.structure_flights_ == clean.estimation_flights_
    assert "ax_g[t]" in err and "phase (a)" in err  # progress: selected terms on stderr
    doc = json.loads((out / "landing.json").read_text())
    assert not any("lv" in f for f in doc["training_flights"]["estimation"])


def test_fit_one_regime_to_a_file(dataset, config, tmp_path, capsys):
    out = tmp_path / "landing.json"
    code, err = run(["fit", dataset, "--regime", "landing", "--out", out, "--config", config,
                     "--quiet"], capsys)
    assert code == 0 and err == ""
    m = load_model(out)
    assert m.regime_ == "landing" and len(m.terms_) == 4
    assert {"1", "ax_g[t]", "az_g[t]"} <= set(m.terms_)  # the system's three true terms
    f = make_flights(_system, 1, 200, seed=99)[0]
    truth = 4 + 20 * f.data["ax_g"].to_numpy() - 2 * f.data["az_g"].to_numpy()
    # a flight it never saw, against the noise-free system (the vane noise is 0.01 deg)
    np.testing.assert_allclose(m.simulate(f), truth[m.max_lag_:], atol=0.02)


@pytest.mark.parametrize("extra, message", [
    (["--config", "BADCFG"], "unknown key 'colour'"),
    (["--regime", "takeoff"], "no flights of regime 'takeoff'"),
    ([], "give a folder or --regime"),
])
def test_fit_errors_are_one_line_and_write_nothing(dataset, tmp_path, capsys, extra, message):
    bad = tmp_path / "bad.toml"
    bad.write_text("colour = 1\n")
    extra = [bad if a == "BADCFG" else a for a in extra]
    out = tmp_path / "m.json"
    code, err = run(["fit", dataset, "--out", out, *extra], capsys)
    assert code != 0
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_fit_missing_dataset(tmp_path, capsys):
    code, err = run(["fit", tmp_path / "nope", "--out", tmp_path / "m"], capsys)
    assert code != 0 and "no such dataset directory" in err


def test_model_check_dataset_names_the_missing_input(dataset, config, tmp_path, capsys):
    from aoa_vs.errors import DataError, ModelError
    from aoa_vs.ident import FitConfig, fit_dataset

    table1 = FitConfig.from_toml(config)
    cfg = table1.replace(inputs=("az_g", "ax_g", "gross_weight_lbs"), max_terms=3, scheduling={})
    with pytest.raises(DataError, match=r"ls0000.*gross_weight_lbs"):  # the dataset lacks it
        fit_dataset(dataset, "landing", cfg)
    m = fit_dataset(dataset, "landing", table1)
    m.check_dataset(dataset)  # complete: no error
    m.required_columns_.append("rudder_deg")
    with pytest.raises(ModelError, match=r"le0000.parquet: lacks the model's input column\(s\) "
                                         "rudder_deg"):
        m.check_dataset(dataset)


def test_parallel_pooling_gives_the_same_model_bytes(dataset, config, tmp_path, capsys):
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    for out, jobs in ((one, "1"), (two, "2")):
        code, err = run(["fit", dataset, "--regime", "landing", "--out", out, "--config",
                         config, "--jobs", jobs, "--quiet"], capsys)
        assert code == 0, err
    assert one.read_bytes() == two.read_bytes()


def test_rank_warning_is_one_line_even_when_quiet(dataset, tmp_path, capsys):
    cfg = tmp_path / "fit.toml"
    # every candidate, pooled on ax_g: ax_g[t] x ax_g is a combination of ax_g[t]^2 and ax_g[t]
    cfg.write_text('target = "alpha_vane_deg"\nselection = "all"\ninputs = ["az_g", "ax_g"]\n'
                   'nu = 1\ndegree = 2\n[scheduling]\nax_g = 1\n[derived]\n')
    code, err = run(["fit", dataset, "--regime", "landing", "--out", tmp_path / "m.json",
                     "--config", cfg, "--quiet"], capsys)
    assert code == 0
    lines = err.splitlines()
    assert len(lines) == 1 and "ax_g[t" in lines[0]
    assert all(line.startswith("aoa-vs: warning: landing: pooled regressor matrix has rank")
               for line in lines)


def test_dask_cluster_gives_the_same_model_bytes_as_jobs(dataset, config, tmp_path, capsys,
                                                         dask_cluster):
    local = tmp_path / "local.json"
    code, err = run(["fit", dataset, "--regime", "landing", "--out", local, "--config", config,
                     "--quiet"], capsys)
    assert code == 0, err
    with dask_cluster(2) as cluster:
        out = tmp_path / "dask.json"
        code, err = run(["fit", dataset, "--regime", "landing", "--out", out, "--config",
                         config, "--dask", cluster.scheduler_address, "--quiet"], capsys)
    assert code == 0, err
    assert out.read_bytes() == local.read_bytes()


def test_bad_blas_threads_is_one_line_and_writes_nothing(dataset, config, tmp_path, capsys):
    out = tmp_path / "m.json"
    code, err = run(["fit", dataset, "--regime", "landing", "--out", out, "--config", config,
                     "--blas-threads", "two"], capsys)
    assert code != 0 and "give a positive integer or 'default'" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_blas_threads_option_and_environment(dataset, config, tmp_path, capsys, monkeypatch):
    from aoa_vs.threads import ENV_VAR, requested_threads

    assert requested_threads() == 1  # one thread unless asked
    monkeypatch.setenv(ENV_VAR, "default")
    assert requested_threads() is None
    assert requested_threads("3") == 3
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    for out, threads in ((one, "1"), (two, "2")):
        code, err = run(["fit", dataset, "--regime", "landing", "--out", out, "--config",
                         config, "--blas-threads", threads, "--quiet"], capsys)
        assert code == 0, err
    a, b = (json.loads(p.read_text())["coefficients"]["values"] for p in (one, two))
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
