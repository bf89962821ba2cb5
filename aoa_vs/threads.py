"""How many threads the BLAS/LAPACK kernels of a stage may use.

The identification kernels are small matrix products (a few thousand rows, ~100 columns) run
once per flight. Multi-threaded OpenBLAS buys nothing there and, on a loaded machine, costs a
lot: threads spin and oversubscribe the cores (a paper-size fit measured 8-10x slower with two
BLAS threads on a shared 2-core machine, ``bench/results/fit.json``). Parallelism belongs to the
flights (processes, Dask workers), each running single-threaded kernels.

So every numeric stage of a fit, and every flight that ``generate``, ``validate`` or ``monitor``
processes, runs inside :func:`blas_threads`, which limits the BLAS thread pool to
:data:`DEFAULT_THREADS` (1) unless the user asks otherwise: the environment variable
``AOA_VS_BLAS_THREADS`` (a positive integer, or ``"default"`` for whatever the BLAS library
would use by itself), or ``aoa-vs fit --blas-threads N``. (The flight generator's few small
array operations after each JSBSim run left OpenBLAS's idle threads spinning: 25-40 % more
CPU for the same flights.)
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
from collections.abc import Iterator

from .errors import ConfigError

ENV_VAR = "AOA_VS_BLAS_THREADS"
DEFAULT_THREADS = 1


def requested_threads(value: str | int | None = None) -> int | None:
    """The BLAS thread count asked for: ``value``, else ``$AOA_VS_BLAS_THREADS``, else 1.

    ``None`` means "leave the library's own setting" (``"default"``).
    """
    raw = value if value is not None else os.environ.get(ENV_VAR)
    if raw is None:
        return DEFAULT_THREADS
    if isinstance(raw, str):
        text = raw.strip().lower()
        if text == "default":
            return None
        if not text.isdigit() or int(text) < 1:
            raise ConfigError(f"{ENV_VAR}={raw!r}: give a positive integer or 'default'")
        return int(text)
    if isinstance(raw, bool) or raw < 1:
        raise ConfigError(f"BLAS threads must be a positive integer, got {raw!r}")
    return int(raw)


_state = threading.local()  # limits in force in this thread (nested blocks)


@contextlib.contextmanager
def blas_threads(n: int | None) -> Iterator[None]:
    """Limit the BLAS thread pool to ``n`` threads inside the block (``None``: no limit).

    ``n`` is what :func:`requested_threads` resolved (in the process that started the fit, so
    that workers elsewhere apply the same setting). Inside a block with the same limit this
    costs nothing (each flight's reduction asks again, and is usually already inside the fit's).
    """
    _active = _state.__dict__.setdefault("active", [])
    if n is None or (_active and _active[-1] == n):
        _active.append(n)
        try:
            yield
        finally:
            _active.pop()
        return
    with _controller().limit(limits=n, user_api="blas"):
        _active.append(n)
        try:
            yield
        finally:
            _active.pop()


@functools.cache
def _controller():  # noqa: ANN202 - threadpoolctl.ThreadpoolController
    # inspecting the loaded libraries is the expensive part of threadpoolctl: once a process
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()
