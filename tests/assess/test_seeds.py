import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from aoa_vs.assess.seeds import (
    DEVELOPMENT_STEP,
    REPORTED_STEP,
    development_ks,
    development_offset,
    parse_ks,
    reported_offset,
    seeded_toml,
    step_offset,
)
from aoa_vs.errors import ConfigError

REPO = Path(__file__).parents[2]


def test_steps_and_reported_offsets():
    assert (REPORTED_STEP, DEVELOPMENT_STEP) == (10000, 1000)
    assert [reported_offset(k) for k in (1, 2, 5)] == [10000, 20000, 50000]
    with pytest.raises(ConfigError, match="REPORTED k start at 1"):
        reported_offset(0)


def test_development_offsets_refuse_the_reported_seeds():
    assert [development_offset(k) for k in (0, 1, 9, 11, 19)] == [0, 1000, 9000, 11000, 19000]
    # seed + 1000 * 10 = seed + 10000 * 1: development k = 10 is REPORTED k = 1
    for k, reported in ((10, 1), (20, 2), (30, 3)):
        with pytest.raises(ConfigError, match=f"k = {k} is the REPORTED seed k = {reported} "):
            development_offset(k)
    with pytest.raises(ConfigError, match="development k start at 0"):
        development_offset(-1)


def test_step_offset_polices_only_the_policy_steps():
    assert step_offset(REPORTED_STEP, 2) == 20000
    assert step_offset(DEVELOPMENT_STEP, 3) == 3000
    with pytest.raises(ConfigError, match="REPORTED seed k = 1"):
        step_offset(DEVELOPMENT_STEP, 10)
    with pytest.raises(ConfigError):
        step_offset(REPORTED_STEP, 0)
    assert step_offset(2000, 5) == 10000  # another step: the user's own experiment


@pytest.mark.parametrize(("text", "ks"), [
    ("4,5,6", [4, 5, 6]), ("4-7", [4, 5, 6, 7]), ("0, 2-3,9", [0, 2, 3, 9]), ("1,", [1]),
    ("5-5", [5]), ("3,1", [3, 1]),
])
def test_parse_ks(text, ks):
    assert parse_ks(text, "--k") == ks


@pytest.mark.parametrize("text", ["", ",", "a", "1.5", "-1", "7-4", "1-", "1,x"])
def test_parse_ks_refuses_naming_the_option(text):
    with pytest.raises(ConfigError, match=r"^--seeds "):
        parse_ks(text, "--seeds")


def test_development_ks():
    assert development_ks("0,9,11", "--k") == [0, 9, 11]
    with pytest.raises(ConfigError, match=r"^--k '8-12': development seed k = 10 is the "
                                          r"REPORTED seed k = 1"):
        development_ks("8-12", "--k")


TEXT = '''name = "x"
seed = 101  # the file's own

[conditions]
seed = 5
'''


def test_seeded_toml_moves_the_top_level_seed_only():
    moved = seeded_toml(TEXT, 20000, "x.toml")
    assert moved == TEXT.replace("seed = 101", "seed = 20101")
    assert tomllib.loads(moved)["conditions"]["seed"] == 5
    assert seeded_toml(TEXT, 0, "x.toml") is TEXT


def test_seeded_toml_equals_the_parsed_scenario_moved():
    """What bench_realism did (the parsed mapping's seed + offset) on a shipped scenario."""
    text = (REPO / "scenarios" / "landing.toml").read_text(encoding="utf-8")
    want = tomllib.loads(text)
    want["seed"] += 3000
    assert tomllib.loads(seeded_toml(text, 3000, "landing.toml")) == want


@pytest.mark.parametrize("text", [
    'name = "x"\n[conditions]\nseed = 5\n',  # no top-level seed
    'seed = "101"\n',  # not an integer
    'description = """\nseed = 1\n"""\nseed = 101\n',  # the first match is inside a string
    'seed = 101\nname = \n',  # not TOML
])
def test_seeded_toml_refuses_what_it_cannot_move(text):
    with pytest.raises(ConfigError, match=r"^bad\.toml: "):
        seeded_toml(text, 1000, "bad.toml")


def test_a_bench_refuses_a_reported_development_k_before_any_work(tmp_path):
    """``bench/bench_realism_aero.py --seeds 1,10``: a usage error naming the option, exit 2,
    no traceback, nothing created under --out."""
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, str(REPO / "bench" / "bench_realism_aero.py"),
                          "--seeds", "1,10", "--out", str(out)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert "--seeds '1,10': development seed k = 10 is the REPORTED seed k = 1" in run.stderr
    assert "Traceback" not in run.stderr and len(run.stderr.splitlines()) <= 3
    assert not out.exists()
