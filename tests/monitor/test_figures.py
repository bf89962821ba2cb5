"""Monitor figures draw the flight, its statistics and alarms, and the campaign's delays and
rates: checked on the Figure objects (captured before saving) and on the decoded PNG."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from aoa_vs.flightgen.faults import FaultSpec
from aoa_vs.monitor import figures as mf
from aoa_vs.monitor.detector import design_thresholds
from aoa_vs.monitor.evaluate import FIXED_THRESHOLD_DEG, calibrate_on_flights, monitor_flight

from .test_evaluate import CFG, _flight, _vs


@pytest.fixture
def captured(monkeypatch):
    """The figures the module saves, kept open for inspection."""
    figs = []
    save = mf._save

    def keep(fig, path):
        figs.append(fig)  # closing it in pyplot leaves the Figure and its artists readable
        return save(fig, path)

    monkeypatch.setattr(mf, "_save", keep)
    return figs


@pytest.fixture(scope="module")
def faulty_run():
    noise = calibrate_on_flights([_flight(s, split="estimation") for s in range(6)], _vs,
                                 source="synthetic")
    spec = FaultSpec("bias", onset_s=50.0, size=6.0)
    f = _flight(30, spec)
    trace, run, score = monitor_flight(f, _vs, noise, CFG)
    return trace, run, design_thresholds(noise, CFG), spec


def _ydata(ax):
    return [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()]


def _vlines(ax):
    """x of the vertical lines (axvline: two equal x in axes coordinates 0..1)."""
    out = []
    for ln in ax.get_lines():
        x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
        if x.size == 2 and x[0] == x[1] and list(y) == [0.0, 1.0]:
            out.append(float(x[0]))
    return out


def test_flight_figure_draws_signals_statistics_and_alarms(faulty_run, captured, tmp_path):
    trace, run, th, spec = faulty_run
    path = mf.flight_figure(tmp_path / "f.png", "f0030", trace, run, th, spec)
    (fig,) = captured
    a0, a1, a2 = fig.axes
    y0 = _ydata(a0)
    for i, col in enumerate(("alpha_true_deg", "alpha_vane_nofault_deg", "alpha_vane_deg",
                             "alpha_vs_deg")):
        np.testing.assert_array_equal(y0[i], trace[col].to_numpy(), err_msg=col)
    y1 = _ydata(a1)
    np.testing.assert_array_equal(y1[0], trace["residual_deg"].to_numpy())
    assert sorted(y[0] for y in y1[1:3]) == [-FIXED_THRESHOLD_DEG, FIXED_THRESHOLD_DEG]
    st = run.stats
    np.testing.assert_allclose(_ydata(a2)[0],
                               np.maximum(st["mean_up"], st["mean_down"]) / th.h_mean)
    # the first monitor alarm after the onset is marked on every panel
    first = next(e for e in run.events if e.detector == "cusum" and not e.false_alarm)
    assert spec.onset_s <= first.alarm_time_s < spec.onset_s + 1.0
    for ax in (a0, a1, a2):
        assert first.alarm_time_s in _vlines(ax)
    # the fault is shaded from its onset to the end of the flight
    (span,) = a0.patches
    x0, x1 = span.get_x(), span.get_x() + span.get_width()
    assert x0 == pytest.approx(50.0) and x1 == pytest.approx(trace["time_s"].iloc[-1])
    assert "injected bias +6 deg at 50.0 s" in fig._suptitle.get_text()
    img = imread(path)
    assert img.shape[:2] == (880, 1100)  # 10 x 8 in at 110 dpi
    assert img[..., :3].std() > 0.05


def test_fault_free_flight_has_no_span_and_says_so(faulty_run, captured, tmp_path):
    trace, run, th, _ = faulty_run
    quiet = type(run)(stats=run.stats, events=[])
    mf.flight_figure(tmp_path / "g.png", "f0030", trace, quiet, th, None)
    (fig,) = captured
    assert all(not ax.patches for ax in fig.axes)
    assert all(_vlines(ax) == [] for ax in fig.axes)
    assert fig._suptitle.get_text().endswith("fault-free")


def _scores():
    rows = []
    # bias: 3 of 4 detected (delays 0.1, 0.2, 0.4 s), the fixed rule 1 of 4
    for i, (det, d, fx) in enumerate([(True, 0.1, None), (True, 0.2, 2.0), (True, 0.4, None),
                                      (False, None, None)]):
        rows.append({"fault_kind": "bias", "detected": det, "delay_s": d,
                     "fixed_detected": fx is not None, "fixed_delay_s": fx,
                     "fault_size": 2.0 + i, "stuck_offset_true_deg": None})
    # drift: 2 of 2 detected, the fixed rule never
    for i, d in enumerate((3.0, 5.0)):
        rows.append({"fault_kind": "drift", "detected": True, "delay_s": d,
                     "fixed_detected": False, "fixed_delay_s": None,
                     "fault_size": 0.5 + i, "stuck_offset_true_deg": None})
    return pd.DataFrame(rows)


def test_delay_figure_one_panel_per_kind_counts_the_detections(captured, tmp_path):
    path = mf.delay_figure(tmp_path / "d.png", _scores())
    (fig,) = captured
    assert [ax.get_title() for ax in fig.axes] == ["bias", "drift"]
    bias, drift = fig.axes
    labels = [t.get_text() for t in bias.get_legend().get_texts()]
    assert labels == ["monitor (3/4)", "5.5 deg (1/4)"]
    assert [t.get_text() for t in drift.get_legend().get_texts()] == ["monitor (2/2)"]
    # the histogram bars hold each detected flight once
    heights = sum(p.get_height() for p in drift.patches)
    assert heights == 2
    img = imread(path)
    assert img.shape[:2] == (374, 704) and img[..., :3].std() > 0.05  # 6.4 x 3.4 in at 110 dpi


def test_rate_figure_plots_the_detected_share(captured, tmp_path):
    mf.rate_figure(tmp_path / "r.png", _scores())
    (fig,) = captured
    bias, drift = fig.axes
    rate, fast, fixed = _ydata(bias)  # one size bin (<= 6 flights per kind)
    assert rate.tolist() == [0.75] and fast.tolist() == [0.75] and fixed.tolist() == [0.25]
    rate, fast, fixed = _ydata(drift)
    # both drifts detected, neither within 2 s
    assert rate.tolist() == [1.0] and fast.tolist() == [0.0] and fixed.tolist() == [0.0]
