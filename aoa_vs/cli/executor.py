"""Where a command maps its work over flights: here, a local process pool or a Dask cluster.

``--jobs N`` and ``--dask ADDRESS`` mean the same in every command that maps over flights
(``generate``, ``fit``, ``validate``, ``monitor``): the stages take any object with a
``concurrent.futures``-style ``map`` and give the same result with or without one.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import click


def jobs_option(what: str):  # noqa: ANN201 - a click decorator
    return click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
                        help=f"Processes {what}.")


def dask_option(what: str):  # noqa: ANN201 - a click decorator
    return click.option("--dask", "dask_address", default=None, metavar="ADDRESS",
                        help=f"{what} on a Dask distributed scheduler (e.g. tcp://host:8786; "
                             "the workers must see the data); same result as --jobs.")


@contextlib.contextmanager
def flight_executor(jobs: int, dask_address: str | None) -> Iterator[Any]:
    """A Dask client's executor, a process pool of ``jobs`` workers, or None (this process)."""
    if dask_address:
        client = dask_client(dask_address)
        try:
            yield client.get_executor()
        finally:
            client.close()
    elif jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            yield pool
    else:
        yield None


def dask_client(address: str):  # noqa: ANN201 - distributed is an optional extra
    """A ``distributed.Client`` of the scheduler at ``address``; a missing extra, a malformed
    address or an unreachable scheduler is a :class:`~aoa_vs.errors.ConfigError`."""
    from ..errors import ConfigError

    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--dask needs the optional extra: pip install 'aoa-vs[dask]'"
                          ) from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"--dask {address}: cannot connect ({exc})") from None
    except ValueError as exc:  # distributed's parse of the address
        raise ConfigError(f"--dask {address}: not a scheduler address ({exc})") from None
