"""Progress for long commands: a tqdm bar on a terminal, silence elsewhere.

A bar is drawn only when stderr is a terminal and the user did not ask for ``--quiet``; in a
pipe, a CI log or a test it stays quiet, so logs hold results, not carriage returns. The stages
take plain callbacks (``tick()`` per item, ``say(message)`` per stage), so the numerics never
import tqdm.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


def enabled(quiet: bool = False) -> bool:
    """True when a bar would be seen: stderr is a terminal and not ``quiet``."""
    return not quiet and sys.stderr.isatty()


class Bar:
    """What a command hands its stage: call it per item done; ``say`` a stage message.

    Messages go to stderr (above the bar when one is drawn) unless the command is quiet.
    """

    def __init__(self, bar: Any = None, quiet: bool = False) -> None:
        self._bar, self._quiet = bar, quiet

    def __call__(self, n: int = 1, *_: Any, **__: Any) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def say(self, message: str) -> None:
        if self._quiet:
            return
        if self._bar is not None:
            self._bar.write(message, file=sys.stderr)
        else:
            print(message, file=sys.stderr, flush=True)


@contextmanager
def bar(total: int | None, desc: str, *, quiet: bool = False, unit: str = "flight"
        ) -> Iterator[Bar]:
    """A progress bar over ``total`` items (drawn only when :func:`enabled`)."""
    if not enabled(quiet):
        yield Bar(quiet=quiet)
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False,
              **_width()) as t:
        yield Bar(t)


def _width() -> dict[str, Any]:
    """Follow the terminal's size; a terminal that reports none (a bare pty) gets 80 x 24."""
    try:
        cols = os.get_terminal_size(sys.stderr.fileno()).columns
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        cols = 0
    return {"dynamic_ncols": True} if cols > 0 else {"ncols": 80, "nrows": 24}
