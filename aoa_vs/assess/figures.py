"""Design-review figures (matplotlib, Agg backend): analogues of the paper's Figures 2-6 and
the error breakdowns a flight-test engineer asks for.

Each function takes plain arrays / result objects and returns a :class:`matplotlib.figure.Figure`
without touching pyplot's global state, so figures can be built in any process or thread.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..dataset import PAPER_INPUTS  # noqa: E402
from .metrics import binned_abs_error  # noqa: E402

#: Colours shared by every figure so a signal looks the same everywhere.
C_TRUE = "#1f1f1f"
C_VANE = "#9a9a9a"
C_VS = "#d62728"
C_ERR = "#1f77b4"
SPLIT_COLOURS = {"estimation": "#4c72b0", "validation": "#dd8452", "structure": "#55a868"}
REGIME_COLOURS = {"landing": "#4c72b0", "takeoff": "#dd8452", "clean": "#55a868"}

INPUT_LABELS = {
    "az_g": "u1 vertical accel. Az [g]",
    "ax_g": "u2 longitudinal accel. Ax [g]",
    "qbar_psf": "u3 dynamic pressure [psf]",
    "tas_kt": "u4 true airspeed [kt]",
    "elevator_deg": "u5 elevator [deg]",
    "stabilizer_deg": "u6 stabilizer [deg]",
    "theta_deg": "u7 pitch angle [deg]",
}


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    return fig


def _target_label(target_column: str) -> str:
    return "true AoA" if target_column == "alpha_true_deg" else "vane AoA"


def aoa_history(t, alpha_true, alpha_vane, *, title: str) -> Figure:
    """Figure 2 analogue: the AoA of one flight (true and vane)."""
    fig = _figure(10, 3.6)
    ax = fig.add_subplot()
    ax.plot(t, alpha_vane, color=C_VANE, lw=0.8, label="vane (measured)")
    ax.plot(t, alpha_true, color=C_TRUE, lw=0.9, label="true (aerodynamic)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle of attack [deg]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=9)
    ax.set_xlim(t[0], t[-1])
    return fig


def input_histories(
    t,
    signals: Mapping[str, np.ndarray],
    *,
    title: str,
    truth: Mapping[str, np.ndarray] | None = None,
) -> Figure:
    """Figure 3 analogue: the virtual-sensor inputs of one flight, one panel each.

    ``truth`` (optional) holds the noise-free values, drawn thin and dark over the measured ones
    so the sensor errors the virtual sensor sees are visible.
    """
    truth = truth or {}
    names = [n for n in PAPER_INPUTS if n in signals] + [
        n for n in signals if n not in PAPER_INPUTS
    ]
    fig = _figure(10, 1.35 * len(names) + 0.6)
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, signals[name], color=C_ERR, lw=0.7, label="measured")
        if name in truth:
            ax.plot(t, truth[name], color=C_TRUE, lw=0.5, label="true")
        ax.set_ylabel(INPUT_LABELS.get(name, name), fontsize=8, rotation=0, ha="right",
                      va="center")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(t[0], t[-1])
    if truth:
        axes[0].legend(loc="upper right", fontsize=7, ncols=2)
    fig.suptitle(title)
    return fig


def vs_performance(
    t, y, y_vs, *, title: str, target_column: str, detail_s: float = 10.0
) -> Figure:
    """Figures 4/5 analogue: (a) detail around the peak error, (b) whole flight, (c) error."""
    e = y - y_vs
    k = int(np.argmax(np.abs(e)))
    lo = max(t[0], min(t[k] - detail_s / 2, t[-1] - detail_s))
    sel = (t >= lo) & (t <= lo + detail_s)
    tl = _target_label(target_column)
    fig = _figure(10, 8)
    axes = fig.subplots(3, 1)
    a, b, c = axes
    a.plot(t[sel], y[sel], color=C_TRUE, lw=1.2, label=f"actual ({tl})")
    a.plot(t[sel], y_vs[sel], color=C_VS, lw=1.0, ls="--", label="virtual sensor")
    a.set_title(f"(a) detail, {detail_s:g} s around the peak error (t = {t[k]:.1f} s)",
                fontsize=10)
    b.plot(t, y, color=C_TRUE, lw=0.9, label=f"actual ({tl})")
    b.plot(t, y_vs, color=C_VS, lw=0.7, ls="--", label="virtual sensor")
    b.axvspan(t[sel][0], t[sel][-1], color="0.85", zorder=0)
    b.set_title(
        f"(b) complete flight, AoA range {y.min():.1f} to {y.max():.1f} deg "
        f"({y.max() - y.min():.1f} deg)",
        fontsize=10,
    )
    c.plot(t, e, color=C_ERR, lw=0.6)
    c.axhline(0.0, color="0.4", lw=0.6)
    c.set_title(
        f"(c) simulation error e = actual - virtual sensor: mean |e| {np.mean(np.abs(e)):.3f}, "
        f"peak |e| {np.max(np.abs(e)):.3f}, bias {np.mean(e):+.3f} deg",
        fontsize=10,
    )
    for ax in (a, b):
        ax.set_ylabel("AoA [deg]")
        ax.legend(loc="upper right", fontsize=8)
    c.set_ylabel("error [deg]")
    for ax in axes:
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    b.set_xlim(t[0], t[-1])
    c.set_xlim(t[0], t[-1])
    fig.suptitle(title)
    return fig


def summary_bars(
    table: Mapping[str, Mapping[str, Mapping[str, float]]],
    *,
    title: str,
    paper_pse_deg: float | None = None,
    goal_pse_deg: float | None = None,
    goal_mse_deg: float | None = None,
) -> Figure:
    """Figure 6 analogue: bars of max MSE (eq. 21) and max PSE (eq. 22) per regime and split.

    ``table[regime][split]`` holds ``max_mean_abs_error_deg`` and ``max_peak_abs_error_deg``.
    """
    regimes = list(table)
    splits = [s for s in ("structure", "estimation", "validation")
              if any(s in table[r] for r in regimes)]
    groups = [(s, SPLIT_COLOURS.get(s), {r: table[r].get(s, {}) for r in regimes})
              for s in splits]
    return _mse_pse_bars(
        regimes, groups, title=title,
        panel_titles=("(a) max mean |e| (paper's MSE, eq. 21)",
                      "(b) max peak |e| (paper's PSE, eq. 22)"),
        paper_pse_deg=paper_pse_deg, goal_pse_deg=goal_pse_deg, goal_mse_deg=goal_mse_deg,
    )


def _mse_pse_bars(
    regimes: Sequence[str],
    groups: Sequence[tuple[str, str | None, Mapping[str, Mapping[str, float]]]],
    *,
    title: str,
    panel_titles: tuple[str, str],
    paper_pse_deg: float | None = None,
    goal_pse_deg: float | None = None,
    goal_mse_deg: float | None = None,
) -> Figure:
    """Two panels of grouped bars, max MSE and max PSE per regime, one bar per group.

    ``groups`` is ``(label, colour, metrics[regime])``; reference lines for the paper's PSE and
    our goals are drawn where given.
    """
    fig = _figure(10, 4.2)
    axes = fig.subplots(1, 2)
    width = 0.8 / max(1, len(groups))
    x = np.arange(len(regimes))
    keys = ("max_mean_abs_error_deg", "max_peak_abs_error_deg")
    for ax, key, name in zip(axes, keys, panel_titles, strict=True):
        for i, (label, colour, metrics) in enumerate(groups):
            vals = [metrics.get(r, {}).get(key, np.nan) for r in regimes]
            bars = ax.bar(x + (i - (len(groups) - 1) / 2) * width, vals, width,
                          color=colour, label=label)
            ax.bar_label(bars, fmt="%.2f", fontsize=8, padding=2)
        ax.set_xticks(x, regimes)
        ax.set_ylabel("error [deg]")
        ax.set_title(name, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        ax.margins(y=0.2)
    if paper_pse_deg is not None:
        axes[1].axhline(paper_pse_deg, color="k", ls=":", lw=1, label=f"paper {paper_pse_deg} deg")
    if goal_pse_deg is not None:
        axes[1].axhline(goal_pse_deg, color="g", ls="--", lw=1, label=f"goal {goal_pse_deg} deg")
    if goal_mse_deg is not None:
        axes[0].axhline(goal_mse_deg, color="g", ls="--", lw=1, label=f"goal {goal_mse_deg} deg")
    _legend_below(fig, axes)
    fig.suptitle(title)
    return fig


def _legend_below(fig: Figure, axes) -> None:
    """One legend under the panels (never over a bar label), each entry once."""
    entries: dict[str, object] = {}
    for ax in axes:
        for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(name, handle)
    fig.legend(list(entries.values()), list(entries), loc="outside lower center",
               ncols=min(6, len(entries)), fontsize=9)


def estimator_bars(
    values: Mapping[str, Mapping[str, Mapping[str, float]]],
    labels: Mapping[str, str],
    *,
    title: str,
) -> Figure:
    """Validation max MSE and PSE of each estimator (``values[estimator][regime][metric]``)."""
    ests = list(values)
    regimes = sorted({r for v in values.values() for r in v},
                     key=lambda r: list(REGIME_COLOURS).index(r) if r in REGIME_COLOURS else 9)
    fig = _figure(11, 0.55 * len(ests) + 2.2)
    axes = fig.subplots(1, 2, sharey=True)
    h = 0.8 / max(1, len(regimes))
    y = np.arange(len(ests))
    for ax, key, name in (
        (axes[0], "max_mean_abs_error_deg", "max mean |e| (MSE, eq. 21) [deg]"),
        (axes[1], "max_peak_abs_error_deg", "max peak |e| (PSE, eq. 22) [deg]"),
    ):
        for i, r in enumerate(regimes):
            vals = [values[e].get(r, {}).get(key, np.nan) for e in ests]
            bars = ax.barh(y + (i - (len(regimes) - 1) / 2) * h, vals, h,
                           color=REGIME_COLOURS.get(r), label=r)
            ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=2)
        ax.set_xscale("log")
        ax.set_xlabel(name)
        ax.grid(axis="x", alpha=0.3, which="both")
        ax.margins(x=0.25)
    axes[0].set_yticks(y, [labels[e] for e in ests], fontsize=9)
    axes[0].invert_yaxis()
    handles, names = axes[1].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncols=len(regimes), fontsize=9)
    fig.suptitle(title)
    return fig


def error_vs(
    series: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    xlabel: str,
    title: str,
    n_bins: int = 12,
    training_range: Mapping[str, tuple[float, float]] | None = None,
) -> Figure:
    """Binned |e| against a flight variable, one panel per regime (``series[regime] = (x, e)``).

    Shows the mean, 95th percentile and maximum of |e| in each bin, and the sample count;
    ``training_range[regime]`` (low, high) shades the range of ``x`` the model was fitted on.
    """
    regimes = list(series)
    fig = _figure(4.2 * max(1, len(regimes)), 4.2)
    axes = fig.subplots(1, max(1, len(regimes)), squeeze=False)[0]
    for ax, r in zip(axes, regimes, strict=False):
        x, e = series[r]
        b = binned_abs_error(x, e, n_bins=n_bins)
        ax.plot(b["centre"], b["max_abs"], "v-", color=C_VS, ms=4, label="max |e|")
        ax.plot(b["centre"], b["p95_abs"], "s-", color="#ff7f0e", ms=3, label="95th pct |e|")
        ax.plot(b["centre"], b["mean_abs"], "o-", color=C_ERR, ms=3, label="mean |e|")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("|error| [deg]")
        ax.set_title(r)
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
        if training_range and r in training_range:
            ax.axvspan(*training_range[r], color="#2ca02c", alpha=0.12, lw=0,
                       label="training range")
        twin = ax.twinx()
        twin.bar(b["centre"], b["count"], width=np.diff(b["centre"]).mean() * 0.9
                 if len(b["centre"]) > 1 else 1.0, color="0.85", zorder=0)
        twin.set_ylabel("samples per bin", fontsize=8, color="0.5")
        twin.tick_params(labelsize=7, colors="0.5")
        ax.set_zorder(twin.get_zorder() + 1)
        ax.patch.set_visible(False)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncols=3, fontsize=9)
    fig.suptitle(title)
    return fig


def error_distribution(series: Mapping[str, np.ndarray], *, title: str) -> Figure:
    """Histogram of e per regime (log scale) with the Gaussian of the same mean and std."""
    regimes = list(series)
    fig = _figure(4.2 * max(1, len(regimes)), 3.8)
    axes = fig.subplots(1, max(1, len(regimes)), squeeze=False)[0]
    for ax, r in zip(axes, regimes, strict=False):
        e = np.asarray(series[r], float)
        lim = max(1e-6, float(np.max(np.abs(e))))
        edges = np.linspace(-lim, lim, 81)
        ax.hist(e, bins=edges, density=True, color=REGIME_COLOURS.get(r, C_ERR), alpha=0.8)
        mu, sd = float(np.mean(e)), float(np.std(e))
        if sd > 0:
            xs = np.linspace(-lim, lim, 400)
            ax.plot(xs, np.exp(-0.5 * ((xs - mu) / sd) ** 2) / (sd * np.sqrt(2 * np.pi)),
                    color="k", lw=1, label=f"Gaussian, mean {mu:+.3f}, std {sd:.3f}")
        ax.set_yscale("log")
        ax.set_xlabel("simulation error [deg]")
        ax.set_ylabel("probability density [1/deg]")
        ax.set_title(f"{r}: {e.size} samples")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower center")
    fig.suptitle(title)
    return fig


def bias_vs_condition(
    points: Mapping[str, tuple[np.ndarray, np.ndarray]], *, xlabel: str, title: str
) -> Figure:
    """Per-flight bias (mean e) against a drawn flight condition, coloured by regime."""
    fig = _figure(7, 4.2)
    ax = fig.add_subplot()
    for r, (x, b) in points.items():
        ax.plot(x, b, "o", ms=5, color=REGIME_COLOURS.get(r), label=r, alpha=0.85)
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("flight bias, mean error [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def dataset_bars(
    values: Mapping[str, Mapping[str, Mapping[str, float]]],
    *,
    title: str,
    goal_pse_deg: float | None = None,
    goal_mse_deg: float | None = None,
) -> Figure:
    """Validation max MSE and PSE per regime for each data set (``values[label][regime]``)."""
    regimes = list(dict.fromkeys(r for d in values for r in values[d]))
    shades = ["#4c72b0", "#dd8452", "#c44e52", "#8172b2", "#937860"]
    groups = [(d, shades[i % len(shades)], values[d]) for i, d in enumerate(values)]
    return _mse_pse_bars(
        regimes, groups, title=title,
        panel_titles=("(a) max mean |e| (MSE) [deg]", "(b) max peak |e| (PSE) [deg]"),
        goal_pse_deg=goal_pse_deg, goal_mse_deg=goal_mse_deg,
    )


def weight_check(points: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]], *,
                 flag_pct: float, gross_pct: float, title: str) -> Figure:
    """The gross-weight check: estimated against true error of the entered weight (% of the
    weight), per regime; flagged flights filled, the identity and the flag/gross bands."""
    fig = _figure(7, 5)
    ax = fig.add_subplot()
    lim = 1.0
    for r, (true, est, flagged) in points.items():
        c = REGIME_COLOURS.get(r)
        ax.plot(true[flagged], est[flagged], "o", ms=5, color=c, label=f"{r}: flagged")
        ax.plot(true[~flagged], est[~flagged], "o", ms=5, mfc="none", color=c,
                label=f"{r}: not flagged")
        lim = max(lim, float(np.nanmax(np.abs(np.r_[true, est]))) * 1.05)
    ax.plot([-lim, lim], [-lim, lim], color="0.4", lw=0.7)
    for v, ls in ((flag_pct, ":"), (gross_pct, "--")):
        for sgn in (-1, 1):
            ax.axhline(sgn * v, color="0.6", lw=0.7, ls=ls)
            ax.axvline(sgn * v, color="0.6", lw=0.7, ls=ls)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("true error of the entered weight [% of weight]")
    ax.set_ylabel("estimated by the calibration [% of weight]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def save_png(fig: Figure, path) -> None:
    """Save without a timestamp so the same report gives the same bytes."""
    fig.savefig(path, format="png", dpi=100, metadata={"Software": None})


__all__: Sequence[str] = (
    "aoa_history",
    "input_histories",
    "vs_performance",
    "summary_bars",
    "estimator_bars",
    "error_vs",
    "error_distribution",
    "bias_vs_condition",
    "dataset_bars",
    "weight_check",
    "save_png",
)
