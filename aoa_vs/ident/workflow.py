"""Dataset-level stages: fit one regime's virtual sensor from an aoa-vs dataset directory."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..dataset import ArrayFlight, list_flight_files, regimes_present
from ..errors import DataError
from ..threads import blas_threads as limit_blas
from ..threads import flight_map, requested_threads
from .config import FitConfig
from .model import FPNARX


def fit_dataset(
    root: str | Path,
    regime: str,
    config: FitConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Any = None,
    blas_threads: int | str | None = None,
    tick: Callable[[], None] | None = None,
    workers: int | None = None,
) -> FPNARX:
    """Fit ``regime``'s model: structure split for phase (a), estimation split for phase (b).

    A dataset without a structure split uses its estimation flights for both phases (and the
    other way round). Only the columns the configuration needs are read, into arrays;
    estimation flights are read and reduced to their pooling blocks one at a time (on
    ``executor`` if given, see :meth:`FPNARX.fit`), so memory does not grow with their number.

    Parameters
    ----------
    root : str or path-like
        A dataset folder (``aoa-vs generate`` or ``aoa-vs import`` output).
    regime : str
        The regime to fit.
    config : FitConfig, optional
        Default ``FitConfig()``, the recommended design.
    progress : callable, optional
        Receives one line of text per step.
    executor : concurrent.futures.Executor, optional
        Maps the estimation flights' reductions (a process pool, a Dask client's executor).
    blas_threads : int or "auto", optional
        BLAS threads for the numeric kernels (default 1, see :mod:`aoa_vs.threads`).
    tick : callable, optional
        Called once per flight processed (progress bars).
    workers : int, optional
        Threads of this process reading and reducing flights (default: the cores available,
        :func:`aoa_vs.threads.flight_map`); the result does not depend on it.

    Returns
    -------
    FPNARX
        The fitted sensor, with its calibration figures when ``config`` has a calibration.

    Raises
    ------
    DataError
        Before any fitting, for a regime without flights or a flight that breaks the
        contract (named).
    """
    cfg = config if config is not None else FitConfig()
    if regime not in regimes_present(root):
        raise DataError(f"{root}: no flights of regime {regime!r} "
                        f"(present: {', '.join(regimes_present(root)) or 'none'})")
    struct = list_flight_files(root, regime, "structure")
    est_paths = list_flight_files(root, regime, "estimation")
    if not struct and not est_paths:
        raise DataError(f"{root}: regime {regime!r} has no structure or estimation flights "
                        "(validation flights are never used for fitting)")
    if progress is not None:
        progress(f"{regime}: {len(struct)} structure and {len(est_paths)} estimation flight(s)"
                 + ("" if struct else "; estimation flights serve for structure"))
    read: dict[Path, ArrayFlight] = {}
    if cfg.calibration and executor is None:
        # the calibration's learning reads the same flights again: one read of the columns
        # both need (estimation flights on an executor are read where they are reduced)
        from ..calibration import calibration_columns

        cols = calibration_columns(cfg)
        paths = list(dict.fromkeys([*struct, *est_paths]))
        with flight_map(workers) as fmap:
            read = dict(zip(paths, fmap(lambda p: ArrayFlight.read(p, cols), paths),
                            strict=True))
    fit_struct = [read.get(p, p) for p in struct or est_paths]
    fit_est = [read.get(p, p) for p in est_paths or struct]
    model = FPNARX(cfg).fit(fit_struct, fit_est, progress=progress, executor=executor,
                            blas_threads=blas_threads, tick=tick, workers=workers)
    if cfg.calibration:
        from ..calibration import learn_for_model

        # its small products run single-threaded too (multi-threaded OpenBLAS spun 20x
        # longer on the vane model's 142 x 64 blocks on a loaded 2-core machine)
        with limit_blas(requested_threads(blas_threads)):
            model.calibration_ = learn_for_model(
                model, root, regime, progress=progress,
                flights={f.flight_id: f for f in read.values()}, workers=workers)
    return model
