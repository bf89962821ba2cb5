import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from aoa_vs.assess.assessment import assess
from aoa_vs.assess.diagnostics import diagnostics
from aoa_vs.assess.metrics import flight_metrics
from aoa_vs.assess.paper import markdown_table, scenario_files
from aoa_vs.assess.summary import build_summary
from aoa_vs.errors import ConfigError

from .synth import StandInModel, write_dataset


@pytest.fixture(scope="module")
def assessed(tmp_path_factory):
    root = write_dataset(tmp_path_factory.mktemp("p"), regimes=("landing",), noise_g=0.003)
    extra = write_dataset(tmp_path_factory.mktemp("m"), regimes=("landing",),
                          counts={"validation": 2}, noise_g=0.01, seed0=50)
    ids = [f"lstr{i:03d}" for i in range(2)] + [f"lest{i:03d}" for i in range(3)]
    return assess([StandInModel("landing", 0.1, ids)], root, extra_data={"moderate": extra},
                  main_label="light")


def test_diagnostics(assessed):
    d = diagnostics(assessed)["landing"]
    # Noise-free inputs leave exactly the stand-in's offset.
    assert d["noise_free_inputs"]["max_peak_abs_error_deg"] == pytest.approx(0.1, abs=1e-9)
    # The offset is a pure bias: it sits in the lowest band; white noise spreads over the rest.
    bands = d["error_rms_by_band_deg"]
    assert list(bands) == ["0-0.1 Hz", "0.1-0.5 Hz", "0.5-2 Hz", ">2 Hz"]
    total = np.sqrt(sum(v**2 for v in bands.values()))
    rms = np.sqrt(np.mean(np.concatenate(
        [r.error() ** 2 for r in assessed.select(dataset="light", split="validation")])))
    assert total == pytest.approx(rms, rel=1e-6)
    assert bands[">2 Hz"] > bands["0.5-2 Hz"]
    assert -0.2 < d["flight_bias_deg"]["min"] <= d["flight_bias_deg"]["max"] < 0.0
    assert "slope_deg_per_klbs" in d["bias_vs_weight"]
    assert d["worst_flight"]["flight_id"].startswith("lval")
    # The stand-in reads ax_g and az_g: making either noise-free removes part of the error,
    # qbar_psf (not used by its output) changes nothing.
    one = d["one_input_noise_free"]
    vs = assessed.select(dataset="light", split="validation")
    full = max(r.metrics["fp-narx"].peak_abs_error_deg for r in vs)
    assert one["qbar_psf"]["max_peak_abs_error_deg"] == pytest.approx(full)
    assert one["ax_g"]["max_peak_abs_error_deg"] < full


def test_bias_against_fms_weight_error_known_answer(tmp_path):
    """A sensor whose error is 0.2 deg per % of FMS weight error: slope 0.2, r = 1."""
    from aoa_vs.assess.diagnostics import fms_weight_error_pct

    root = write_dataset(tmp_path, regimes=("landing",))
    ids = [f"lstr{i:03d}" for i in range(2)] + [f"lest{i:03d}" for i in range(3)]
    a = assess([StandInModel("landing", 0.0, ids)], root, baselines=False)
    sel = a.select(split="validation")
    assert fms_weight_error_pct(sel) is None  # no FMS column: no such diagnostic
    eps_pct = np.array([-1.5, 0.4, 2.0])[: len(sel)]
    for r, e in zip(sel, eps_pct, strict=True):
        r.flight.data["gross_weight_fms_lbs"] = r.flight.data["gross_weight_lbs"] * (1 + e / 100)
        r.estimates["fp-narx"] = r.target - (0.05 + 0.2 * e)
        r.metrics["fp-narx"] = flight_metrics(r.target, r.estimates["fp-narx"])
    np.testing.assert_allclose(fms_weight_error_pct(sel), eps_pct, atol=1e-9)
    be = diagnostics(a)["landing"]["bias_vs_fms_weight_error"]
    assert be["slope_deg_per_pct"] == pytest.approx(0.2, abs=1e-9)
    assert be["correlation"] == pytest.approx(1.0, abs=1e-9)


def test_markdown_table(assessed):
    s = build_summary(assessed)
    md = markdown_table(s, diagnostics(assessed), {"generate": 1.0, "fit": 2.0, "validate": 3.0},
                        "test host")
    pse = s["regimes"]["landing"]["validation"]["max_peak_abs_error_deg"]
    assert "| landing | validation | 3 | " in md and f"{pse:.3f}" in md
    assert "| moderate | landing | validation | 2 |" in md
    assert "kinematic atan(Nx/Nz)" in md
    assert "ONE input made noise-free" in md
    assert "Run time 0.1 min" in md and "test host" in md


