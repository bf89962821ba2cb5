"""How many threads the BLAS/LAPACK kernels of a stage may use, and how their arrays are
allocated.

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
import ctypes
import functools
import os
import sys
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


#: glibc ``mallopt`` parameters (malloc.h) and the values :func:`reuse_freed_memory` sets.
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_MMAP_THRESHOLD = 32 * 2**20  # glibc's largest
_TRIM_THRESHOLD = 128 * 2**20
_TOP_PAD = 16 * 2**20


@functools.cache
def reuse_freed_memory() -> bool:
    """Let glibc's malloc keep freed arrays of up to 32 MB for reuse (once per process).

    A fit builds and drops arrays of a few MB per flight (lagged signals, monomials, the
    Kronecker work array). By default glibc maps each such block from the kernel and unmaps
    it when freed, so every flight's arrays are page-faulted and zeroed anew: a third of the
    CPU of a paper-size fit with the calibration, measured in system time (0.32 of 1.76 s;
    0.10 s with this, ``bench/results/fit.json``). The peak resident memory is unchanged (it
    is the high-water mark either way). Returns whether the allocator was tuned (glibc only).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return all(mallopt(p, v) == 1 for p, v in ((_M_MMAP_THRESHOLD, _MMAP_THRESHOLD),
                                                (_M_TRIM_THRESHOLD, _TRIM_THRESHOLD),
                                                (_M_TOP_PAD, _TOP_PAD)))
