"""The FP-NARX virtual sensor: a scikit-learn style estimator and its versioned JSON file.

``FPNARX(cfg).fit(structure_flights, estimation_flights)`` runs phase (a) (structure by
ERR/SDC over the structure flights, :mod:`.frols`) and phase (b) (functional pooling over the
estimation flights, :mod:`.pooling`). ``simulate`` runs the model free (eqs. 4, 13), ``predict``
one step ahead. All numerics run on scaled signals: regressor signals divided by their RMS
(no offset, so a sparse structure stays sparse), scheduling signals standardised (their
polynomial basis does not care); both scalings are part of the model.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import platform
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..dataset import Flight, FlightMeta, flight_table, unit_of
from ..errors import ConfigError, DataError, ModelError, SimulationDivergedError
from ..fileio import write_text_atomic
from ..threads import blas_threads as limit_blas
from ..threads import flight_map, requested_threads
from .blocks import BlockSpec, candidate_block, estimation_block, pooled_block, scaled_signals
from .candidates import (
    Lagged,
    Monomial,
    Scaling,
    fit_scaling,
    lagged_matrix,
    lagged_signals,
    max_lag,
    monomial_matrix,
    monomial_of,
    monomials,
    parse_term,
    signal_arrays,
    term_name,
)
from .config import FitConfig, expand_derived
from .flights import (
    ArrayFlight,
    FlightLike,
    FlightSignals,
    as_flights,
    as_item,
    digest,
    load_signals,
)
from .frols import select_terms
from .grouped import select_blocks
from .pooling import (
    basis_matrix,
    basis_names,
    choose_orders,
    flight_offsets,
    order_columns,
    pooled_fit,
    within_flight,
)
from .simulate import CandidateSimulator, pooled_coefficient_series, recurse, split_terms

MODEL_SCHEMA = "aoa-vs/fp-narx"
MODEL_SCHEMA_VERSION = 1

#: Simulation counts as diverged beyond this many times the largest scaled training target.
DIVERGENCE_FACTOR = 10.0

Progress = Callable[[str], None] | None


class FPNARX:
    """Functionally pooled polynomial NARX model (paper eqs. 1, 6-20).

    Parameters
    ----------
    config : FitConfig, optional
        The design; default ``FitConfig()``, the project's recommended design
        (``FitConfig.paper_table1()`` is the paper's Table 1).

    Attributes
    ----------
    terms_ : list of str
        Regressor monomials, e.g. ``"az_g[t-1]*tas_kt[t]"`` (``"1"`` the constant).
    coef_ : numpy.ndarray, shape (n_terms, n_basis)
        Pooled coefficients ``a_i`` (eq. 12), scaled units.
    basis_ : list of str
        Names of the scheduling basis ``ell`` (eq. 10).
    sigma2_ : dict of str to float
        Flight id -> residual variance of that estimation flight (eq. 14), target unit^2
        (within the flight, its own offset removed, when ``flight_offsets = "median"``).
    flight_offsets_ : dict of str to float
        Flight id -> that estimation flight's own offset minus the model's constant, target
        units (``flight_offsets = "median"``; empty otherwise).
    history_ : list of dict
        Selection history rows (term, ERR, delta NMSE, criterion, cumulative, NMSE).
    calibration_ : dict
        The in-flight calibration entry (:mod:`aoa_vs.calibration`) the fit learned
        when the configuration has a ``calibration`` table; ``{}`` otherwise.
    required_columns_, regime_, target_, max_lag_, sample_rate_hz_, training_flights_
        What :class:`aoa_vs.estimator.VirtualSensor` promises.
    """

    def __init__(self, config: FitConfig | None = None):
        self.config = config if config is not None else FitConfig()
        self.calibration_: dict[str, Any] = {}

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        structure_flights: Sequence[FlightLike | str | Path],
        estimation_flights: Sequence[FlightLike | str | Path] | None = None,
        progress: Progress = None,
        executor: Any = None,
        blas_threads: int | str | None = None,
        tick: Callable[[], None] | None = None,
        workers: int | None = None,
    ) -> FPNARX:
        """Phase (a) on ``structure_flights``, phase (b) on ``estimation_flights``.

        Either list may be empty/None, in which case the other serves for both phases.
        Flights may be Flight objects, DataFrames or flight-file paths (read for the columns
        the configuration needs, into arrays). Estimation flights given as paths are read,
        reduced to their pooling block (:func:`estimation_block`) and dropped, optionally on
        ``executor`` (any object with a ``concurrent.futures``-style ``map``, e.g. a process
        pool or ``distributed.Client.get_executor()``), so they are reduced where they are.
        ``blas_threads``: BLAS threads of the numeric kernels (default 1, or
        ``$AOA_VS_BLAS_THREADS``; ``"default"`` leaves the library's own; see
        :mod:`aoa_vs.threads`). ``workers``: threads of this process that read and reduce
        the flights (default the cores available, :func:`aoa_vs.threads.flight_map`, or 1
        with an ``executor``, which reduces the estimation flights); the result does not
        depend on it. ``progress`` receives stage messages; ``tick`` is called once when
        the structure is chosen and once per estimation flight reduced.
        """
        threads = requested_threads(blas_threads)
        if workers is None and executor is not None:
            workers = 1  # the executor's processes are the parallelism (and fork no threads)
        with limit_blas(threads), flight_map(workers) as fmap:
            return self._fit(structure_flights, estimation_flights, progress, executor, threads,
                             tick or (lambda: None), fmap)

    def _fit(self, structure_flights, estimation_flights, progress, executor, threads, tick,
             fmap):
        cfg = self.config
        signals = lagged_signals(cfg)
        lag = max_lag(signals)
        struct = list(fmap(lambda f, i: load_signals(f, cfg, lag, i),
                           structure_flights or estimation_flights or [], itertools.count()))
        est_items = [as_item(f, i) for i, f in
                     enumerate(estimation_flights or structure_flights or [])]
        if not struct:
            raise DataError("fit: no flights given")
        est_items = _check_all(struct, est_items, cfg, lag, keep=executor is None, fmap=fmap)
        say = progress or (lambda _msg: None)

        series = {f.flight_id: f.arrays for f in struct}
        # scaling (conditioning only) from the structure flights, so that the estimation
        # flights are touched by one per-flight function only: they can be read and reduced
        # where they are (``executor``), and memory does not grow with their number
        reg_cols = [cfg.target, *cfg.inputs]
        scaling = fit_scaling(list(series.values()), reg_cols)
        sched_scaling = fit_scaling(list(series.values()), list(cfg.scheduling), center=True)
        scaled = _OnDemand(lambda fid: scaled_signals(series[fid], reg_cols, scaling))

        self.config_ = cfg
        self.signals_ = signals
        self.max_lag_ = lag
        self.scaling_ = scaling
        self.sched_scaling_ = sched_scaling
        self.target_ = cfg.target
        ymax = max(float(np.abs(scaling.apply(cfg.target, a[cfg.target])).max())
                   for a in series.values())
        self.bound_ = DIVERGENCE_FACTOR * max(ymax, 1.0)
        self.structure_flights_ = [f.flight_id for f in struct]

        say(f"phase (a): structure from {len(struct)} flight(s), selection={cfg.selection}")
        terms, history = self._select_structure(struct, scaled, say, fmap)
        self.monos_ = terms
        self.terms_ = [term_name(m, signals) for m in terms]
        self.history_ = history
        say(f"phase (b): pooling {len(self.terms_)} term(s) over {len(est_items)} flight(s), "
            f"scheduling {cfg.scheduling or 'none'}")
        spec = BlockSpec(cfg, tuple(signals), tuple(terms), scaling, sched_scaling, threads)
        mapper = executor.map if executor is not None else fmap
        tick()
        results = []
        for r in mapper(functools.partial(estimation_block, spec=spec), est_items):
            results.append(r)
            tick()

        metas = [f.meta for f in struct] + [r.meta for r in results]
        regimes = sorted({m.regime for m in metas})
        rates = sorted({float(m.sample_rate_hz) for m in metas})
        if len(rates) > 1:
            raise DataError(f"fit: flights have different sample rates {rates} Hz; "
                            "resample them to one rate first")
        if not rates[0] > 0:
            raise DataError("fit: unknown sample rate (give Flights, or frames with time_s)")
        self.regime_ = regimes[0] if len(regimes) == 1 else "+".join(regimes)
        self.sample_rate_hz_ = rates[0]
        self.estimation_flights_ = [r.meta.flight_id for r in results]
        self.training_flights_ = list(dict.fromkeys(self.structure_flights_
                                                    + self.estimation_flights_))
        digests = [digest(fid, series[fid], cfg.signal_names) for fid in series]
        h = hashlib.sha256("".join(digests + [r.digest for r in results]).encode())
        self.fingerprint_ = "sha256:" + h.hexdigest()
        self.bound_ = DIVERGENCE_FACTOR * max(ymax, *(r.ymax for r in results), 1.0)
        self._pool([r.block for r in results], [r.n_rows for r in results], say)
        self._finish()
        return self

    def _select_structure(self, struct: list[FlightSignals], scaled: dict,
                          say: Callable[[str], None], fmap: Callable[..., Any] = map
                          ) -> tuple[list[Monomial], list[dict[str, Any]]]:
        cfg, signals, lag = self.config_, self.signals_, self.max_lag_
        if cfg.terms:
            return _fixed_terms(cfg, signals), []
        monos = monomials(len(signals), cfg.degree, constant=True)
        allowed = np.ones(len(monos), bool)
        allowed[0] = cfg.constant
        if cfg.selection == "all":
            return [m for m, ok in zip(monos, allowed, strict=True) if ok], []
        names = [term_name(m, signals) for m in monos]
        if cfg.selection in ("fp-sdc", "fp-err"):
            return self._select_pooled(struct, monos, names, allowed, say, fmap)
        split = split_terms(monos, signals, cfg.target)
        need_sim = split.ymonos and (cfg.selection == "sdc" or cfg.stop in ("aic", "bic"))
        blocks, n_rows, kept = [], [], []

        def reduce(f: FlightSignals) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
            s = scaled[f.flight_id]
            return (*candidate_block(s, cfg.target, signals, monos, lag), s)

        for p, block, s in fmap(reduce, struct):
            y = s[cfg.target][lag:]
            blocks.append(block)
            n_rows.append(len(y))
            if need_sim:
                kept.append((p, y, s[cfg.target][lag - split.ny: lag]))
        nmse_fn = CandidateSimulator(kept, monos, split, self.bound_) if need_sim else None
        sel = select_terms(
            blocks, names, n_rows=n_rows,
            criterion="sdc" if cfg.selection == "sdc" else "err",
            alpha=cfg.alpha, beta=cfg.beta, max_terms=cfg.max_terms, stop=cfg.stop,
            threshold=cfg.threshold, forced=[0] if cfg.constant else [], allowed=allowed,
            simulate_nmse=nmse_fn, feedback=np.array([bool(y) for y in split.ymono]),
            pooled_parameters=cfg.sdc_parameters == "pooled",
            progress=say,
        )
        return [monos[i] for i in sel.terms], [s.to_dict() for s in sel.history]

    def _select_pooled(self, struct: list[FlightSignals], monos: list[Monomial],
                       names: list[str], allowed: np.ndarray, say: Callable[[str], None],
                       fmap: Callable[..., Any] = map
                       ) -> tuple[list[Monomial], list[dict[str, Any]]]:
        """FP-aware selection (:mod:`.grouped`): candidates scored with their pooled blocks."""
        cfg = self.config_
        spec = BlockSpec(cfg, tuple(self.signals_), tuple(monos), self.scaling_,
                         self.sched_scaling_)
        blocks = list(fmap(functools.partial(pooled_block, spec=spec, lag=self.max_lag_),
                           struct))
        sel = select_blocks(
            blocks, names, len(basis_names(cfg.scheduling)),
            n_rows=[len(f.arrays[cfg.target]) - self.max_lag_ for f in struct],
            criterion=cfg.selection, alpha=cfg.alpha, beta=cfg.beta, max_terms=cfg.max_terms,
            stop=cfg.stop, threshold=cfg.threshold, forced=[0] if cfg.constant else [],
            allowed=allowed, progress=say)
        return [monos[i] for i in sel.terms], [s.to_dict() for s in sel.history]

    def _pool(self, blocks: list[np.ndarray], n_rows: list[int], say: Callable[[str], None]
              ) -> None:
        cfg = self.config_
        est_ids = self.estimation_flights_
        n_terms = len(self.monos_)
        orders = dict(cfg.scheduling)
        self.order_table_ = []
        means = None
        if cfg.flight_offsets == "median":
            if self.monos_[0] != ():
                raise ConfigError("flight_offsets = 'median' needs the constant regressor '1' "
                                  f"among the terms (terms: {', '.join(self.terms_)})")
            blocks, means = map(list, zip(*(within_flight(b) for b in blocks), strict=True))
        if cfg.scheduling_orders != "fixed" and cfg.scheduling:
            if cfg.scheduling_orders == "cv" and len(blocks) < 2:
                raise DataError("scheduling_orders = 'cv' needs at least 2 estimation flights")
            orders, self.order_table_ = choose_orders(
                blocks, n_rows, n_terms, cfg.scheduling, method=cfg.scheduling_orders,
                folds=cfg.cv_folds, rank_tol=cfg.rank_tol, without_constant=means is not None)
            say(f"  scheduling orders chosen by {cfg.scheduling_orders}: {orders}")
        cols = order_columns(n_terms, cfg.scheduling, orders)
        if means is None:
            fit, sigma2 = pooled_fit(blocks, n_rows, estimator=cfg.estimator,
                                     rank_tol=cfg.rank_tol, cols=cols)
            coef = fit.coef
            self.flight_offsets_ = {}
        else:
            fit, sigma2 = pooled_fit(blocks, n_rows, estimator=cfg.estimator,
                                     rank_tol=cfg.rank_tol, cols=cols[1:] - 1)
            offsets = flight_offsets([m[np.append(cols, -1)] for m in means], fit.coef)
            coef = np.concatenate([[np.median(offsets)], fit.coef])
            y_scale = self.scaling_.scale[cfg.target]
            self.flight_offsets_ = {fid: float((b - coef[0]) * y_scale)
                                    for fid, b in zip(est_ids, offsets, strict=True)}
            fit = dataclasses.replace(fit, rank=fit.rank + 1,
                                      dependent=[c + 1 for c in fit.dependent])
        self.scheduling_ = {k: v for k, v in orders.items() if v > 0}
        self.basis_ = basis_names(self.scheduling_)
        self.coef_ = coef.reshape(n_terms, len(self.basis_))
        unit_scale = self.scaling_.scale[cfg.target] ** 2
        self.sigma2_ = {fid: float(v * unit_scale) for fid, v in zip(est_ids, sigma2,
                                                                       strict=True)}
        self.rank_ = fit.rank
        nb = len(self.basis_)
        self.dependent_columns_ = [f"{self.terms_[c // nb]} x {self.basis_[c % nb]}"
                                   for c in fit.dependent]
        if self.dependent_columns_:
            msg = (f"pooled regressor matrix has rank {fit.rank} of {cols.size}; dependent "
                   f"column(s): {', '.join(self.dependent_columns_)} (minimum-norm solution)")
            warnings.warn(msg, stacklevel=4)

    def _finish(self) -> None:
        """Derived state shared by fit and load."""
        cfg = self.config_
        self.split_ = split_terms(self.monos_, self.signals_, cfg.target)
        umonos = sorted(set(self.split_.umono), key=lambda m: (len(m), m))
        self.umonos_ = umonos
        pos = {m: i for i, m in enumerate(umonos)}
        self.ucols_ = [pos[m] for m in self.split_.umono]
        used = {self.signals_[i][0] for m in self.monos_ for i in m}
        if self.split_.ymonos:
            used.add(cfg.target)  # initial conditions of the recursion
        cols = [c for c in [cfg.target, *cfg.inputs] if c in used]
        cols += [s for s in self.scheduling_ if s not in cols]
        self.required_signals_ = cols
        self.required_columns_ = list(expand_derived(cols, cfg.derived))

    # ------------------------------------------------------------------ running
    @property
    def n_parameters_(self) -> int:
        """Number of estimated coefficients (terms x basis functions, eq. 8)."""
        self._check_fitted()
        return int(self.coef_.size)

    def simulate(self, flight: FlightLike) -> np.ndarray:
        """Free-run simulation on one flight (target units), length ``N - max_lag_``.

        Aligned with ``flight.data.iloc[max_lag_:]``; output lags are fed back from the model.
        """
        return self.simulate_many([flight])[0]

    def simulate_many(self, flights: Sequence[FlightLike]) -> list[np.ndarray]:
        """Free-run simulation of several flights in one batch."""
        self._check_fitted()
        fl = as_flights(flights, rate=self.sample_rate_hz_)
        parts = [self._series(f) for f in fl]
        lengths = [len(p[0]) for p in parts]
        t_max = max(lengths, default=0)
        nb = len(fl)
        nm = len(self.split_.ymonos)
        c0 = np.zeros((t_max, nb))
        cm = np.zeros((nm, t_max, nb))
        ny = self.split_.ny
        y_init = np.zeros((ny, nb))
        for b, (pu, ell, yhist) in enumerate(parts):
            a0, am = pooled_coefficient_series(pu, ell, self.coef_, self.split_, self.ucols_)
            c0[: lengths[b], b] = a0[:, 0]
            cm[:, : lengths[b], b] = am[:, :, 0]
            y_init[:, b] = yhist
        y, bad = recurse(c0, cm, self.split_.ymonos, y_init, self.bound_)
        out = []
        for b, f in enumerate(fl):
            if bad[b] >= 0 and bad[b] < lengths[b]:
                table, _ = flight_table(f)
                t = np.asarray(table["time_s"])[self.max_lag_ + bad[b]] if "time_s" in table \
                    else bad[b]
                raise SimulationDivergedError(
                    f"{f.source}: free-run simulation diverged at time_s={t:.6g} "
                    f"({self.target_} left +-{self._bound_phys():.4g}); the model is unstable "
                    "on this flight")
            out.append(self.scaling_.invert(self.target_, y[: lengths[b], b]).copy())
        return out

    def predict(self, flight: FlightLike) -> np.ndarray:
        """One-step-ahead prediction (measured output lags), length ``N - max_lag_``."""
        self._check_fitted()
        f = as_flights([flight], rate=self.sample_rate_hz_)[0]
        s = self._scaled(f, with_target=bool(self.split_.ymonos))
        phi = lagged_matrix(s, self.signals_, self.max_lag_)
        p = monomial_matrix(phi, self.monos_)
        theta = self._theta(s)
        return self.scaling_.invert(self.target_, np.einsum("ti,ti->t", p, theta))

    def parameters(self, **schedule: np.ndarray | float) -> np.ndarray:
        """Parameters ``vartheta_i`` (eq. 7) of the raw-unit monomials at scheduling values.

        ``model.parameters(ax_g=0.05, tas_kt=[120, 140])`` gives an array (n_points, n_terms)
        such that ``y = sum_i vartheta_i * p_i`` with ``p_i`` the monomial of the unscaled
        signals (e.g. deg per g for ``az_g[t]``).
        """
        self._check_fitted()
        missing = [n for n in self.scheduling_ if n not in schedule]
        if missing:
            raise ModelError(f"parameters: give a value for scheduling signal(s) "
                             f"{', '.join(missing)}")
        vals = {n: np.atleast_1d(np.asarray(schedule[n], dtype=np.float64))
                for n in self.scheduling_}
        n = max((len(v) for v in vals.values()), default=1)
        z = {k: self.sched_scaling_.apply(k, np.broadcast_to(v, (n,))) for k, v in vals.items()}
        theta = basis_matrix(z, self.scheduling_, n) @ self.coef_.T
        scale = np.array([np.prod([self.scaling_.scale[self.signals_[i][0]] for i in m])
                          for m in self.monos_])
        return theta * self.scaling_.scale[self.target_] / scale

    def _scaled(self, f: Flight | ArrayFlight, with_target: bool) -> dict[str, np.ndarray]:
        cols = list(self.required_signals_)
        table, n_rows = flight_table(f)
        if n_rows <= self.max_lag_:
            raise ModelError(f"{f.source}: {n_rows} samples, shorter than the model's "
                             f"lags ({self.max_lag_} samples)")
        arr = signal_arrays(table, cols, f.source, ModelError, self.config_.derived)
        s = {n: self.scaling_.apply(n, arr[n]) for n in self.scaling_.center if n in arr}
        for name, _ in self.signals_:
            if name not in s:  # a signal no selected regressor uses
                s[name] = np.zeros(n_rows)
        lag = self.max_lag_
        s["\0rows"] = np.zeros(n_rows - lag)
        s["\0sched"] = {n: self.sched_scaling_.apply(n, arr[n][lag:]) for n in self.scheduling_}
        return s

    def _ell(self, s: dict) -> np.ndarray:
        n = len(next(iter(s["\0sched"].values()), s["\0rows"]))
        return basis_matrix(s["\0sched"], self.scheduling_, n)  # (T, n_basis), eq. (10)

    def _theta(self, s: dict) -> np.ndarray:
        return self._ell(s) @ self.coef_.T  # (T, n_terms): parameters of eq. (7) at every sample

    def _series(self, f: Flight | ArrayFlight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self._scaled(f, with_target=bool(self.split_.ymonos))
        phi = lagged_matrix(s, self.signals_, self.max_lag_)
        pu = monomial_matrix(phi, self.umonos_)
        ny = self.split_.ny
        yhist = s[self.target_][self.max_lag_ - ny: self.max_lag_] if ny else np.zeros(0)
        return pu, self._ell(s), yhist

    def _bound_phys(self) -> float:
        return self.bound_ * self.scaling_.scale[self.target_]

    def _check_fitted(self) -> None:
        if not hasattr(self, "coef_"):
            raise ModelError("model is not fitted (call fit or load_model first)")

    # ------------------------------------------------------------------ file
    def to_dict(self) -> dict[str, Any]:
        """The JSON document, schema ``aoa-vs/fp-narx`` version 1.

        Keys: ``schema``, ``schema_version``; ``regime``, ``sample_rate_hz`` (lags are samples of
        this rate); ``target`` (name, unit, ``ar_lags``); ``inputs`` (name, unit, lags);
        ``max_lag``; ``scaling`` (per target/input: ``center`` 0 and ``scale``, z = x / scale);
        ``regressors`` (monomials ``name[t-k]`` joined by ``*``, powers ``^p``, ``"1"``);
        ``scheduling`` (``signals`` name -> order, ``basis`` names of ell (eq. 10),
        ``scaling`` center/scale of the scheduling signals); ``coefficients.values`` (one row
        a_i (eq. 12) per regressor, over the basis, scaled units); ``divergence_bound_scaled``;
        ``sigma2`` (unit, per estimation flight: eq. 14); ``selection_history`` (term,
        err_pct, delta_nmse_pct, criterion, cumulative_err_pct, nmse_pct); ``pooling``
        (estimator, rank, n_columns, dependent_columns, order_table); ``training_flights``
        (structure, estimation ids); ``data_fingerprint``; ``calibration`` (only when the
        fit learned one: :class:`aoa_vs.calibration.CalibrationSpec`); ``config`` (every
        FitConfig key);
        ``software``. A model is evaluated as ``y = scale_y * sum_i (ell(z_sched) . a_i)
        * prod z_factors``.
        """
        self._check_fitted()
        cfg = self.config_
        inputs = []
        for name in cfg.inputs:
            lags = [lag for n, lag in self.signals_ if n == name]
            inputs.append({"name": name, "unit": unit_of(name), "lags": lags})
        return {
            "schema": MODEL_SCHEMA,
            "schema_version": MODEL_SCHEMA_VERSION,
            "regime": self.regime_,
            "sample_rate_hz": self.sample_rate_hz_,
            "target": {"name": self.target_, "unit": unit_of(self.target_),
                       "ar_lags": [lag for n, lag in self.signals_ if n == self.target_]},
            "inputs": inputs,
            "max_lag": self.max_lag_,
            "scaling": self.scaling_.to_dict(),
            "regressors": list(self.terms_),
            "scheduling": {"signals": dict(self.scheduling_), "basis": list(self.basis_),
                           "scaling": {n: v for n, v in self.sched_scaling_.to_dict().items()
                                       if n in self.scheduling_}},
            "coefficients": {
                "note": "row i = a_i of eq. (12) for regressor i over the basis, in scaled units: "
                        "z = x / scale for target and inputs, (x - center) / scale for "
                        "scheduling signals",
                "values": [[float(v) for v in row] for row in self.coef_],
            },
            "divergence_bound_scaled": self.bound_,
            "sigma2": {"unit": f"{unit_of(self.target_)}^2", "per_flight": dict(self.sigma2_)},
            **({"flight_offsets": {"unit": unit_of(self.target_),
                                   "note": "each estimation flight's own offset minus the "
                                           "constant (the median offset)",
                                   "per_flight": dict(self.flight_offsets_)}}
               if self.flight_offsets_ else {}),
            "selection_history": list(self.history_),
            "pooling": {
                "estimator": cfg.estimator,
                "rank": self.rank_,
                "n_columns": int(self.coef_.size),
                "dependent_columns": list(self.dependent_columns_),
                "order_table": list(self.order_table_),
            },
            "training_flights": {"structure": list(self.structure_flights_),
                                 "estimation": list(self.estimation_flights_)},
            "data_fingerprint": self.fingerprint_,
            **({"calibration": self.calibration_} if self.calibration_ else {}),
            "config": cfg.to_dict(),
            "software": {"aoa_vs": __version__, "numpy": np.__version__,
                         "python": platform.python_version()},
        }

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON, atomically."""
        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1) + "\n")
        return path

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "model") -> FPNARX:
        """Rebuild a fitted model from its JSON document."""
        if d.get("schema") != MODEL_SCHEMA:
            raise ModelError(f"{source}: not an aoa-vs FP-NARX model (schema "
                             f"{d.get('schema')!r})")
        if d.get("schema_version") != MODEL_SCHEMA_VERSION:
            raise ModelError(f"{source}: model schema version {d.get('schema_version')!r}, "
                             f"this aoa-vs reads version {MODEL_SCHEMA_VERSION}")
        try:
            cfg = FitConfig.from_dict(d["config"], f"{source}: config")
            m = cls(cfg)
            m.config_ = cfg
            m.signals_ = _signals_from_doc(d)
            m.max_lag_ = int(d["max_lag"])
            m.scaling_ = Scaling.from_dict(d["scaling"])
            m.sched_scaling_ = Scaling.from_dict(d["scheduling"]["scaling"])
            m.target_ = d["target"]["name"]
            m.regime_ = d["regime"]
            m.sample_rate_hz_ = float(d["sample_rate_hz"])
            m.terms_ = list(d["regressors"])
            m.monos_ = [monomial_of(parse_term(t), m.signals_) for t in m.terms_]
            m.scheduling_ = {k: int(v) for k, v in d["scheduling"]["signals"].items()}
            m.basis_ = basis_names(m.scheduling_)
            m.coef_ = np.array(d["coefficients"]["values"], dtype=np.float64).reshape(
                len(m.terms_), len(m.basis_))
            m.bound_ = float(d["divergence_bound_scaled"])
            m.sigma2_ = {k: float(v) for k, v in d["sigma2"]["per_flight"].items()}
            m.flight_offsets_ = {k: float(v) for k, v in
                                 d.get("flight_offsets", {}).get("per_flight", {}).items()}
            m.history_ = list(d["selection_history"])
            m.rank_ = int(d["pooling"]["rank"])
            m.dependent_columns_ = list(d["pooling"]["dependent_columns"])
            m.order_table_ = list(d["pooling"].get("order_table", []))
            m.structure_flights_ = list(d["training_flights"]["structure"])
            m.estimation_flights_ = list(d["training_flights"]["estimation"])
            m.training_flights_ = list(dict.fromkeys(m.structure_flights_
                                                     + m.estimation_flights_))
            m.fingerprint_ = d["data_fingerprint"]
            m.calibration_ = dict(d.get("calibration", {}))
        except KeyError as exc:
            raise ModelError(f"{source}: model file lacks key {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ModelError(f"{source}: malformed model file ({exc})") from None
        missing = sorted({n for n, _ in m.signals_} - set(m.scaling_.center))
        missing += sorted(set(m.scheduling_) - set(m.sched_scaling_.center))
        if missing:
            raise ModelError(f"{source}: no scaling for signal(s) {', '.join(missing)}")
        m._finish()
        return m

    def check_dataset(self, root: str | Path, regime: str | None = None) -> None:
        """Raise :class:`ModelError` naming the first flight file of ``root`` (of ``regime``,
        default the model's) that lacks a column the model needs; reads only file schemas."""
        import pyarrow.parquet as pq

        from ..dataset import list_flight_files

        for path in list_flight_files(root, regime or self.regime_):
            self.check_columns(pq.read_schema(path).names, str(path))

    def check_columns(self, columns: Sequence[str], source: str) -> None:
        """Raise :class:`ModelError` naming the required columns ``columns`` lacks."""
        missing = [c for c in self.required_columns_ if c not in set(columns)]
        if missing:
            raise ModelError(f"{source}: lacks the model's input column(s) {', '.join(missing)}")


#: Estimation files read by the checks are kept as arrays up to this size (reduced in this
#: process: not read twice); beyond it, and for an executor, they are read again where they
#: are reduced, so memory stays flat however many flights a campaign has.
KEEP_BYTES = 128 * 2**20


def _check_all(struct: Sequence[FlightSignals], est_items: Sequence[Any], cfg: FitConfig,
               lag: int, keep: bool = False, fmap: Callable[..., Any] = map) -> list[Any]:
    """Check every estimation flight (columns, finite values, length) and that all flights
    share one sample rate, before phase (a): a bad 30th flight must not cost a structure
    selection. Returns the estimation items to reduce: with ``keep``, the files read here as
    :class:`ArrayFlight` while they fit in :data:`KEEP_BYTES`, the other items as given.
    ``fmap`` maps the reads (an order-keeping map, :func:`aoa_vs.threads.flight_map`)."""
    seen = [(f.source, f.meta) for f in struct]
    items, kept = [], 0
    checked = fmap(functools.partial(_checked, cfg=cfg, lag=lag), est_items, itertools.count())
    for item, af, meta in checked:
        if af is not None:
            size = sum(a.nbytes for a in af.columns.values())
            if keep and kept + size <= KEEP_BYTES:
                kept += size
                item = af
        seen.append((_source(item) if af is None else af.source, meta))
        items.append(item)
    rate0 = float(seen[0][1].sample_rate_hz)
    for source, meta in seen:
        if float(meta.sample_rate_hz) != rate0:
            raise DataError(f"{source}: sampled at {float(meta.sample_rate_hz):g} Hz, "
                            f"{seen[0][0]} at {rate0:g} Hz: the flights have different sample "
                            "rates; resample them to one rate first")
    return items


def _checked(item: Any, i: int, cfg: FitConfig, lag: int
             ) -> tuple[Any, ArrayFlight | None, FlightMeta]:
    """One estimation item, the ArrayFlight read of it if it is a file, and its meta."""
    af = ArrayFlight.read(item, cfg.columns) if isinstance(item, str | Path) else None
    return item, af, load_signals(item if af is None else af, cfg, lag, i).meta


def _source(item: Any) -> str:
    return str(item) if isinstance(item, str | Path) else getattr(item, "source", "flight")


def load_model(path: str | Path) -> FPNARX:
    """Read a model JSON written by :meth:`FPNARX.save`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    FPNARX
        Fitted, ready to :meth:`~FPNARX.simulate`.

    Raises
    ------
    ModelError
        Naming the file: missing, not JSON, not a model, another schema version.
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"{path}: no such model file") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ModelError(f"{path}: not a readable JSON model ({exc})") from None
    if not isinstance(d, dict):
        raise ModelError(f"{path}: not an aoa-vs model file")
    return FPNARX.from_dict(d, str(path))


# ---------------------------------------------------------------------- helpers
def _signals_from_doc(d: dict[str, Any]) -> list[Lagged]:
    target = d["target"]["name"]
    out: list[Lagged] = [(target, int(k)) for k in d["target"]["ar_lags"]]
    for inp in d["inputs"]:
        out += [(inp["name"], int(k)) for k in inp["lags"]]
    return out


class _OnDemand:
    """``d[key]`` computed by ``fn(key)`` at each access (nothing cached)."""

    def __init__(self, fn: Callable[[str], dict[str, np.ndarray]]):
        self._fn = fn

    def __getitem__(self, key: str) -> dict[str, np.ndarray]:
        return self._fn(key)


def _fixed_terms(cfg: FitConfig, signals: Sequence[Lagged]) -> list[Monomial]:
    """The configured fixed structure, checked against the configured lags."""
    out = []
    for t in cfg.terms:
        try:
            out.append(monomial_of(parse_term(t), signals))
        except ModelError as exc:
            raise ConfigError(f"key 'terms': {exc} (check inputs, nu, delay and ny)") from None
    return out


def describe(model: FPNARX) -> str:
    """Short human summary of a fitted model."""
    lines = [f"FP-NARX {model.regime_}: {model.target_} from {', '.join(model.config_.inputs)}",
             f"  {len(model.terms_)} regressors x {len(model.basis_)} basis "
             f"({', '.join(model.basis_)}) = {model.coef_.size} coefficients, "
             f"max lag {model.max_lag_} at {model.sample_rate_hz_:g} Hz"]
    lines += [f"  {t}" for t in model.terms_]
    if model.flight_offsets_:
        spread = ", ".join(f"{fid} {v:+.3f}" for fid, v in model.flight_offsets_.items())
        lines.append(f"  per-flight offsets minus their median ({unit_of(model.target_)}): "
                     f"{spread}")
    return "\n".join(lines)


__all__ = ["FPNARX", "load_model", "describe"]