def test_scenario_files(tmp_path):
    (tmp_path / "landing.toml").write_text("")
    (tmp_path / "landing-moderate.toml").write_text("")
    assert scenario_files(tmp_path, ["landing"], "moderate") == [tmp_path / "landing-moderate.toml"]
    with pytest.raises(ConfigError, match="clean.toml"):
        scenario_files(tmp_path, ["landing", "clean"], None)


def test_scenario_files_aircraft(tmp_path):
    """--aircraft NAME: NAME-<regime>[-<level>].toml; rj90 keeps the unprefixed names."""
    from aoa_vs.assess.paper import results_stem, turbulence_levels

    for name in ("landing.toml", "737-landing.toml", "737-clean.toml",
                 "737-landing-moderate.toml", "737-clean-moderate.toml",
                 "737-landing-severe.toml"):
        (tmp_path / name).write_text("")
    regs = ["landing", "clean"]
    assert scenario_files(tmp_path, regs, None, "737") == [tmp_path / "737-landing.toml",
                                                           tmp_path / "737-clean.toml"]
    assert scenario_files(tmp_path, ["landing"], None) == [tmp_path / "landing.toml"]
    assert scenario_files(tmp_path, regs, "moderate", "737")[1] == \
        tmp_path / "737-clean-moderate.toml"
    # A level without any file is skipped (another aircraft only); one with some is kept, so
    # that the missing file is named rather than the level silently dropped.
    assert turbulence_levels(tmp_path, regs, ("moderate", "severe"), "737") == \
        ("moderate", "severe")
    assert turbulence_levels(tmp_path, ["clean"], ("moderate", "severe"), "737") == \
        ("moderate",)
    assert turbulence_levels(tmp_path, regs, ("moderate", "severe")) == ("moderate", "severe")
    with pytest.raises(ConfigError, match="737-clean-severe.toml"):
        scenario_files(tmp_path, regs, "severe", "737")
    assert results_stem("rj90") == "paper" and results_stem("737") == "paper-737"


def test_run_paper_refuses_aircraft_without_scenarios(tmp_path):
    """An aircraft without scenario files: a one-line ConfigError naming the file, nothing run."""
    from aoa_vs.assess.paper import run_paper

    (tmp_path / "737-landing.toml").write_text("")
    logs: list[str] = []
    with pytest.raises(ConfigError) as exc:
        run_paper(tmp_path / "out", scenarios=tmp_path, results=tmp_path / "results",
                  regimes=("landing", "clean"), aircraft="737", log=logs.append)
    msg = str(exc.value)
    assert "\n" not in msg and str(tmp_path / "737-clean.toml") in msg
    assert "737-landing.toml" not in msg
    assert not (tmp_path / "out").exists() and not (tmp_path / "results").exists()
    assert not any(line.startswith("$ aoa-vs") for line in logs)


def test_cli_aircraft_error_is_one_line(tmp_path):
    from click.testing import CliRunner

    from aoa_vs.assess.paper import main

    res = CliRunner().invoke(main, ["--aircraft", "fokker100", "--scenarios", str(tmp_path),
                                    "--out", str(tmp_path / "out"),
                                    "--results", str(tmp_path / "res")])
    assert res.exit_code != 0
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "fokker100-landing.toml" in lines[0], res.output
    assert not (tmp_path / "res").exists()


def test_stock_aircraft_scenarios_load():
    """The shipped fokker100/737 scenario files: right aircraft and regime, paper sizes."""
    from aoa_vs.assess.paper import REGIMES
    from aoa_vs.flightgen.scenario import load_scenario

    root = Path(__file__).parents[2] / "scenarios"
    for aircraft in ("fokker100", "737"):
        for path in scenario_files(root, REGIMES, None, aircraft):
            sc = load_scenario(path)
            assert sc.aircraft == aircraft and sc.regime == path.stem.split("-")[1]
            assert sc.turbulence.level == "light"
            sizes = {k: (v.flights, v.duration_s) for k, v in sc.splits.items()}
            assert sizes == {"structure": (10, 90.0), "estimation": (30, 90.0),
                             "validation": (28, 100.0)}
            assert sc.seed not in (101, 202, 303)


