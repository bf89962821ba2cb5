"""The report figures draw the data they are given: checked on the returned Figure objects."""

import numpy as np
import pytest

from aoa_vs.assess import figures as fg
from aoa_vs.assess.metrics import binned_abs_error


@pytest.fixture(scope="module")
def flight():
    t = np.arange(1000) / 50.0
    y = 4.0 + 2.0 * np.sin(0.5 * t)
    e = 0.05 * np.sin(3.0 * t)
    e[700] = 0.9  # the peak error, at t = 14 s
    return t, y, y - e, e


def _lines(ax):
    return [(ln.get_xdata(), ln.get_ydata()) for ln in ax.get_lines()]


def test_vs_performance_draws_target_sensor_and_error(flight):
    t, y, vs, e = flight
    fig = fg.vs_performance(t, y, vs, title="f", target_column="alpha_true_deg")
    a, b, c = fig.axes
    # (b) whole flight: the target and the sensor, as given
    (tb, yb), (tv, vb) = _lines(b)
    np.testing.assert_array_equal(yb, y)
    np.testing.assert_array_equal(vb, vs)
    # (c) the error e = y - vs, with its mean and peak in the title
    np.testing.assert_allclose(_lines(c)[0][1], e)
    assert "peak |e| 0.900" in c.get_title()
    assert f"mean |e| {np.mean(np.abs(e)):.3f}" in c.get_title()
    # (a) a 10 s detail around the peak error (t = 14 s): 9..19 s
    ta, _ = _lines(a)[0]
    assert ta[0] == pytest.approx(9.0) and ta[-1] == pytest.approx(19.0)
    assert "t = 14.0 s" in a.get_title()
    assert "true AoA" in b.get_legend().get_texts()[0].get_text()


def test_summary_bars_heights_are_the_metrics():
    table = {"landing": {"estimation": {"max_mean_abs_error_deg": 0.2,
                                        "max_peak_abs_error_deg": 0.8},
                         "validation": {"max_mean_abs_error_deg": 0.3,
                                        "max_peak_abs_error_deg": 1.1}},
             "clean": {"estimation": {"max_mean_abs_error_deg": 0.1,
                                      "max_peak_abs_error_deg": 0.4},
                       "validation": {"max_mean_abs_error_deg": 0.15,
                                      "max_peak_abs_error_deg": 0.5}}}
    fig = fg.summary_bars(table, title="s", paper_pse_deg=1.7, goal_pse_deg=0.9, goal_mse_deg=0.25)
    mse, pse = fig.axes
    # bars in order: estimation (landing, clean), then validation (landing, clean)
    assert [p.get_height() for p in mse.patches] == pytest.approx([0.2, 0.1, 0.3, 0.15])
    assert [p.get_height() for p in pse.patches] == pytest.approx([0.8, 0.4, 1.1, 0.5])
    assert [tk.get_text() for tk in mse.get_xticklabels()] == ["landing", "clean"]
    assert sorted(ln.get_ydata()[0] for ln in pse.get_lines()) == [0.9, 1.7]
    assert [ln.get_ydata()[0] for ln in mse.get_lines()] == [0.25]


def test_estimator_bars_lengths_are_the_metrics():
    vals = {"fp-narx": {"landing": {"max_mean_abs_error_deg": 0.2, "max_peak_abs_error_deg": 0.9}},
            "kinematic": {"landing": {"max_mean_abs_error_deg": 3.0,
                                      "max_peak_abs_error_deg": 5.0}}}
    fig = fg.estimator_bars(vals, {"fp-narx": "FP-NARX", "kinematic": "atan"}, title="e")
    mse, pse = fig.axes
    assert [p.get_width() for p in mse.patches] == pytest.approx([0.2, 3.0])
    assert [p.get_width() for p in pse.patches] == pytest.approx([0.9, 5.0])
    assert [tk.get_text() for tk in mse.get_yticklabels()] == ["FP-NARX", "atan"]


def test_input_histories_one_panel_per_input_with_truth():
    t = np.arange(100) / 50.0
    sig = {"az_g": 1 + 0.1 * np.sin(t), "qbar_psf": 60 + t, "cls_norm": 2 + 0 * t}
    truth = {"az_g": np.ones(100)}
    fig = fg.input_histories(t, sig, title="i", truth=truth)
    assert len(fig.axes) == 3
    # the paper's inputs first, in the paper's order, then the others
    assert [ax.get_ylabel() for ax in fig.axes] == [fg.INPUT_LABELS["az_g"],
                                                    fg.INPUT_LABELS["qbar_psf"], "cls_norm"]
    lines = [_lines(ax) for ax in fig.axes]
    assert [len(x) for x in lines] == [2, 1, 1]
    np.testing.assert_array_equal(lines[0][0][1], sig["az_g"])
    np.testing.assert_array_equal(lines[0][1][1], truth["az_g"])
    np.testing.assert_array_equal(lines[1][0][1], sig["qbar_psf"])


def test_error_vs_plots_the_binned_errors():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 10, 3000)
    e = 0.1 * x * rng.standard_normal(3000)
    fig = fg.error_vs({"landing": (x, e), "clean": (x, 2 * e)}, xlabel="x", title="t",
                      training_range={"landing": (2.0, 8.0)})
    panels = [ax for ax in fig.axes if ax.get_ylabel() == "|error| [deg]"]
    assert [ax.get_title() for ax in panels] == ["landing", "clean"]
    for ax, scale in zip(panels, (1, 2), strict=True):
        b = binned_abs_error(x, scale * e, n_bins=12)
        (_, mx), (_, p95), (_, mean) = _lines(ax)
        np.testing.assert_allclose(mean, b["mean_abs"])
        np.testing.assert_allclose(mx, b["max_abs"])
    # the training range is shaded on the landing panel only
    assert len(panels[0].patches) == 1 and len(panels[1].patches) == 0


def test_error_distribution_is_a_density_per_regime():
    rng = np.random.default_rng(1)
    land = rng.normal(0.1, 0.2, 5000)
    fig = fg.error_distribution({"landing": land, "takeoff": rng.normal(0, 0.4, 2000)}, title="d")
    assert [ax.get_title() for ax in fig.axes] == ["landing: 5000 samples", "takeoff: 2000 samples"]
    for ax in fig.axes:
        area = sum(p.get_height() * p.get_width() for p in ax.patches)
        assert area == pytest.approx(1.0, rel=1e-9)
    assert fig.axes[0].get_legend().get_texts()[0].get_text() == (
        f"Gaussian, mean {land.mean():+.3f}, std {land.std():.3f}")


def test_aoa_history_and_bias_points():
    t = np.arange(50) / 50.0
    fig = fg.aoa_history(t, 3 + t, 3.1 + t, title="a")
    (_, vane), (_, true) = _lines(fig.axes[0])
    np.testing.assert_array_equal(true, 3 + t)
    np.testing.assert_array_equal(vane, 3.1 + t)
    fig = fg.bias_vs_condition({"landing": (np.array([7e4, 8e4]), np.array([0.1, -0.2]))},
                               xlabel="w", title="b")
    (x, b), _zero = _lines(fig.axes[0])
    np.testing.assert_array_equal(x, [7e4, 8e4])
    np.testing.assert_array_equal(b, [0.1, -0.2])
