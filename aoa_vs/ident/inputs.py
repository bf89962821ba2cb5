"""Input selection (paper section 4.1): rank candidate virtual-sensor inputs by what they add.

Greedy forward selection over signals: each round tries every remaining signal together with
those already ranked, runs the structure determination (and, with validation flights, the whole
fit), and keeps the signal that lowers the simulation NMSE most. A user can thus start from a
longer list of measured signals (``gross_weight_lbs``, ``q_dps``, ...) and see which ones earn
their place.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..dataset import Flight
from .config import FitConfig
from .model import FPNARX


def rank_inputs(
    structure_flights: Sequence[Flight],
    config: FitConfig | None = None,
    candidates: Sequence[str] | None = None,
    *,
    estimation_flights: Sequence[Flight] | None = None,
    validation_flights: Sequence[Flight] | None = None,
    max_inputs: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, object]]:
    """Rank ``candidates`` (default: ``config.inputs``) by forward selection.

    The score of an input set is the mean free-run NMSE (eq. 5, %) of the fitted model on
    ``validation_flights`` when given (phase (a) on the structure flights, phase (b) on the
    estimation flights), else the flight-averaged NMSE of phase (a) on the structure flights.
    Returns one row per ranked input: ``rank``, ``input``, ``nmse_pct``, ``gain_pct`` (the NMSE
    reduction it brought) and the selected ``terms``.
    """
    cfg = config if config is not None else FitConfig()
    pool = list(candidates if candidates is not None else cfg.inputs)
    est = list(estimation_flights or structure_flights)
    chosen: list[str] = []
    rows: list[dict[str, object]] = []
    best_prev = 100.0
    limit = len(pool) if max_inputs is None else min(max_inputs, len(pool))
    while len(chosen) < limit:
        trials = []
        for name in pool:
            if name in chosen:
                continue
            trial = cfg.replace(inputs=(*chosen, name), terms=(),
                                nu={k: v for k, v in cfg.nu.items() if k in (*chosen, name)}
                                if isinstance(cfg.nu, dict) else cfg.nu,
                                delay={k: v for k, v in cfg.delay.items()
                                       if k in (*chosen, name)}
                                if isinstance(cfg.delay, dict) else cfg.delay)
            if validation_flights:
                model = FPNARX(trial).fit(structure_flights, est)
                score = _mean_nmse(model, validation_flights)
            else:
                model = FPNARX(trial.replace(scheduling={})).fit(structure_flights,
                                                                 structure_flights[:1])
                score = float(model.history_[-1]["nmse_pct"]) if model.history_ else 100.0
            trials.append((score, name, model.terms_))
        score, name, terms = min(trials, key=lambda r: (r[0], r[1]))
        chosen.append(name)
        rows.append({"rank": len(chosen), "input": name, "nmse_pct": score,
                     "gain_pct": best_prev - score, "terms": list(terms)})
        if progress is not None:
            progress(f"  input {len(chosen)}: {name:<20s} NMSE {score:9.5f} %  "
                     f"gain {best_prev - score:9.5f} %")
        best_prev = score
    return rows


def _mean_nmse(model: FPNARX, flights: Sequence[Flight]) -> float:
    sims = model.simulate_many(flights)
    vals = []
    for f, sim in zip(flights, sims, strict=True):
        y = f.data[model.target_].to_numpy(dtype=float)[model.max_lag_:]
        vals.append(100.0 * float(np.sum((y - sim) ** 2)) / max(float(y @ y), 1e-300))
    return float(np.mean(vals))
