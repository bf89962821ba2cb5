"""Readers for external flight logs: CSV, whitespace-separated ASCII and MATLAB ``.mat`` v5.

Each returns a :class:`RawLog`: a samples x channels float array with channel names (from the
file's header line, the ``.mat`` variable names, or the mapping's ``channel_names``) and, where
the file has one, the header's unit line. Nothing is converted here.
"""

from __future__ import annotations

import csv
import difflib
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError, one_line
from .mapping import SourceOptions

_SUFFIX_FORMAT = {".csv": "csv", ".mat": "mat", ".asc": "ascii", ".txt": "ascii",
                  ".dat": "ascii", ".tsv": "ascii"}


@dataclass(frozen=True)
class RawLog:
    """One source file as read: ``data[:, j]`` is the channel ``names[j]``."""

    source: str
    format: str
    names: tuple[str, ...]
    data: np.ndarray
    header_units: tuple[str, ...] | None = None
    preamble: tuple[str, ...] = field(default_factory=tuple)

    def index(self, ref: str | int) -> int | None:
        """Column index of a channel given by name or 1-based position, or None."""
        if isinstance(ref, int):
            return ref - 1 if 1 <= ref <= len(self.names) else None
        try:
            return self.names.index(ref)
        except ValueError:
            return None

    def has(self, ref: str | int) -> bool:
        return self.index(ref) is not None

    def channel(self, ref: str | int) -> np.ndarray:
        """The samples of one channel; :class:`DataError` naming the file if it is absent."""
        j = self.index(ref)
        if j is None:
            if isinstance(ref, int):
                raise DataError(f"{self.source}: no channel at position {ref} "
                                f"(the file has {len(self.names)} columns)")
            near = difflib.get_close_matches(str(ref), self.names, n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else ""
            raise DataError(f"{self.source}: no channel named {ref!r}{hint}")
        return self.data[:, j]

    def name_of(self, ref: str | int) -> str:
        j = self.index(ref)
        return self.names[j] if j is not None else str(ref)


def detect_format(path: Path, options: SourceOptions) -> str:
    """The reader to use: ``options.format`` unless ``auto``, else from the file suffix."""
    if options.format != "auto":
        return options.format
    fmt = _SUFFIX_FORMAT.get(path.suffix.lower())
    if fmt is None:
        raise DataError(f"{path}: cannot tell the format from suffix {path.suffix!r}; set "
                        "source.format in the mapping (csv, ascii or mat)")
    return fmt


def read_log(path: str | Path, options: SourceOptions | None = None) -> RawLog:
    """Read one flight log with the reader its format calls for."""
    options = options or SourceOptions()
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    fmt = detect_format(path, options)
    if fmt == "mat":
        return read_mat(path, options)
    text = _read_text(path, options.encoding)
    return read_text(text, str(path), fmt, options)


def _read_text(path: Path, encoding: str) -> str:
    raw = path.read_bytes()
    if b"\x00" in raw[:4096]:
        raise DataError(f"{path}: binary content, not a text log")
    if raw.startswith(b"\xef\xbb\xbf"):  # spreadsheet exports often start with a UTF-8 BOM
        raw, encoding = raw[3:], "utf-8"
    try:
        return raw.decode(encoding)
    except (UnicodeDecodeError, LookupError) as exc:
        raise DataError(f"{path}: cannot decode as {encoding} ({exc})") from None


def read_text(text: str, source: str, fmt: str, options: SourceOptions) -> RawLog:
    """Parse a CSV (``fmt='csv'``) or whitespace-separated table (``'ascii'``).

    Leading lines that are not all numbers form the header: the first with one token per
    column gives the names, a second such line the units, others are kept as preamble.
    """
    lines = text.splitlines()
    header: list[list[str]] = []
    first_data = None
    for i, line in enumerate(lines):
        row = _split(line, fmt, options.delimiter)
        if not any(row):
            continue
        if _numeric(row) is not None:
            first_data = i
            break
        header.append(row)
    if first_data is None:
        raise DataError(f"{source}: no numeric data lines")
    ncols = len(_split(lines[first_data], fmt, options.delimiter))
    data = _parse_fast(text, first_data, ncols, fmt, options.delimiter)
    if data is None:  # the slow path finds and names the bad line
        data = _parse_slow(lines, first_data, ncols, fmt, options.delimiter, source)
    named = [row for row in header if len(row) == ncols]
    preamble = tuple(" ".join(row) for row in header if len(row) != ncols)
    names = tuple(named[0]) if named else None
    units = tuple(named[1]) if len(named) > 1 else None
    return RawLog(source=source, format=fmt, names=_names(names, ncols, options, source),
                  data=data, header_units=units, preamble=preamble)


def _split(line: str, fmt: str, delimiter: str) -> list[str]:
    if fmt == "csv":
        return [c.strip() for c in next(csv.reader([line], delimiter=delimiter), [])]
    return line.split()


def _parse_fast(text: str, first: int, ncols: int, fmt: str, delimiter: str
                ) -> np.ndarray | None:
    """pandas' C parser for a clean table (correctly rounded floats); None for anything else
    (ragged lines, text, empty cells), which the slow path then reports or reads."""
    import pandas as pd

    try:
        df = pd.read_csv(io.StringIO(text), sep=delimiter if fmt == "csv" else r"\s+",
                         header=None, skiprows=first, skip_blank_lines=True, dtype=float,
                         engine="c")
    except (ValueError, pd.errors.ParserError):
        return None
    data = df.to_numpy(dtype=float)
    if data.shape[1] != ncols or np.isnan(data).any():
        return None
    return data


def _parse_slow(lines: Sequence[str], first: int, ncols: int, fmt: str, delimiter: str,
                source: str) -> np.ndarray:
    values: list[list[float]] = []
    for i in range(first, len(lines)):
        row = _split(lines[i], fmt, delimiter)
        if not any(row):
            continue
        nums = _numeric(row)
        if nums is None:
            raise DataError(f"{source}: line {i + 1} is not numeric: {_clip(lines[i])!r}")
        if len(nums) != ncols:
            raise DataError(f"{source}: line {i + 1} has {len(nums)} values, expected {ncols}")
        values.append(nums)
    return np.asarray(values, dtype=float)


def _numeric(row: Sequence[str]) -> list[float] | None:
    out = []
    for tok in row:
        if tok == "":
            out.append(np.nan)  # an empty CSV cell is a missing value, caught by the checks
            continue
        try:
            out.append(float(tok))
        except ValueError:
            return None
    return out


def _clip(s: str, n: int = 60) -> str:
    return s if len(s) <= n else s[:n] + "..."


def _names(from_file: Sequence[str] | None, ncols: int, options: SourceOptions,
           source: str) -> tuple[str, ...]:
    if from_file is not None:
        if len(set(from_file)) != len(from_file):
            dup = next(n for n in from_file if list(from_file).count(n) > 1)
            raise DataError(f"{source}: header names channel {dup!r} twice")
        return tuple(from_file)
    if options.channel_names is not None:
        if len(options.channel_names) != ncols:
            raise DataError(f"{source}: file has {ncols} columns but the mapping's "
                            f"source.channel_names lists {len(options.channel_names)}")
        return tuple(options.channel_names)
    return tuple(f"col{j + 1}" for j in range(ncols))


def read_mat(path: Path, options: SourceOptions) -> RawLog:
    """Read a MATLAB v5 file: one samples x channels array, or one vector per channel."""
    import scipy.io

    try:
        mat = scipy.io.loadmat(str(path), squeeze_me=False, struct_as_record=True)
    except NotImplementedError:
        raise DataError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; re-save "
                        "with save(..., '-v7')") from None
    except Exception as exc:  # scipy raises ValueError, TypeError, OSError... on corrupt files
        raise DataError(f"{path}: not a readable MATLAB v5 file ({one_line(exc)})") from None
    variables = {k: v for k, v in mat.items() if not k.startswith("__")}
    if options.variable is not None:
        if options.variable not in variables:
            raise DataError(f"{path}: no variable {options.variable!r} (has "
                            f"{', '.join(sorted(variables)) or 'none'})")
        variables = {options.variable: variables[options.variable]}
    variables = _expand_structs(variables)
    arrays = {k: v for k, v in variables.items()
              if isinstance(v, np.ndarray) and v.dtype.kind in "fiub" and v.ndim == 2}
    matrices = {k: v for k, v in arrays.items() if min(v.shape) > 1}
    if len(matrices) == 1:
        (var, arr), = matrices.items()
        arr = arr.astype(float)
        names = options.channel_names
        if names is not None and arr.shape[1] != len(names) and arr.shape[0] == len(names):
            arr = arr.T  # stored channels x samples
        return RawLog(source=str(path), format="mat", data=arr,
                      names=_names(None, arr.shape[1], options, str(path)),
                      preamble=(f"variable {var}",))
    if len(matrices) > 1:
        raise DataError(f"{path}: several 2-D arrays ({', '.join(sorted(matrices))}); name "
                        "one with source.variable in the mapping")
    # Scalars (a sample rate, a flight number) are metadata, not channels.
    vectors = {k: v.ravel().astype(float) for k, v in arrays.items()
               if min(v.shape) == 1 and v.size > 1}
    if not vectors:
        raise DataError(f"{path}: no numeric array or channel vectors found")
    lengths = {len(v) for v in vectors.values()}
    if len(lengths) != 1:
        detail = ", ".join(f"{k}={len(v)}" for k, v in sorted(vectors.items()))
        raise DataError(f"{path}: channel vectors differ in length ({detail})")
    names = tuple(sorted(vectors))
    return RawLog(source=str(path), format="mat", names=names,
                  data=np.column_stack([vectors[n] for n in names]))


def _expand_structs(variables: dict[str, object]) -> dict[str, object]:
    """Replace 1x1 MATLAB structs by their fields: named ``field`` when the file holds just
    that struct, else ``struct.field`` (reach those with ``ch("struct.field")``)."""
    structs = {k: v for k, v in variables.items()
               if isinstance(v, np.ndarray) and v.dtype.names and v.size == 1}
    if not structs:
        return variables
    out = {k: v for k, v in variables.items() if k not in structs}
    bare = len(variables) == 1
    for name, st in structs.items():
        rec = st.ravel()[0]
        for fld in st.dtype.names:
            out[fld if bare else f"{name}.{fld}"] = rec[fld]
    return out


