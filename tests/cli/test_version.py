"""``aoa-vs --version`` prints the installed package's version."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import version

import aoa_vs
from aoa_vs.cli import main


def test_version_is_the_installed_distributions():
    # the distribution's metadata (pyproject.toml at install time), not the CLI's own constant
    expected = version("aoa-vs")
    assert aoa_vs.__version__ == expected
    proc = subprocess.run([sys.executable, "-m", "aoa_vs", "--version"], capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 0 and proc.stderr == ""
    assert proc.stdout == f"aoa-vs, version {expected}\n"


def test_version_stops_before_any_command(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["--version", "generate", "no-such-scenario.toml", "--out", "nowhere"])
    captured = capsys.readouterr()
    assert captured.out == f"aoa-vs, version {version('aoa-vs')}\n" and captured.err == ""
    assert list(tmp_path.iterdir()) == []  # the command after it never ran
