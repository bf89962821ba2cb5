"""Stream lines (CSV, JSBSim socket output) into sensor samples."""

from __future__ import annotations

import math

import pytest

from aoa_vs.errors import DataError
from aoa_vs.runtime import OnboardSensor
from aoa_vs.runtime.stream import LineParser, run_lines

NEEDED = ("az_g", "qbar_psf")


def test_csv_header_then_samples_in_any_column_order():
    p = LineParser(NEEDED)
    assert p.feed("time_s,qbar_psf,extra_deg,az_g\n") is None and p.has_header
    assert p.feed("0.5, 60.25 ,7,1.0\r\n") == (0.5, [1.0, 60.25])
    assert p.feed("   \n") is None


def test_jsbsim_labels_datagram_and_fixed_width_numbers():
    # as JSBSim 1.3.3 sends them (aoa_vs/runtime/stream.py): Time, captions, 7 digits
    p = LineParser(NEEDED)
    assert p.feed("<LABELS> ,Time,az_g,qbar_psf,vtrue-kts\n") is None
    assert p.feed("        0.02,    1.012345,    104.4664,    104.4\n") == \
        (0.02, [1.012345, 104.4664])


def test_stream_without_header_needs_columns_and_ignores_what_came_before():
    p = LineParser(NEEDED)
    assert p.feed("0.0,1,2") is None and p.lines_before_header == 1
    q = LineParser(NEEDED, columns=["time_s", "az_g", "qbar_psf"])
    assert q.feed("0.0,1,2") == (0.0, [1.0, 2.0])


def test_unreadable_line_is_an_invalid_sample_not_a_crash():
    p = LineParser(NEEDED, columns=["time_s", "az_g", "qbar_psf"])
    t, x = p.feed("0.1,oops,2")
    assert t == 0.1 and all(math.isnan(v) for v in x)
    t, x = p.feed("0.2,1")  # a field short
    assert t == 0.2 and math.isnan(x[0]) and p.bad_lines == 2


def test_header_errors():
    with pytest.raises(DataError, match="lacks the column.s. qbar_psf"):
        LineParser(NEEDED).feed("time_s,az_g")
    with pytest.raises(DataError, match="time_s .or JSBSim's Time. first"):
        LineParser(NEEDED).feed("az_g,qbar_psf,time_s")


def test_run_lines_writes_one_line_per_sample(demo):
    f = demo.flights("validation")[0].data.iloc[:50]
    onboard = OnboardSensor.from_files(demo.models["paper"])
    lines = [",".join(f.columns) + "\n"] + [",".join(map(repr, r)) + "\n"
                                             for r in f.to_numpy().tolist()]
    out: list[str] = []
    n = run_lines(onboard, iter(lines), out.append, LineParser(onboard.columns), max_samples=40)
    assert n == 40 and len(out) == 41
    assert out[0] == ",".join(onboard.output_columns()) + "\n"
    assert out[1].split(",")[3] == "warmup\n" and out[-1].split(",")[3] == "ok\n"
