from pathlib import Path

import pytest

import aoa_vs.ident
from aoa_vs.dataset import PAPER_INPUTS
from aoa_vs.errors import ConfigError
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


@pytest.mark.parametrize("text, key", [
    ("ny = 'one'", "'ny'"),
    ("selection = 'magic'", "'selection'"),
    ("degree = 9", "'degree'"),
    ("colour = 3", "colour"),
    ("inputs = ['az_g', 'speed']", "speed"),
    ("[scheduling]\ntas_kt = 1.5", "scheduling.tas_kt"),
    ("[nu]\nrudder_deg = 2", "'nu'"),
    ("ny = [", "not valid TOML"),
])
def test_bad_files_name_the_key(tmp_path, text, key):
    p = tmp_path / "fit.toml"
    p.write_text(text + "\n")
    with pytest.raises(ConfigError, match=key) as exc:
        FitConfig.from_toml(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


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