TINY = """
name = "{name}"
aircraft = "fokker100"
regime = "landing"
seed = 5
{splits}
[turbulence]
level = "{level}"
"""
SPLITS = """
[splits.structure]
flights = 2
duration_s = 20.0
[splits.estimation]
flights = 3
duration_s = 20.0
"""
VALIDATION = """
[splits.validation]
flights = 2
duration_s = 20.0
"""


def test_run_paper_end_to_end(tmp_path):
    """The whole driver on a tiny real JSBSim campaign: generate, fit, assess, table."""
    import json

    from aoa_vs.assess.paper import run_paper

    sc = tmp_path / "scenarios"
    sc.mkdir()
    (sc / "landing.toml").write_text(TINY.format(name="landing", splits=SPLITS + VALIDATION,
                                                 level="light"))
    (sc / "landing-moderate.toml").write_text(TINY.format(name="landing-moderate",
                                                          splits=VALIDATION, level="moderate"))
    logs: list[str] = []
    fit_config = Path(__file__).parents[2] / "scenarios" / "fit-paper.toml"
    payload = run_paper(tmp_path / "out", scenarios=sc, results=tmp_path / "results", jobs=1,
                        regimes=("landing",), turbulence=("moderate",), log=logs.append,
                        fit_config=fit_config)
    md = (tmp_path / "results" / "paper.md").read_text()
    on_disk = json.loads((tmp_path / "results" / "paper.json").read_text())
    assert on_disk["regimes"] == payload["regimes"]
    assert "| landing | validation | 2 |" in md and "| moderate | landing | validation | 2 |" in md
    assert set(payload["timing_s"]) == {"generate", "fit", "validate"}
    # The make-paper sensor uses the FMS weight; the study rows sit beside it.
    assert "gross_weight_fms_lbs" in payload["models"]["landing"]["required_columns"]
    assert "| landing | FP-NARX, exact weight instead of FMS weight (study) |" in md
    assert "| landing | paper Table-1 configuration" in md
    assert (tmp_path / "out" / "report" / "report.html").is_file()
    assert any(line.startswith("k=0: fitted and assessed") for line in logs)


def test_seed_rule():
    """REPORTED seeds: scenario seed + 10000 k, k = 1..N; development: + 1000 k; 0: own."""
    from aoa_vs.assess.paper import seed_runs
    from aoa_vs.assess.seeds import DEVELOPMENT_STEP

    runs = seed_runs(Path("o"), 3)
    assert [(r.k, r.offset) for r in runs] == [(1, 10000), (2, 20000), (3, 30000)]
    assert [r.root for r in runs] == [Path("o/seed-k1"), Path("o/seed-k2"), Path("o/seed-k3")]
    assert [r.offset for r in seed_runs(Path("o"), 2, DEVELOPMENT_STEP)] == [1000, 2000]
    own = seed_runs(Path("o"), 0)
    assert len(own) == 1 and own[0].k == 0 and own[0].offset == 0 and own[0].root == Path("o")
    with pytest.raises(ConfigError):
        seed_runs(Path("o"), -1)
    # development k = 10 is REPORTED k = 1; another step is the user's own (unpoliced)
    with pytest.raises(ConfigError, match="--seeds 10 / --seed-step 1000: .*REPORTED seed k = 1"):
        seed_runs(Path("o"), 10, DEVELOPMENT_STEP)
    assert seed_runs(Path("o"), 5, 2000)[-1].offset == 10000


def test_seeded_scenarios_move_only_the_seed(tmp_path):
    from aoa_vs.assess.paper import seeded
    from aoa_vs.flightgen.scenario import load_scenario

    path = Path(__file__).parents[2] / "scenarios" / "landing.toml"
    own = load_scenario(path)
    (moved,) = seeded([path], 20000)
    assert moved.seed == own.seed + 20000 == 20101
    assert moved.name == own.name and moved.splits == own.splits
    assert moved.conditions == own.conditions and moved.digest != own.digest
    assert moved == replace(own, seed=20101)  # what the loaded scenario moved gave before


def _row(regime, mse, pse, estimator="fp-narx", dataset="light", split="validation"):
    return {"dataset": dataset, "regime": regime, "split": split, "estimator": estimator,
            "label": estimator.upper(), "n_flights": 28, "max_mean_abs_error_deg": mse,
            "max_peak_abs_error_deg": pse}


