"""examples/mixed_turbulence.py end to end on tiny landing campaigns (real JSBSim, 10 s flights).

The study's numbers are in examples/results/mixed_turbulence.md; here: the script runs, its
tables have a row per (regime, level) and per candidate, its rules hold on known answers, and
a rerun gives the same bytes.
"""

import importlib.util
import re
from pathlib import Path

import pytest

from aoa_vs.assess.metrics import FlightMetrics
from aoa_vs.errors import ConfigError
from aoa_vs.ident import FitConfig, load_model

REPO = Path(__file__).resolve().parents[2]
SPEC = importlib.util.spec_from_file_location("mixed_turbulence",
                                              REPO / "examples" / "mixed_turbulence.py")
mt = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(mt)
FIT = REPO / "scenarios" / "fit-paper.toml"


def tiny(src: Path, dst: Path) -> None:
    """``src`` with every split cut to 2 flights of 10 s (same seed, conditions, turbulence)."""
    text = re.sub(r"flights = \d+", "flights = 2", src.read_text())
    dst.write_text(re.sub(r"duration_s = [\d.]+", "duration_s = 10.0", text))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mixed")
    sc = tmp / "scenarios"
    sc.mkdir()
    for name in ("landing", "landing-moderate", "landing-severe", "landing-train-moderate",
                 "landing-train-severe"):
        tiny(REPO / "scenarios" / f"{name}.toml", sc / f"{name}.toml")
    kw = dict(scenarios=sc, fit_config=FIT, regimes=("landing",), jobs=1, log=lambda m: None)
    first = mt.run(tmp / "out", results=tmp / "r1", **kw)
    mt.run(tmp / "out", results=tmp / "r2", reuse_data=True, **kw)
    return tmp, first


def test_tables_have_a_row_per_level_and_candidate(study):
    tmp, payload = study
    md = (tmp / "r1" / "mixed_turbulence.md").read_text()
    for level in ("light", "moderate", "severe"):
        assert re.search(rf"^\| landing \| {level} \| 2 \|( [\d.]+ \|){{6}} (yes|no) \|$", md,
                         re.M), level
        rows = [r for r in payload["validation"] if r["turbulence"] == level]
        assert sorted(r["model"] for r in rows) == ["a", "b", "c"]
    for name in mt.candidates(FitConfig.from_toml(FIT)):
        assert f"| landing | {name} |" in md
    assert payload["chosen"]["landing"] in payload["cv"]["landing"]
    # (a) = light only, (b)/(c) = light + both training campaigns; CV held out every one of
    # (b)'s estimation flights once, per level
    assert payload["training_flights"]["landing"] == {"a": (2, 2), "b": (6, 6)}
    cv = payload["cv"]["landing"][mt.RECIPE]
    assert [cv[g]["n_flights"] for g in ("light", "moderate", "severe", "all")] == [2, 2, 2, 6]
    assert len(payload["limits"]) == 9 and len(payload["error_by_alpha"]) == 9
    assert payload["fit_config"] == "scenarios/fit-paper.toml"
    assert len(re.findall(r"^\| \([abc]\) \| landing \| [\d.-]+ \(\d+\) \|", md, re.M)) == 3
    for r in payload["error_by_alpha"]:  # the AoA bands hold every validation sample
        n = sum(b["n_samples"] for b in r["bands"].values())
        assert n == 2 * (10 * 50 + 1 - 15)  # 2 flights of 10 s at 50 Hz, minus 15 lags
    # (a) is the make-paper fit on light-turbulence flights only; (b) adds the training
    # campaigns; neither saw a validation flight
    a, b = (load_model(tmp / "out" / "models" / m / "landing.json") for m in "ab")
    assert len(a.training_flights_) == 4 and not any("train" in i for i in a.training_flights_)
    assert len(b.training_flights_) == 12
    assert sum("-train-severe-" in i for i in b.training_flights_) == 4
    assert not any("validation" in i for i in b.training_flights_)


def test_rerun_gives_the_same_bytes(study):
    tmp, _ = study
    for name in ("mixed_turbulence.md", "mixed_turbulence.json"):
        assert (tmp / "r1" / name).read_bytes() == (tmp / "r2" / name).read_bytes()


def _m(mse: float, pse: float) -> FlightMetrics:
    return FlightMetrics(n_samples=10, mean_abs_error_deg=mse, peak_abs_error_deg=pse,
                         nmse_pct=1.0, rms_error_deg=mse, bias_deg=0.0, error_std_deg=mse,
                         alpha_min_deg=0.0, alpha_max_deg=1.0)


def test_cv_summary_groups_by_level_and_choose_keeps_the_recipe_within_the_margin():
    per = {"landing-estimation-0000": _m(0.1, 0.5),
           "landing-train-moderate-estimation-0000": _m(0.2, 0.9),
           "landing-train-severe-estimation-0001": _m(0.15, 1.4)}
    s = mt.cv_summary(per)
    assert s["light"]["max_peak_abs_error_deg"] == 0.5
    assert s["severe"]["max_mean_abs_error_deg"] == 0.15
    assert s["all"] == {"n_flights": 3, "max_mean_abs_error_deg": 0.2,
                        "max_peak_abs_error_deg": 1.4}

    def cv(pse):
        return {"all": {"max_peak_abs_error_deg": pse, "max_mean_abs_error_deg": 0.1}}
    assert mt.choose({mt.RECIPE: cv(1.40), "x": cv(1.39)}) == mt.RECIPE
    assert mt.choose({mt.RECIPE: cv(1.40), "x": cv(1.20), "y": cv(1.30)}) == "x"
    assert list(mt.fold_of(7)) == [0, 1, 2, 0, 1, 2, 0]


def test_candidates_add_lag0_powers_of_the_lift_regressor():
    recipe = FitConfig.from_toml(FIT)
    # the recommended design already has the square (lags 0..2): only the cube is new
    c = mt.candidates(recipe)
    assert "+ cls_norm^2 (lag 0)" not in c
    cube = c["+ cls_norm^2, cls_norm^3 (lag 0)"]
    assert cube.inputs == (*recipe.inputs, "cls3_norm") and cube.nu_of("cls3_norm") == 0
    assert cube.nu_of("cls2_norm") == recipe.nu_of("cls2_norm")
    # on a recipe without it, the square is added at lag 0
    base = recipe.replace(inputs=tuple(i for i in recipe.inputs if i != "cls2_norm"),
                          derived={k: v for k, v in recipe.derived.items() if k != "cls2_norm"},
                          nu={i: recipe.nu_of(i) for i in recipe.inputs if i != "cls2_norm"})
    c = mt.candidates(base)
    sq = c["+ cls_norm^2 (lag 0)"]
    assert sq.inputs[-1] == "cls2_norm" and sq.nu_of("cls2_norm") == 0
    assert sq.nu_of("cls_norm") == base.nu_of("cls_norm") == 15
    assert sq.derived["cls2_norm"] == f"({base.derived['cls_norm']}) ** 2"
    with pytest.raises(ConfigError, match="cls_norm"):
        mt.candidates(FitConfig.paper_table1())
