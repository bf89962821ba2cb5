from pathlib import Path

import pytest

import aoa_vs.ident
from aoa_vs.dataset import PAPER_INPUTS
from aoa_vs.errors import ConfigError
from aoa_vs.ident import FitConfig

DEFAULT_TOML = Path(aoa_vs.ident.__file__).parent / "default_fit.toml"


def test_defaults_are_table_1():
    c = FitConfig()
    assert c.target == "alpha_vane_deg" and c.inputs == PAPER_INPUTS
    assert (c.ny, c.nu, c.delay, c.degree, c.alpha, c.beta) == (0, 1, 0, 2, 0.2, 0.8)
    assert c.scheduling == {"ax_g": 1, "tas_kt": 2}


def test_shipped_default_file_documents_and_equals_the_defaults():
    assert FitConfig.from_toml(DEFAULT_TOML) == FitConfig()
    text = DEFAULT_TOML.read_text()
    for key in FitConfig().to_dict():
        assert f"\n{key} = " in text or f"[{key}]" in text, key


def test_per_input_orders_and_replace():
    c = FitConfig(nu={"ax_g": 3}, delay={"az_g": 1})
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
    c = FitConfig(inputs=("az_g", "cl_norm"), scheduling={},
                  derived={"cl_norm": "gross_weight_lbs * az_g / qbar_psf"})
    assert c.columns == ("alpha_vane_deg", "az_g", "gross_weight_lbs", "qbar_psf")
    with pytest.raises(ConfigError, match="derived.cl_norm"):
        FitConfig(derived={"cl_norm": "az_g +* 2"})
    with pytest.raises(ConfigError, match="derived.cl_norm"):
        FitConfig(derived={"cl_norm": "__import__('os')"})