def test_aggregate_median_and_worst_by_hand():
    from aoa_vs.assess.paper import aggregate

    runs = [{"k": 1, "rows": [_row("landing", 0.30, 0.90), _row("clean", 0.10, 0.20)]},
            {"k": 2, "rows": [_row("landing", 0.50, 0.80), _row("clean", 0.12, 0.30)]},
            {"k": 3, "rows": [_row("landing", 0.40, 1.20), _row("clean", 0.08, 0.25)]},
            {"k": 4, "rows": [_row("landing", 0.20, 1.00)]}]
    agg = {e["regime"]: e for e in aggregate(runs)}
    land = agg["landing"]
    assert land["n_seeds"] == 4
    # median of (0.30, 0.50, 0.40, 0.20) = (0.30 + 0.40) / 2; worst 0.50 in seed 2
    assert land["max_mean_abs_error_deg"] == {"median": pytest.approx(0.35), "worst": 0.50,
                                              "worst_k": 2}
    assert land["max_peak_abs_error_deg"] == {"median": pytest.approx(0.95), "worst": 1.20,
                                              "worst_k": 3}
    clean = agg["clean"]
    assert clean["n_seeds"] == 3
    assert clean["max_mean_abs_error_deg"]["median"] == pytest.approx(0.10)
    assert clean["max_peak_abs_error_deg"] == {"median": pytest.approx(0.25), "worst": 0.30,
                                               "worst_k": 2}


def test_run_paper_over_two_seeds(tmp_path):
    """--seeds 2 on a tiny real campaign: each seed its own campaign, fit and report; the
    table gives median and worst, paper.json every seed's rows and the seeds flown."""
    import json

    from aoa_vs.assess.paper import run_paper
    from aoa_vs.assess.seeds import DEVELOPMENT_STEP
    from aoa_vs.dataset import read_meta

    sc = tmp_path / "scenarios"
    sc.mkdir()
    (sc / "landing.toml").write_text(TINY.format(name="landing", splits=SPLITS + VALIDATION,
                                                 level="light"))
    logs: list[str] = []
    payload = run_paper(tmp_path / "out", scenarios=sc, results=tmp_path / "results", jobs=2,
                        regimes=("landing",), turbulence=(), log=logs.append, seeds=2,
                        seed_step=DEVELOPMENT_STEP,
                        fit_config=Path(__file__).parents[2] / "scenarios" / "fit-paper.toml")
    on_disk = json.loads((tmp_path / "results" / "paper.json").read_text())
    md = (tmp_path / "results" / "paper.md").read_text()
    assert on_disk["seeds"]["k"] == [1, 2] and on_disk["seeds"]["step"] == 1000
    assert on_disk["seeds"]["light"] == {"landing": [1005, 2005]}
    assert not on_disk["seeds"]["reported"]
    assert [r["seeds"] for r in on_disk["runs"]] == [{"landing": 1005}, {"landing": 2005}]
    for k, seed in ((1, 1005), (2, 2005)):
        files = sorted((tmp_path / "out" / f"seed-k{k}" / "data" / "light").rglob("*.parquet"))
        assert read_meta([f for f in files if "split=" in str(f)][0]).seed == seed
        assert (tmp_path / "out" / f"seed-k{k}" / "report" / "report.html").is_file()
    vals = [next(x for x in r["rows"] if x["split"] == "validation"
                 and x["estimator"] == "fp-narx")["max_peak_abs_error_deg"]
            for r in on_disk["runs"]]
    agg = next(e for e in on_disk["aggregate"] if e["split"] == "validation"
               and e["estimator"] == "fp-narx" and e["dataset"] == "light")
    assert agg["max_peak_abs_error_deg"]["worst"] == max(vals)
    assert agg["max_peak_abs_error_deg"]["median"] == pytest.approx(np.median(vals))
    assert "2 seeds" in md and "development seeds" in md and "k=1" in md and "k=2" in md
    assert f"{max(vals):.3f} (k={int(np.argmax(vals)) + 1})" in md
    assert payload["timing_s"]["per_seed"] > 0
    assert sum(line.startswith("k=") and "generated" in line for line in logs) == 2
    # The goals table: the uncalibrated sensor's worst seed against the paper's bar; the
    # calibrated row is there whether or not validate scored one (20 s flights end inside the
    # 30 s calibration window of fit-paper.toml).
    goals = {g["estimator"]: g for g in on_disk["goals"] if g["regime"] == "landing"}
    assert set(goals) == {"fp-narx", "fp-narx-cal", "table1"}
    unc = goals["fp-narx"]
    assert unc["max_peak_abs_error_deg"] == agg["max_peak_abs_error_deg"]
    assert unc["met"] == (max(vals) <= 1.1)
    assert "| landing | uncalibrated (fp-narx) |" in md
    assert "| landing | in-flight calibrated (fp-narx-cal) |" in md
    assert goals["table1"]["available"]


