"""Live samples as text lines: CSV (a header, then numbers) or JSBSim's socket output.

JSBSim's ``<output type="SOCKET" protocol="UDP">`` (checked with the 1.3.3 wheel) sends one
datagram per output step: first ``<LABELS> ,Time,<name>,...`` (a property's ``caption``
attribute, else the last part of its path), then lines of comma-separated numbers in
fixed-width fields of 7 significant digits, each ending in a newline. A CSV stream names its
columns in a first line, ``time_s`` first. :class:`LineParser` takes either, one line at a
time, and gives the time and the input vector of an :class:`~.pipeline.OnboardSensor`;
:func:`run_lines` drives the sensor over such lines and hands each output line to a writer.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

from ..errors import DataError
from .pipeline import OnboardSensor

LABELS = "<LABELS>"
#: Names a stream may give its time column.
TIME_NAMES = ("time_s", "Time")


class LineParser:
    """Turns stream lines into ``(time_s, inputs)`` in the order of ``needed``.

    ``columns``: the names of a stream that sends no header line (e.g. a UDP stream joined
    after its ``<LABELS>`` datagram went by); a header line, when one comes, replaces them.
    A data line that cannot be read gives NaN inputs (the sensor reports ``input`` and
    restarts), so every line still yields one output line.
    """

    def __init__(self, needed: Sequence[str], columns: Sequence[str] | None = None,
                 source: str = "stream"):
        self.needed = tuple(needed)
        self.source = source
        self._index: list[int] | None = None
        self._n_fields = 0
        self.bad_lines = 0
        self.lines_before_header = 0
        if columns is not None:
            self.set_header(list(columns))

    @property
    def has_header(self) -> bool:
        return self._index is not None

    def set_header(self, names: list[str]) -> None:
        names = [n.strip() for n in names]
        if names and names[0] in TIME_NAMES:
            names[0] = "time_s"
        if not names or names[0] != "time_s":
            raise DataError(f"{self.source}: the header must name the columns, time_s (or "
                            f"JSBSim's Time) first; got {', '.join(names[:4])}")
        missing = [c for c in self.needed if c not in names]
        if missing:
            raise DataError(f"{self.source}: the stream lacks the column(s) "
                            f"{', '.join(missing)} the sensor reads")
        self._index = [names.index(c) for c in self.needed]
        self._n_fields = len(names)

    def feed(self, line: str) -> tuple[float, list[float]] | None:
        """One line: ``(time_s, inputs)`` for a sample, ``None`` for a header, a blank line or
        a sample before any header."""
        text = line.strip()
        if not text:
            return None
        if text.startswith(LABELS):
            self.set_header([f for f in text[len(LABELS):].split(",")][1:])
            return None
        fields = text.split(",")
        if self._index is None:
            if not _is_number(fields[0]):
                self.set_header(fields)
            else:
                self.lines_before_header += 1
            return None
        try:
            if len(fields) != self._n_fields:
                raise ValueError
            values = [float(f) for f in fields]
        except ValueError:
            self.bad_lines += 1
            t = _number_or_nan(fields[0])
            return t, [math.nan] * len(self.needed)
        return values[0], [values[k] for k in self._index]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _number_or_nan(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def run_lines(onboard: OnboardSensor, lines: Iterable[str], write: Callable[[str], None],
              parser: LineParser, max_samples: int | None = None) -> int:
    """Feed ``lines`` through ``onboard``; ``write`` gets the output header, then one line
    per sample as it is computed. Returns the number of samples."""
    write(",".join(onboard.output_columns()) + "\n")
    n = 0
    if max_samples is not None and max_samples <= 0:
        return n
    for line in lines:
        sample = parser.feed(line)
        if sample is None:
            continue
        t, x = sample
        write(",".join(onboard.output_row(t, onboard.step(x))) + "\n")
        n += 1
        if max_samples is not None and n >= max_samples:
            break
    return n


__all__ = ["LABELS", "LineParser", "run_lines"]
