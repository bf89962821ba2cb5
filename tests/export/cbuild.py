"""Building the exported C with the system compiler and running it like a user would."""

from __future__ import annotations

import io
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from aoa_vs.runtime import OnboardSensor

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler: `cc` is not on the PATH")
WARNINGS = ("-Wall", "-Wextra", "-pedantic", "-Werror")


def build(folder: Path, single: bool = False, defines: tuple[str, ...] = ()) -> Path:
    """Compile every .c of ``folder`` (C99, warnings as errors); the program's path.
    ``defines``: more macros (``-D``), also naming the program."""
    exe = folder / "_".join(["aoa_vs_check", *(["float"] if single else []),
                             *(d.lower() for d in defines)])
    cmd = [CC, "-std=c99", "-O2", *WARNINGS, *(["-DAOA_VS_FLOAT"] if single else []),
           *(f"-D{d}" for d in defines),
           *sorted(str(p) for p in folder.glob("*.c")), "-lm", "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr
    return exe


def flight_csv(data: pd.DataFrame) -> str:
    """A flight as CSV, time_s first, the other columns reversed (any order is allowed), with
    the digits that give the doubles back exactly."""
    cols = ["time_s", *[c for c in reversed(data.columns) if c != "time_s"]]
    return data[cols].to_csv(index=False, float_format="%.17g")


def read_output(text: str) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(text), keep_default_na=False, na_values=["nan"])


def run_check(exe: Path, data: pd.DataFrame, stderr: list[str] | None = None) -> pd.DataFrame:
    r = subprocess.run([str(exe)], input=flight_csv(data), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    if stderr is not None:
        stderr.append(r.stderr)
    return read_output(r.stdout)


def python_output(onboard: OnboardSensor, data: pd.DataFrame) -> pd.DataFrame:
    """What ``aoa-vs stream`` prints for the flight, from the Python runtime."""
    onboard.reset()
    rows = data[list(onboard.columns)].to_numpy().tolist()
    lines = [",".join(onboard.output_columns())]
    lines += [",".join(onboard.output_row(t, onboard.step(x)))
              for t, x in zip(data["time_s"].tolist(), rows, strict=True)]
    return read_output("\n".join(lines) + "\n")
