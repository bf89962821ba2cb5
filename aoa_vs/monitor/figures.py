"""Monitor figures: one flight's residual, tests and alarms; campaign delays and rates."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..flightgen.faults import FAULT_KINDS, SIZE_UNITS, FaultSpec
from .detector import Thresholds
from .evaluate import FIXED_THRESHOLD_DEG, NOFAULT_COLUMN, MonitorRun


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def _kind_panels(scores: pd.DataFrame) -> tuple[Any, np.ndarray, list[str]]:
    """A figure with one panel per fault kind present in ``scores`` (:data:`FAULT_KINDS` order)."""
    kinds = [k for k in FAULT_KINDS if (scores["fault_kind"] == k).any()]
    fig, axes = _plt().subplots(1, max(len(kinds), 1), figsize=(3.2 * max(len(kinds), 1), 3.4))
    return fig, np.atleast_1d(axes), kinds


def flight_figure(
    path: Path,
    title: str,
    trace: pd.DataFrame,
    run: MonitorRun,
    thresholds: Thresholds,
    fault: FaultSpec | None,
) -> Path:
    """AoA signals, the residual with the fixed threshold, the tests against their thresholds,
    the alarms and the injected fault (shaded)."""
    plt = _plt()
    t = trace["time_s"].to_numpy()
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    a0, a1, a2 = ax
    a0.plot(t, trace["alpha_true_deg"], lw=0.8, color="0.4", label="true AoA")
    if NOFAULT_COLUMN in trace:
        a0.plot(t, trace[NOFAULT_COLUMN], lw=0.8, color="tab:green", label="vane, fault-free")
    a0.plot(t, trace["alpha_vane_deg"], lw=0.8, color="tab:red", label="vane (monitored)")
    a0.plot(t, trace["alpha_vs_deg"], lw=0.8, color="tab:blue", label="virtual sensor")
    a0.set_ylabel("AoA [deg]")
    a0.legend(loc="upper right", fontsize=8, ncol=2)
    a1.plot(t, trace["residual_deg"], lw=0.8, color="k", label="residual vane - VS")
    for s in (1, -1):
        a1.axhline(s * FIXED_THRESHOLD_DEG, color="tab:orange", ls="--", lw=1,
                   label="fixed 5.5 deg" if s > 0 else None)
    a1.set_ylabel("residual [deg]")
    a1.legend(loc="upper right", fontsize=8)
    st = run.stats
    a2.plot(st["time_s"], np.maximum(st["mean_up"], st["mean_down"]) / thresholds.h_mean,
            lw=0.8, label="mean CUSUM / h")
    if math.isfinite(thresholds.h_variance):
        a2.plot(st["time_s"], st["variance"] / thresholds.h_variance, lw=0.8,
                label="variance CUSUM / h")
    if math.isfinite(thresholds.h_stuck):
        a2.plot(st["time_s"], st["stuck"] / thresholds.h_stuck, lw=0.8, label="stuck CUSUM / h")
    a2.axhline(1.0, color="r", lw=1, label="threshold")
    a2.set_ylim(0, 2.0)
    a2.set_ylabel("statistic / threshold")
    a2.set_xlabel("time [s]")
    a2.legend(loc="upper right", fontsize=8, ncol=2)
    # false alarms, then each detector's first alarm after the onset (later restarts clutter)
    shown, seen = [], set()
    for ev in run.events:
        if ev.false_alarm or ev.detector not in seen:
            shown.append(ev)
            seen |= set() if ev.false_alarm else {ev.detector}
    for ev in shown:
        color = "tab:orange" if ev.detector == "fixed" else "r"
        for a in ax:
            a.axvline(ev.alarm_time_s, color=color, lw=1.2, ls=":" if ev.false_alarm else "-")
        if ev.detector == "cusum":
            a2.annotate(f"{ev.test}: {ev.fault_class}", (ev.alarm_time_s, 1.6), fontsize=8,
                        rotation=90, va="top", ha="right")
    if fault is not None:
        end = min(fault.end_s, float(t[-1]))
        for a in ax:
            a.axvspan(fault.onset_s, end, color="tab:red", alpha=0.08)
        title += (f" — injected {fault.kind} {fault.size:+.3g} {fault.size_unit} "
                  f"at {fault.onset_s:.1f} s")
    else:
        title += " — fault-free"
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def delay_figure(path: Path, scores: pd.DataFrame) -> Path:
    """Detection delay distribution per fault kind, monitor against the fixed threshold."""
    fig, axes, kinds = _kind_panels(scores)
    for a, k in zip(axes, kinds, strict=False):
        g = scores[scores["fault_kind"] == k]
        d = pd.to_numeric(g["delay_s"], errors="coerce").dropna()
        f = pd.to_numeric(g["fixed_delay_s"], errors="coerce").dropna()
        hi = max([1.0, *(d.tolist()), *(f.tolist())])
        bins = np.logspace(-2, np.log10(hi), 25)
        a.hist(np.maximum(d, 0.01), bins=bins, alpha=0.7, label=f"monitor ({len(d)}/{len(g)})")
        if len(f):
            a.hist(np.maximum(f, 0.01), bins=bins, alpha=0.5, label=f"5.5 deg ({len(f)}/{len(g)})")
        a.set_xscale("log")
        a.set_title(k, fontsize=9)
        a.set_xlabel("delay [s]")
        a.legend(fontsize=7)
    axes[0].set_ylabel("flights")
    return _save(fig, path)


def rate_figure(path: Path, scores: pd.DataFrame, within_s: float = 2.0) -> Path:
    """Share detected (and within ``within_s``) against fault size, per kind."""
    fig, axes, kinds = _kind_panels(scores)
    for a, k in zip(axes, kinds, strict=False):
        g = scores[scores["fault_kind"] == k]
        col = "stuck_offset_true_deg" if k == "stuck" else "fault_size"
        x = pd.to_numeric(g[col], errors="coerce").abs().to_numpy(dtype=float)
        edges = np.quantile(x, np.linspace(0, 1, 7)) if len(x) > 6 else np.array([x.min(), x.max()])
        edges = np.unique(edges)
        mids, rate, fast, fixed = [], [], [], []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            b = g[(x >= lo) & (x <= hi)]
            if b.empty:
                continue
            mids.append(0.5 * (lo + hi))
            rate.append(b["detected"].mean())
            fast.append((b["detected"] & (pd.to_numeric(b["delay_s"]) <= within_s)).mean())
            fixed.append(b["fixed_detected"].mean())
        a.plot(mids, rate, "o-", label="monitor")
        a.plot(mids, fast, "s--", label=f"monitor <= {within_s:g} s")
        a.plot(mids, fixed, "^:", label="fixed 5.5 deg")
        a.set_ylim(-0.05, 1.05)
        unit = SIZE_UNITS[k]
        a.set_xlabel(("|stuck - true AoA|" if k == "stuck" else "|size|") + f" [{unit}]")
        a.set_title(k, fontsize=9)
        a.legend(fontsize=7)
    axes[0].set_ylabel("detected share")
    return _save(fig, path)
