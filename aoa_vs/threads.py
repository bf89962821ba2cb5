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

The limit is the BLAS library's, i.e. the process's, while the blocks are entered by threads
(flight threads, an in-process Dask cluster's workers, a user's thread pool). So the blocks in
force are counted process-wide: the pool keeps a block's limit as long as any thread is inside
a block, and gets its original setting back when the last block of the process ends. Threads
asking for different limits at once get the smallest of them (a limit is a maximum: each
block then runs with at most the threads it asked for).
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import functools
import os
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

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


_state = threading.local()  # this thread's blocks in force: [(limit, limit it holds), ...]
_lock = threading.Lock()
_holders: collections.Counter[int] = collections.Counter()  # limit -> threads holding it


class _Pool:
    """The process's BLAS pool as the blocks set it (read and changed under ``_lock``)."""

    limit: int | None = None  # set through threadpoolctl; None: the original setting
    original: Any = None  # the first block's limiter, which restores the original setting


@contextlib.contextmanager
def blas_threads(n: int | None) -> Iterator[None]:
    """Limit the BLAS thread pool to ``n`` threads inside the block (``None``: no limit).

    ``n`` is what :func:`requested_threads` resolved (in the process that started the fit, so
    that workers elsewhere apply the same setting). Inside a block with the same limit this
    costs nothing (each flight's reduction asks again, and is usually already inside the fit's).
    In a thread the innermost block's limit holds; across threads, the smallest held (module
    docstring).
    """
    stack = _state.__dict__.setdefault("active", [])
    top, held = stack[-1] if stack else (None, None)
    limit = top if n is None else n
    if limit == top:  # already in force here (or no limit asked): no lock, no threadpoolctl
        stack.append((top, held))
    else:
        _hold(held, limit)
        stack.append((limit, limit))
    try:
        yield
    finally:
        stack.pop()
        if limit != top:
            _hold(limit, held)


def _hold(old: int | None, new: int | None) -> None:
    """Move this thread's hold in the process-wide record from ``old`` to ``new`` limit (None:
    no hold) and set the pool to the smallest limit held, or back to its original setting.

    The smallest wins because a limit is a maximum and its usual reason is that the process's
    threads share the cores: a worker thread asking for 1 thread (the default, the setting the
    byte-identity with worker processes rests on) must not get a larger pool because another
    thread asked for one; the thread asking for more only runs slower. (First-come-holds would
    oversubscribe the cores behind the one-thread block's back.)
    """
    with _lock:
        if old is not None:
            _holders[old] -= 1
            if not _holders[old]:
                del _holders[old]
        if new is not None:
            _holders[new] += 1
        _apply(min(_holders, default=None))


def _apply(limit: int | None) -> None:
    """Set the BLAS pool to ``limit`` (None: its setting before the first block); called under
    ``_lock``, and only on a change, so that threadpoolctl is called once per change."""
    if limit == _Pool.limit:
        return
    if limit is None:
        _Pool.original.restore_original_limits()
        _Pool.original = None
    else:
        limiter = _controller().limit(limits=limit, user_api="blas")
        if _Pool.original is None:  # the first block: its limiter keeps the original setting
            _Pool.original = limiter
    _Pool.limit = limit
    _release_blas_control()


def _release_blas_control() -> None:
    # recent threadpoolctl (3.8 here) lets only the thread that set a pthreads OpenBLAS set it
    # again until that thread clears its claim; the next change may come from another thread
    from threadpoolctl import OpenBLASController

    clear = getattr(OpenBLASController, "clear_controlling_thread", None)
    if clear is not None:
        clear()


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
    0.10 s with this, ``bench/results/fit.json``). The flight generator likewise (the log,
    the frame and the Parquet buffer of each flight: some 1,700 page faults per 100 s flight,
    2-4 % of its CPU). The peak resident memory is unchanged (it is the high-water mark
    either way). Returns whether the allocator was tuned (glibc only).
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


def flight_workers() -> int:
    """Threads a stage maps its flights over in this process: the cores it may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def flight_map(workers: int | None = None) -> Iterator[Callable[..., Iterator[Any]]]:
    """An order-keeping, lazy ``map`` over flights on ``workers`` threads of this process.

    A flight's reduction spends its time in BLAS/LAPACK and in pyarrow's reads, which release
    the GIL: threads of one process give the cores to the flights without the start-up and
    the pickling of a process pool, and the results do not depend on their number. At most
    two flights per thread are in work or waiting to be consumed, so memory does not grow
    with a campaign's size. Each thread runs under the BLAS limit in force where the map is
    made (the limit is process-wide; this marks it as in force in the thread, so that a
    flight's own :func:`blas_threads` block costs nothing). ``workers`` default
    :func:`flight_workers`; one worker is the builtin ``map``.
    """
    n = flight_workers() if workers is None else workers
    if n < 1:
        raise ConfigError(f"flight threads must be a positive integer, got {n!r}")
    if n == 1:
        yield map
        return
    from concurrent.futures import ThreadPoolExecutor

    # the limit in force here is held by this thread until the map has ended (its threads
    # joined); the map's threads run under it without holding it themselves
    limit = (_state.__dict__.get("active") or [(None, None)])[-1][0]
    inherited = [(limit, None)] if limit is not None else []

    def inherit() -> None:
        _state.active = list(inherited)

    with ThreadPoolExecutor(max_workers=n, initializer=inherit) as pool:
        yield functools.partial(_bounded_map, pool, 2 * n)


def _bounded_map(pool: Any, ahead: int, fn: Callable[..., Any], *iterables: Any
                 ) -> Iterator[Any]:
    pending: collections.deque = collections.deque()
    try:
        for args in zip(*iterables):  # noqa: B905 - map's own rule: the shortest ends it
            pending.append(pool.submit(fn, *args))
            if len(pending) > ahead:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:  # a failed flight or an abandoned iteration: nothing left running
        for f in pending:
            f.cancel()
