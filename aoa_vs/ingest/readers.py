"""Readers for external flight logs: CSV, whitespace-separated ASCII, MATLAB ``.mat`` v5, and
folders with one file per channel.

Each returns a :class:`RawLog`: a samples x channels float array with channel names (from the
file's header line, the ``.mat`` variable names, the mapping's ``channel_names``, or the file
names of a channel folder) and, where the file has one, the header's unit line. Nothing is
converted here.

A channel folder (:func:`read_channel_folder`) holds one text file per channel, one value per
line, the channel's name as the file name with any extension (``vane_AOA.csv``, ``time.txt``,
``elevator_dte``). Rules, so that nothing is picked silently:

- every file is a channel, except hidden files (``.*``) and files matching the mapping's
  ``source.ignore`` globs; a file that is not one number per line, or a sub-folder, is an error
  naming it (list it in ``source.ignore`` if it is not a channel);
- two files of the same channel name (``elevator_dte.txt`` and ``elevator_dte``) are read once
  if their values are identical (recorded in the flight metadata), an error naming both if not;
- every channel has the same number of samples, else an error naming the odd file(s).
"""

from __future__ import annotations

import csv
import difflib
import fnmatch
import hashlib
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
    #: what the reader noticed and resolved by a documented rule (duplicate files, ...)
    notes: tuple[str, ...] = field(default_factory=tuple)

    def index(self, ref: str | int) -> int | None:
        """Column index of a channel given by name or 1-based position, or None.

        A name matches exactly, else case-insensitively if exactly one channel matches that
        way (deliveries mix ``GPS_long`` and ``Gps_lat``); two such matches are an error.
        """
        if isinstance(ref, int):
            return ref - 1 if 1 <= ref <= len(self.names) else None
        try:
            return self.names.index(ref)
        except ValueError:
            pass
        folded = [j for j, n in enumerate(self.names) if n.casefold() == str(ref).casefold()]
        if len(folded) > 1:
            raise DataError(f"{self.source}: channel {ref!r} matches "
                            f"{', '.join(self.names[j] for j in folded)} but none exactly")
        return folded[0] if folded else None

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
    """The reader to use: ``options.format`` unless ``auto``, else ``channels`` for a folder
    and from the suffix for a file."""
    if options.format != "auto":
        return options.format
    if path.is_dir():
        return "channels"
    fmt = _SUFFIX_FORMAT.get(path.suffix.lower())
    if fmt is None:
        raise DataError(f"{path}: cannot tell the format from suffix {path.suffix!r}; set "
                        "source.format in the mapping (csv, ascii or mat)")
    return fmt


def read_log(path: str | Path, options: SourceOptions | None = None) -> RawLog:
    """Read one flight log with the reader its format calls for."""
    options = options or SourceOptions()
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such file or folder")
    fmt = detect_format(path, options)
    if (fmt == "channels") != path.is_dir():
        raise DataError(f"{path}: source.format {fmt!r} needs a "
                        f"{'folder of channel files' if fmt == 'channels' else 'file'}")
    if fmt == "channels":
        return read_channel_folder(path, options)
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




def channel_files(folder: Path, options: SourceOptions) -> tuple[list[Path], list[str]]:
    """The channel files of a folder (sorted by name) and the names of the files skipped as
    hidden or by ``source.ignore``."""
    files, skipped = [], []
    for p in sorted(folder.iterdir(), key=lambda p: p.name):
        if p.name.startswith(".") or any(fnmatch.fnmatchcase(p.name, g) for g in options.ignore):
            skipped.append(p.name)
        elif p.is_dir():
            raise DataError(f"{p}: a folder inside the channel folder {folder} (give the flight "
                            "folders themselves, or list it in source.ignore)")
        else:
            files.append(p)
    if not files:
        raise DataError(f"{folder}: no channel files")
    return files, skipped


def read_channel_folder(folder: Path, options: SourceOptions) -> RawLog:
    """Read a folder of one-channel text files (the rules are in the module docstring)."""
    files, skipped = channel_files(folder, options)
    values: dict[str, np.ndarray] = {}
    origin: dict[str, Path] = {}
    notes = [f"skipped {', '.join(skipped)}"] if skipped else []
    for p in files:
        x = _read_channel_file(p, options)
        name = Path(p.name).stem
        if name in values:
            first = origin[name]
            if len(x) != len(values[name]) or not np.array_equal(x, values[name],
                                                                  equal_nan=True):
                raise DataError(f"{folder}: {first.name} and {p.name} are both channel "
                                f"{name!r} with different values; list the wrong one in "
                                "source.ignore")
            notes.append(f"{p.name} repeats {first.name} (identical values, read once)")
            continue
        values[name], origin[name] = x, p
    lengths = {n: len(x) for n, x in values.items()}
    counts = np.bincount(list(lengths.values()))
    n = int(np.argmax(counts))  # the length most channels have
    odd = sorted(origin[k].name for k, v in lengths.items() if v != n)
    if odd:
        detail = ", ".join(f"{f} ({lengths[Path(f).stem]})" for f in odd[:5])
        raise DataError(f"{folder}: channel files differ in length: {detail} against {n} "
                        "samples in the others (list a file that is not needed in "
                        "source.ignore)")
    names = tuple(values)
    return RawLog(source=str(folder), format="channels", names=names,
                  data=np.column_stack([values[k] for k in names]), notes=tuple(notes))


def _read_channel_file(path: Path, options: SourceOptions) -> np.ndarray:
    hint = "a channel file holds one value per line; list it in source.ignore if it is not a " \
        "channel"
    try:
        text = _read_text(path, options.encoding)
        lines = text.splitlines()
        first = next((i for i, line in enumerate(lines) if line.strip()), None)
        if first is None:
            raise DataError(f"{path}: empty")
        data = _parse_fast(text, first, 1, "ascii", ",")
        if data is None:
            data = _parse_slow(lines, first, 1, "ascii", ",", str(path))
    except DataError as exc:
        raise DataError(f"{exc} ({hint})") from None
    return data[:, 0]


def source_sha256(path: Path, options: SourceOptions) -> str:
    """SHA-256 of a log file, or of a channel folder's channel files (names and bytes)."""
    if not path.is_dir():
        return hashlib.sha256(path.read_bytes()).hexdigest()
    h = hashlib.sha256()
    for p in channel_files(path, options)[0]:
        h.update(p.name.encode() + b"\0" + hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()
