import re
from pathlib import Path

import pytest

import aoa_vs.ident
from aoa_vs.dataset import PAPER_INPUTS
from aoa_vs.errors import ConfigError
from aoa_vs.fields import FieldError
from aoa_vs.ident import FitConfig

DEFAULT_TOML = Path(aoa_vs.ident.__file__).parent / "default_fit.toml"


def test_the_default_is_the_recommended_design_and_table_1_is_one_name_away():
    from aoa_vs.ident.config import RECOMMENDED_FILE
    from aoa_vs.resources import fit_config_path

    assert FitConfig() == FitConfig.from_toml(fit_config_path("paper"))
    assert fit_config_path("paper").name == RECOMMENDED_FILE
    c = FitConfig()
    assert c.target == "alpha_true_deg" and "cls_norm" in c.inputs
    assert "gross_weight_fms_lbs" in c.derived["cls_norm"]  # the weight the aircraft knows
    t1 = FitConfig.paper_table1()
    assert t1 == FitConfig.from_toml(fit_config_path("paper-table1"))
    assert t1.target == "alpha_vane_deg" and t1.inputs == PAPER_INPUTS
    assert (t1.ny, t1.nu, t1.delay, t1.degree, t1.alpha, t1.beta) == (0, 1, 0, 2, 0.2, 0.8)
    assert (t1.selection, t1.max_terms, t1.derived) == ("sdc", 22, {})
    assert t1.scheduling == {"ax_g": 1, "tas_kt": 2}
    assert FitConfig.paper_table1(max_terms=5).max_terms == 5


def test_shipped_default_file_documents_and_equals_the_defaults():
    assert FitConfig.from_toml(DEFAULT_TOML) == FitConfig()
    text = DEFAULT_TOML.read_text()
    for key in FitConfig().to_dict():
        assert f"\n{key} = " in text or f"[{key}]" in text, key


def test_per_input_orders_and_replace():
    c = FitConfig.paper_table1(nu={"ax_g": 3}, delay={"az_g": 1})
    assert c.nu_of("ax_g") == 3 and c.nu_of("az_g") == 1 and c.delay_of("az_g") == 1
    assert c.replace(scheduling={}).scheduling == {}
    with pytest.raises(ConfigError, match="bogus"):
        c.replace(bogus=1)


@pytest.mark.parametrize("text, message", [
    ("ny = 'one'", r"key 'ny': expected an integer, got 'one'$"),
    ("ny = 11", r"key 'ny': 11 is out of range \(must be <= 10\)$"),
    ("selection = 'magic'", r"key 'selection': 'magic' is not one of sdc, err, all"),
    ("degree = 9", r"key 'degree': 9 is out of range \(must be <= 4\)$"),
    ("colour = 3", r"unknown key 'colour' in the top level \(known: alpha, beta, "),
    ("inputs = ['az_g', 'speed']", r"key 'inputs': column 'speed' has no unit suffix"),
    ("inputs = ['az_g', 'az_g']", r"key 'inputs': 'az_g' is listed twice$"),
    ("inputs = []", r"key 'inputs': expected at least one name, got \[\]$"),
    ("[scheduling]\ntas_kt = 1.5", r"key 'scheduling.tas_kt': expected an integer, got 1.5$"),
    ("[scheduling]\ntas_kt = 7", r"key 'scheduling.tas_kt': 7 is out of range \(must be <= 6"),
    ("[nu]\nrudder_deg = 2", r"key 'nu.rudder_deg': 'rudder_deg' is not one of the inputs$"),
    ("nu = 'two'", r"key 'nu': expected an integer or a table name -> integer, got 'two'$"),
    ("rank_tol = 1.0", r"key 'rank_tol': 1 is out of range \(must be < 1\)$"),
    ("flight_offsets = 'median'\nconstant = false",
     r"key 'flight_offsets': 'median' needs the constant regressor"),
    ("[derived]\ncl_norm = 3", r"key 'derived.cl_norm': expected a string, got 3$"),
    ("[fit]\nny = -1", r"key 'fit.ny': -1 is out of range \(must be >= 0\)$"),
    ("ny = [", r"not valid TOML"),
])
def test_bad_files_name_the_key(tmp_path, text, message):
    p = tmp_path / "fit.toml"
    p.write_text(text + "\n")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(p))}: {message}") as exc:
        FitConfig.from_toml(p)
    assert "\n" not in str(exc.value)


def test_a_model_file_s_configuration_names_its_source():
    d = FitConfig().to_dict()
    assert FitConfig.from_dict(d, "m.json: config") == FitConfig()
    with pytest.raises(ConfigError, match=r"^m.json: config: key 'degree': 0 is out of range"):
        FitConfig.from_dict({**d, "degree": 0}, "m.json: config")


@pytest.mark.parametrize("change, message", [
    ({"ny": 11}, r"^FitConfig: key 'ny': 11 is out of range \(must be <= 10\)$"),
    ({"inputs": "az_g"}, r"^FitConfig: key 'inputs': expected a list of strings, got 'az_g'$"),
    ({"nu": {"az_g": 51}}, r"^FitConfig: key 'nu.az_g': 51 is out of range"),
    ({"alpha": 0, "beta": 0}, r"^FitConfig: key 'alpha': and beta must not both be 0$"),
    ({"target": "cls_norm"}, r"^FitConfig: key 'inputs': must not contain the target"),
])
def test_config_validates_on_construction(change, message):
    with pytest.raises(FieldError, match=message):
        FitConfig(**change)
    c = FitConfig(alpha=1, inputs=["az_g", "q_dps"], nu=2, scheduling={})  # normalised
    assert c.alpha == 1.0 and isinstance(c.alpha, float) and c.inputs == ("az_g", "q_dps")


def test_fit_table_is_accepted(tmp_path):
    p = tmp_path / "fit.toml"
    p.write_text("[fit]\nny = 1\n")
    assert FitConfig.from_toml(p).ny == 1


def test_derived_signals_expand_to_their_columns_and_bad_ones_name_the_key():
    c = FitConfig.paper_table1(inputs=("az_g", "cl_norm"), scheduling={},
                  derived={"cl_norm": "gross_weight_lbs * az_g / qbar_psf"})
    assert c.columns == ("alpha_vane_deg", "az_g", "gross_weight_lbs", "qbar_psf")
    with pytest.raises(ConfigError, match="derived.cl_norm"):
        FitConfig.paper_table1(derived={"cl_norm": "az_g +* 2"})
    with pytest.raises(ConfigError, match="derived.cl_norm"):
        FitConfig.paper_table1(derived={"cl_norm": "__import__('os')"})
