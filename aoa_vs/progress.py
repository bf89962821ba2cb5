"""Progress for long commands: a tqdm bar on a terminal, silence elsewhere.

A bar is drawn only when stderr is a terminal and the user did not ask for ``--quiet``; in a
pipe, a CI log or a test it stays quiet, so logs hold results, not carriage returns. The stages
take a plain callback (``progress(n=1)``), so the numerics never import tqdm.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

#: What a stage calls to report work done: ``tick()`` or ``tick(n)``.
Tick = Callable[..., None]


def enabled(quiet: bool = False) -> bool:
    """True when a bar would be seen: stderr is a terminal and not ``quiet``."""
    return not quiet and sys.stderr.isatty()


@contextmanager
def bar(total: int | None, desc: str, *, quiet: bool = False, unit: str = "flight"
        ) -> Iterator[Tick]:
    """A progress bar over ``total`` items; yields the tick callback (a no-op when hidden)."""
    if not enabled(quiet):
        yield _no_op
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
              leave=False) as t:
        def tick(n: int = 1, **_: Any) -> None:
            t.update(n)

        yield tick


def _no_op(*_: Any, **__: Any) -> None:
    return None