def test_goal_table_median_worst_and_not_available():
    """Goals over seeds by hand: the uncalibrated sensor against the paper's PSE bar, the
    calibrated one (when validate reports it) against PSE 0.5 and MSE 0.10, Table 1 shown
    without a goal; a missing estimator is 'not available', never a number."""
    from aoa_vs.assess.paper import aggregate, goal_markdown, goal_table

    cal = "fp-narx-cal"
    runs = [{"k": 1, "rows": [_row("landing", 0.30, 0.90), _row("landing", 0.06, 0.40, cal),
                              _row("landing", 1.5, 4.0, "table1"), _row("clean", 0.10, 0.20)]},
            {"k": 2, "rows": [_row("landing", 0.50, 1.15), _row("landing", 0.09, 0.52, cal),
                              _row("landing", 1.4, 4.4, "table1"), _row("clean", 0.12, 0.30),
                              _row("landing", 9.0, 9.0, dataset="moderate")]},
            {"k": 3, "rows": [_row("landing", 0.40, 1.00), _row("landing", 0.08, 0.45, cal),
                              _row("landing", 1.6, 4.2, "table1"), _row("clean", 0.08, 0.25)]}]
    rows = goal_table(aggregate(runs), "light", ["landing", "clean"])
    by = {(r["regime"], r["estimator"]): r for r in rows}
    unc = by["landing", "fp-narx"]
    assert unc["max_peak_abs_error_deg"] == {"median": 1.00, "worst": 1.15, "worst_k": 2}
    assert unc["max_mean_abs_error_deg"]["median"] == pytest.approx(0.40)
    assert unc["met"] is False  # worst seed 1.15 > 1.1 (the moderate row is not counted)
    cal = by["landing", "fp-narx-cal"]
    assert cal["max_peak_abs_error_deg"]["worst"] == 0.52 and cal["met"] is False
    assert cal["max_mean_abs_error_deg"] == {"median": 0.08, "worst": 0.09, "worst_k": 2}
    assert "met" not in by["landing", "table1"] and by["landing", "table1"]["available"]
    assert by["clean", "fp-narx"]["met"] is True
    assert not by["clean", "fp-narx-cal"]["available"]
    md = "\n".join(goal_markdown(rows))
    assert "| clean | in-flight calibrated (fp-narx-cal) | not available |" in md
    assert "| landing | uncalibrated (fp-narx) | 0.400 | 0.500 (k=2) | 1.000 | 1.150 (k=2) | " \
           "PSE <= 1.1 | no |" in md
    assert "MSE <= 0.1 and PSE <= 0.5 | no |" in md


def test_paper_replaces_a_kept_campaign_of_another_aircraft_version(tmp_path, monkeypatch):
    """Kept campaigns (--reuse-data, and the resume of --regenerate) of an edited aircraft
    description are flown again, neither reused nor refused."""
    from aoa_vs.assess.paper import generate_seeds, seed_runs
    from aoa_vs.dataset import list_flight_files, read_meta
    from aoa_vs.flightgen.airframe import load_airframe
    from aoa_vs.resources import AIRCRAFT_PATH_ENV
    from tests.flightgen.scenarios import copy_rj90, write_scenario

    desc = copy_rj90(tmp_path / "aircraft")
    monkeypatch.setenv(AIRCRAFT_PATH_ENV, str(desc.parent))
    campaigns = {"light": [write_scenario(tmp_path, structure=1, estimation=0, duration=3.0)]}
    runs = seed_runs(tmp_path / "out", 0)

    def generate(reuse: bool) -> str:
        logs: list[str] = []
        generate_seeds(runs, campaigns, 1, reuse, logs.append)
        (path,) = list_flight_files(runs[0].root / "data" / "light")
        assert read_meta(path).extra["aircraft_sha256"] == load_airframe(desc).sha256
        return logs[-1]

    assert "generated light" in generate(reuse=True)
    assert "reusing" in generate(reuse=True)
    for reuse, bank in ((True, "45.0"), (False, "50.0")):
        text = desc.read_text()
        desc.write_text(re.sub(r"(max_kcas = 210\.0, max_bank_deg = )[\d.]+", rf"\g<1>{bank}",
                               text))
        assert desc.read_text() != text
        last = generate(reuse)
        assert "generated light" in last and ": 1 flight(s)" in last
