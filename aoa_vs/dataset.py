"""The flight-log file contract shared by every stage.

Layout (hive-partitioned, so pandas, polars, DuckDB and pyarrow read ``ROOT`` as one dataset)::

    ROOT/manifest.parquet                          one row per flight (conditions, status)
    ROOT/regime=<regime>/split=<split>/<flight_id>.parquet

A flight file has ``time_s`` first, then one column per signal whose name ends in its unit
(see :data:`UNIT_SUFFIXES`). :data:`REQUIRED_COLUMNS` must be present in every flight; the
other columns are optional extras. Each file carries its metadata as JSON under the schema
metadata key ``aoa_vs`` (see :class:`FlightMeta`); the sample rate there is authoritative.

Regimes are ``landing``, ``takeoff`` and ``clean``; splits are ``structure`` (phase (a)),
``estimation`` (phase (b), pooling) and ``validation`` (held out).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .errors import DataError, one_line
from .fileio import atomic_path

if TYPE_CHECKING:  # pandas is imported where a frame is built: numeric readers do without it
    import pandas as pd

SCHEMA_VERSION = 1
METADATA_KEY = b"aoa_vs"
MANIFEST_NAME = "manifest.parquet"
#: ``RecordBatch.to_tensor(null_to_nan=, row_major=)`` is there (pyarrow >= 16).
_ARROW_TENSOR = tuple(int(p) for p in pa.__version__.split(".")[:2]) >= (16, 0)

REGIMES = ("landing", "takeoff", "clean")
SPLITS = ("structure", "estimation", "validation")

#: The paper's seven virtual-sensor inputs (Table 1, u1..u7), in order.
PAPER_INPUTS = (
    "az_g",
    "ax_g",
    "qbar_psf",
    "tas_kt",
    "elevator_deg",
    "stabilizer_deg",
    "theta_deg",
)
#: The true aerodynamic AoA (JSBSim ``aero/alpha-deg``) and the measured vane AoA.
TARGET_COLUMNS = ("alpha_true_deg", "alpha_vane_deg")
REQUIRED_COLUMNS = ("time_s", *TARGET_COLUMNS, *PAPER_INPUTS)

#: Column-name suffix -> unit. Every signal column must end in one of these.
UNIT_SUFFIXES: dict[str, str] = {
    "_s": "s",
    "_deg": "deg",
    "_dps": "deg/s",
    "_g": "g",
    "_psf": "lbf/ft^2",
    "_kt": "kt",
    "_fps": "ft/s",
    "_ft": "ft",
    "_in": "in",
    "_lbs": "lbf",
    "_slugft2": "slug*ft^2",
    "_degc": "degC",
    "_mach": "1",
    "_norm": "1",
    "_pct": "%",
    "_bool": "1",
}

_SUFFIX_RE = re.compile("(" + "|".join(re.escape(s) for s in UNIT_SUFFIXES) + ")$")


def unit_of(column: str) -> str:
    """Return the unit a column name declares through its suffix.

    Raises :class:`DataError` for a name without a known unit suffix.
    """
    m = _SUFFIX_RE.search(column)
    if m is None:
        raise DataError(f"column {column!r} has no unit suffix (one of {sorted(UNIT_SUFFIXES)})")
    return UNIT_SUFFIXES[m.group(1)]


@dataclass(frozen=True)
class FlightMeta:
    """Metadata stored with every flight file (JSON under the ``aoa_vs`` schema key).

    Attributes
    ----------
    flight_id : str
        Unique within a dataset; the file's stem.
    regime : str
        One of :data:`REGIMES` (``landing``, ``takeoff``, ``clean``).
    split : str
        One of :data:`SPLITS` (``structure``, ``estimation``, ``validation``).
    sample_rate_hz : float
        The log's uniform rate (50 Hz for generated campaigns).
    aircraft : str
        The airframe's name (``rj90``, ``737``, ...) or the flight-test aircraft.
    seed : int or None
        The flight's seed (generated flights); ``None`` for imported logs.
    scenario : str or None
        The scenario's name.
    conditions : dict
        The drawn flight conditions (gross weight, CG, altitude, CAS, ISA deviation, wind,
        ...) with units in the key names.
    extra : dict
        Free-form: scenario, JSBSim version, measurement chain, injected faults, the source
        file of an imported log, ...
    schema_version : int
        :data:`SCHEMA_VERSION` of the writer.
    """

    flight_id: str
    regime: str
    split: str
    sample_rate_hz: float
    aircraft: str
    seed: int | None = None
    scenario: str | None = None
    conditions: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    def to_json(self, units: dict[str, str]) -> bytes:
        payload = {
            "schema_version": self.schema_version,
            "flight_id": self.flight_id,
            "regime": self.regime,
            "split": self.split,
            "sample_rate_hz": self.sample_rate_hz,
            "aircraft": self.aircraft,
            "seed": self.seed,
            "scenario": self.scenario,
            "conditions": self.conditions,
            "units": units,
            "extra": self.extra,
        }
        return json.dumps(payload, sort_keys=True, default=_json_default).encode("utf-8")

    @property
    def airframe(self) -> str:
        """The airframe (tail) the flight was flown on: ``extra["airframe"]`` where a log
        names it, else ``<aircraft>/<airframe seed>`` for a generated flight (the
        measurement chain's ``airframe_seed``, by default the scenario's seed: one campaign
        is one airframe, ``aoa_vs.flightgen.chain.installation``), else the aircraft (an
        imported log without a tail: all flights of the type are one airframe)."""
        if self.extra.get("airframe"):
            return str(self.extra["airframe"])
        chain = self.extra.get("chain")
        settings = chain.get("settings", {}) if isinstance(chain, dict) else {}
        seed = settings.get("airframe_seed") if isinstance(settings, dict) else None
        seed = self.seed if seed is None else seed
        return self.aircraft if seed is None else f"{self.aircraft}/{seed}"

    @classmethod
    def from_json(cls, raw: bytes, source: str) -> FlightMeta:
        try:
            d = json.loads(raw)
        except ValueError as exc:
            raise DataError(f"{source}: metadata is not valid JSON ({exc})") from None
        if d.get("schema_version") != SCHEMA_VERSION:
            raise DataError(
                f"{source}: flight schema version {d.get('schema_version')!r}, "
                f"this aoa-vs reads version {SCHEMA_VERSION}"
            )
        try:
            return cls(
                flight_id=d["flight_id"],
                regime=d["regime"],
                split=d["split"],
                sample_rate_hz=float(d["sample_rate_hz"]),
                aircraft=d["aircraft"],
                seed=d.get("seed"),
                scenario=d.get("scenario"),
                conditions=d.get("conditions", {}),
                extra=d.get("extra", {}),
            )
        except KeyError as exc:
            raise DataError(f"{source}: metadata lacks {exc.args[0]!r}") from None


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


@dataclass(frozen=True)
class Flight:
    """One flight log: its samples and its metadata.

    Attributes
    ----------
    data : pandas.DataFrame
        One row per sample, ``time_s`` first, every column's unit in its name suffix
        (``_deg``, ``_kt``, ``_g``, ...).
    meta : FlightMeta
        What the file's schema metadata holds.
    path : pathlib.Path or None
        The file it was read from (``None`` in memory); error messages name it.
    """

    data: pd.DataFrame
    meta: FlightMeta
    path: Path | None = None

    @property
    def flight_id(self) -> str:
        return self.meta.flight_id

    @property
    def regime(self) -> str:
        return self.meta.regime

    @property
    def split(self) -> str:
        return self.meta.split

    @property
    def source(self) -> str:
        """What error messages name: the file, or the flight id for in-memory flights."""
        return str(self.path) if self.path is not None else self.meta.flight_id

    def __len__(self) -> int:
        return len(self.data)


def flight_path(root: str | Path, regime: str, split: str, flight_id: str) -> Path:
    """Where a flight lives in the dataset under ``root``."""
    return Path(root) / f"regime={regime}" / f"split={split}" / f"{flight_id}.parquet"


def validate_frame(
    df: pd.DataFrame,
    source: str,
    *,
    sample_rate_hz: float | None = None,
    required: Sequence[str] = REQUIRED_COLUMNS,
) -> None:
    """Check a flight table against the contract; raise :class:`DataError` naming ``source``.

    Checks: ``time_s`` first, required columns present, unit suffixes, numeric dtypes, no
    NaN/inf, strictly increasing time and (if ``sample_rate_hz`` is given) a uniform step.
    """
    import pandas as pd

    names = list(df.columns)
    # The dtypes once (a column lookup per name costs more than the whole check).
    dtypes = dict(zip(names, df.dtypes, strict=True)) if df.columns.is_unique else None

    def non_numeric(c: str) -> str | None:
        dtype = dtypes[c] if dtypes is not None else df[c].dtype
        return None if pd.api.types.is_numeric_dtype(dtype) else str(dtype)

    _check_names(names, source, required, non_numeric)
    _check_values(names, df.to_numpy(dtype=float), source, sample_rate_hz)


def _check_names(names: Sequence[str], source: str, required: Sequence[str],
                 non_numeric: Any) -> None:
    """``time_s`` first, required present, unit suffixes; ``non_numeric(col)`` names a bad
    dtype (or returns None)."""
    if len(names) == 0 or names[0] != "time_s":
        raise DataError(f"{source}: first column must be 'time_s'")
    missing = [c for c in required if c not in names]
    if missing:
        raise DataError(f"{source}: missing column(s) {', '.join(missing)}")
    for col in names:
        unit_of_or_raise(col, source)
        dtype = non_numeric(col)
        if dtype is not None:
            raise DataError(f"{source}: column {col!r} is not numeric ({dtype})")


def _check_values(names: Sequence[str], values: np.ndarray, source: str,
                  sample_rate_hz: float | None) -> None:
    """No NaN/inf, strictly increasing ``time_s`` (column 0), uniform step at the rate."""
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(
            f"{source}: column {names[col]!r} has {int(bad[:, col].sum())} NaN/inf value(s),"
            f" first at time_s={values[row, 0]!r}"
        )
    t = values[:, 0]
    if len(t) < 2:
        raise DataError(f"{source}: flight has {len(t)} sample(s)")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        raise DataError(f"{source}: time_s is not strictly increasing at sample {i + 1}")
    if sample_rate_hz is not None:
        expected = 1.0 / sample_rate_hz
        gap = np.abs(dt - expected) > 1e-6 * max(1.0, float(t[-1]))
        if gap.any():
            i = int(np.argmax(gap))
            raise DataError(
                f"{source}: gap or irregular step at time_s={t[i]:.6g} "
                f"(step {dt[i]:.6g} s, expected {expected:.6g} s at {sample_rate_hz:g} Hz)"
            )


def unit_of_or_raise(column: str, source: str) -> str:
    try:
        return unit_of(column)
    except DataError as exc:
        raise DataError(f"{source}: {exc}") from None


def write_flight(
    path: str | Path,
    data: pd.DataFrame,
    meta: FlightMeta,
    *,
    required: Sequence[str] = REQUIRED_COLUMNS,
) -> Path:
    """Validate and write one flight atomically.

    The bytes depend only on ``data`` and ``meta`` (no timestamps), so the same flight always
    gives the same file.

    Parameters
    ----------
    path : str or path-like
        The Parquet file to write (replaced only when the new one is complete).
    data : pandas.DataFrame
        The samples; checked with :func:`validate_frame` first.
    meta : FlightMeta
        Stored as JSON in the schema metadata, with each column's unit.
    required : sequence of str
        Columns that must be present (default :data:`REQUIRED_COLUMNS`).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    DataError
        When ``data`` breaks the contract; nothing is written.
    """
    path = Path(path)
    validate_frame(data, str(path), sample_rate_hz=meta.sample_rate_hz, required=required)
    units = {c: unit_of(c) for c in data.columns}
    # Column by column, as Table.from_pandas converts them, without building the pandas
    # schema metadata that the next line replaces: the same table, a fraction of the time.
    table = pa.Table.from_arrays(_arrow_columns(data), names=[str(c) for c in data.columns],
                                 metadata={METADATA_KEY: meta.to_json(units)})
    # Encoded in memory and written at once: the file sink's page-by-page writes cost 15 %
    # more CPU (1.7 ms of a 100 s flight). The same bytes.
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd", use_dictionary=False)
    with atomic_path(path) as tmp:
        tmp.write_bytes(sink.getvalue())
    return path


def _arrow_columns(data: pd.DataFrame) -> list[pa.Array]:
    """The Arrow arrays of a validated frame's columns (no NaN: ``validate_frame``).

    A frame of one numeric NumPy dtype (every generated flight) is one block: its columns are
    taken as views of it, 20x cheaper than a Series per column (5 ms of a 100 s flight's write).
    Any other frame goes column by column as ``Table.from_pandas`` converts it. Same arrays.
    """
    dtypes = set(data.dtypes)
    dtype = dtypes.pop() if len(dtypes) == 1 else None
    if isinstance(dtype, np.dtype) and dtype.kind in "fiu":
        values = data.to_numpy()
        return [pa.array(values[:, i]) for i in range(values.shape[1])]
    return [pa.array(data.iloc[:, i], from_pandas=True) for i in range(data.shape[1])]


def read_meta(path: str | Path) -> FlightMeta:
    """Read only the metadata of a flight file."""
    with _open_flight(Path(path)) as (_, _, meta):
        return meta


def read_flight(
    path: str | Path,
    columns: Iterable[str] | None = None,
    *,
    required: Sequence[str] = REQUIRED_COLUMNS,
) -> Flight:
    """Read and validate one flight file.

    Parameters
    ----------
    path : str or path-like
        A flight file written by :func:`write_flight` (or ``aoa-vs import``).
    columns : iterable of str, optional
        Load only these (``time_s`` is always included); the contract check then covers the
        requested columns only.
    required : sequence of str
        Columns that must be present when ``columns`` is not given.

    Returns
    -------
    Flight

    Raises
    ------
    DataError
        Naming the file: not Parquet, no ``aoa_vs`` metadata, missing or unit-less columns,
        non-numeric or non-finite values, time not increasing at the metadata's rate.
    """
    path = Path(path)
    with _open_flight(path) as (pf, schema, meta):
        cols = None
        if columns is not None:
            cols = ["time_s", *[c for c in columns if c != "time_s"]]
            _check_present(cols, schema, path)
            required = cols
        if _is_float64_block(schema, cols):
            with _reading(path, "cannot read Parquet"):
                table = pf.read(columns=cols)
            df = _checked_frame(table, str(path), meta.sample_rate_hz, required)
            return Flight(data=df, meta=meta, path=path)
    # Other types, pandas metadata, repeated names: pyarrow's dataset reader and pandas.
    with _reading(path, "cannot read Parquet"):
        df = pq.read_table(path, columns=cols).to_pandas()
    validate_frame(df, str(path), sample_rate_hz=meta.sample_rate_hz, required=required)
    return Flight(data=df, meta=meta, path=path)


def _is_float64_block(schema: pa.Schema, cols: Sequence[str] | None) -> bool:
    """Whether ``cols`` of a file (all if ``None``) make one float64 block in pandas, which
    :func:`_checked_frame` builds from the file's own reader (every generated or imported
    flight): all float64, no name repeated in the file or in ``cols``, no pandas metadata
    (an index to restore).

    The file's reader skips the dataset ``pq.read_table`` builds around one file (1.5 ms of
    a 20 ms read); other files are read as before, which refuses a repeated name.
    """
    names = schema.names
    wanted = names if cols is None else cols
    if (len(set(names)) != len(names) or len(set(wanted)) != len(wanted)
            or schema.pandas_metadata is not None):
        return False
    types = dict(zip(names, schema.types, strict=True))
    return all(types[c] == pa.float64() for c in wanted)


def _checked_frame(table: pa.Table, source: str, sample_rate_hz: float,
                   required: Sequence[str]) -> pd.DataFrame:
    """The frame ``to_pandas`` makes of an all-float64 table (:func:`_is_float64_block`),
    checked as :func:`validate_frame` checks it, without the per-column work of either.

    The frame is one (columns, samples) block copied from the Arrow buffers, pandas' own
    layout (so its ``to_numpy`` is the same F-ordered view), a ``RangeIndex`` and
    ``Index(column names)``: equal to ``to_pandas``'s, bit for bit (a null would be its NaN,
    and is refused as one). The names are checked from the schema (every column is
    numeric), the values once on the block: the checks of :func:`validate_frame`, in its
    order, with its messages.
    """
    import pandas as pd

    names = table.column_names
    _check_names(names, source, required, lambda c: None)
    block = _float64_block(table)
    _check_values(names, block.T, source, sample_rate_hz)
    return pd.DataFrame(block.T, index=pd.RangeIndex(table.num_rows), columns=pd.Index(names),
                        copy=False)


@dataclass(frozen=True)
class ArrayFlight:
    """Some data columns of one flight as float64 arrays (a flight file read for them only).

    Accepted wherever a :class:`Flight` is by the identification code and the calibration's
    learning (its ``columns`` stand for the frame), for stages that need numbers only: no
    DataFrame is built, pandas is not imported.
    """

    meta: FlightMeta
    source: str
    columns: dict[str, np.ndarray]  # time_s first

    @property
    def flight_id(self) -> str:
        return self.meta.flight_id

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.columns.values()), ()))

    def __len__(self) -> int:
        return self.n_samples

    @classmethod
    def read(cls, path: str | Path, columns: Sequence[str]) -> ArrayFlight:
        """``columns`` (and ``time_s``) of a flight file, checked as :func:`read_columns`
        checks them."""
        meta, arrays = read_columns(path, columns)
        return cls(meta, str(path), arrays)

    @classmethod
    def view(cls, flight: Flight | ArrayFlight, columns: Iterable[str],
             replace: Mapping[str, np.ndarray] | None = None) -> ArrayFlight:
        """``time_s`` and those of ``columns`` the flight has, as float64 arrays shared with
        it (no copy of a wide frame), with the arrays of ``replace`` put in their place."""
        table, _ = flight_table(flight)
        names = [c for c in dict.fromkeys(["time_s", *columns]) if c in table]
        arrays = {c: np.asarray(table[c], dtype=float) for c in names}
        return cls(flight.meta, flight.source, {**arrays, **(replace or {})})


def flight_table(flight: Flight | ArrayFlight) -> tuple[Any, int]:
    """A flight's columns (its frame, or an :class:`ArrayFlight`'s column -> array) and its
    number of samples."""
    if isinstance(flight, ArrayFlight):
        return flight.columns, flight.n_samples
    return flight.data, len(flight.data)


def read_columns(path: str | Path, columns: Iterable[str]
                 ) -> tuple[FlightMeta, dict[str, np.ndarray]]:
    """Read some columns of one flight file as float64 arrays, without building a frame.

    For stages that only need numbers (the fit): one open of the file, only ``columns``
    (and ``time_s``) decoded, and the checks :func:`read_flight` makes on requested columns
    (presence, unit suffixes, numeric, finite, increasing time at the metadata's rate).
    Returns the metadata and ``{column: array}`` with ``time_s`` first (rows of one block).
    """
    path = Path(path)
    cols = ["time_s", *dict.fromkeys(c for c in columns if c != "time_s")]
    with _open_flight(path) as (pf, schema, meta):
        _check_present(cols, schema, path)
        types = dict(zip(schema.names, schema.types, strict=True))
        _check_names(cols, str(path), cols,
                     lambda c: None if _is_number(types[c]) else str(types[c]))
        with _reading(path, "cannot read Parquet"):
            table = pf.read(columns=cols, use_threads=False)  # a few columns: threads cost more
    if table.column_names != cols:  # the file repeats a name
        table = pa.Table.from_arrays([table.column(c) for c in cols], names=cols)
    block = _float64_block(table)
    _check_values(cols, block.T, str(path), meta.sample_rate_hz)
    return meta, dict(zip(cols, block, strict=True))


def _is_number(typ: pa.DataType) -> bool:
    """Whether :func:`_float64_block` reads an Arrow type (as pandas deems it numeric)."""
    return pa.types.is_integer(typ) or pa.types.is_floating(typ) or pa.types.is_boolean(typ)


@contextmanager
def _open_flight(path: Path) -> Iterator[tuple[pq.ParquetFile, pa.Schema, FlightMeta]]:
    """A flight file opened once for all a read needs: its reader, Arrow schema and metadata
    (the footer parsed once, the schema converted once: ``schema_arrow`` converts it anew
    at each call); closed on leaving.

    Raises :class:`DataError` naming the file: no such file, not readable Parquet, no
    ``aoa_vs`` metadata, bad metadata (:meth:`FlightMeta.from_json`).
    """
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    with _reading(path, "not a readable Parquet file"):
        pf = pq.ParquetFile(path)
        schema = pf.schema_arrow
    try:
        raw = (schema.metadata or {}).get(METADATA_KEY)
        if raw is None:
            raise DataError(f"{path}: not an aoa-vs flight file (no 'aoa_vs' schema metadata)")
        yield pf, schema, FlightMeta.from_json(raw, str(path))
    finally:
        pf.close()


def _check_present(cols: Sequence[str], schema: pa.Schema, path: Path) -> None:
    """Every requested column is in the file."""
    available = set(schema.names)
    missing = [c for c in cols if c not in available]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)}")


def _float64_block(table: pa.Table) -> np.ndarray:
    """A table's numeric columns as one (columns, samples) float64 array, nulls as NaN
    (booleans as 0/1), copied once from the Arrow buffers.

    pyarrow's own ``to_numpy`` imports pandas, half a second a numeric reader need not pay;
    one block is one allocation, and its transpose is checked with one ``isfinite``. An
    all-float64 table (every flight) is one column-major tensor that Arrow makes in one call
    (0.08 ms for a flight's 61 columns, a fifth of a copy per column from Python).
    """
    if table.num_rows and set(table.schema.types) == {pa.float64()} and _ARROW_TENSOR:
        (batch,) = table.combine_chunks().to_batches()
        return np.asarray(batch.to_tensor(null_to_nan=True, row_major=False)).T
    block = np.empty((table.num_columns, table.num_rows))
    for row, column in zip(block, table.columns, strict=True):
        start = 0
        for chunk in column.chunks:
            _put_chunk(row[start: start + len(chunk)], chunk)
            start += len(chunk)
    return block


def _put_chunk(out: np.ndarray, chunk: pa.Array) -> None:
    """Write one numeric Arrow chunk into ``out`` (its length) as float64, nulls as NaN."""
    n, off, typ = len(chunk), chunk.offset, chunk.type
    validity, data = chunk.buffers()[:2]
    if pa.types.is_boolean(typ):
        out[:] = np.unpackbits(np.frombuffer(data, np.uint8), bitorder="little")[off: off + n]
    else:
        kind = "f" if pa.types.is_floating(typ) else "i" if pa.types.is_signed_integer(typ) \
            else "u"
        width = typ.bit_width // 8
        out[:] = np.frombuffer(data, np.dtype(f"<{kind}{width}"), count=n, offset=off * width)
    if chunk.null_count:
        ok = np.unpackbits(np.frombuffer(validity, np.uint8), bitorder="little")
        out[ok[off: off + n] == 0] = np.nan


@contextmanager
def _reading(path: Path, problem: str) -> Iterator[None]:
    """An OS or Arrow failure in the block -> one-line :class:`DataError` naming ``path``."""
    try:
        yield
    except (OSError, pa.ArrowException) as exc:
        raise DataError(f"{path}: {problem} ({one_line(exc)})") from None


def list_flight_files(
    root: str | Path, regime: str | None = None, split: str | None = None
) -> list[Path]:
    """Flight files under ``root``, sorted, optionally filtered by regime and split.

    Raises :class:`DataError` if ``root`` is not a dataset directory.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root}: no such dataset directory")
    if regime is not None and regime not in REGIMES:
        raise DataError(f"unknown regime {regime!r} (one of {', '.join(REGIMES)})")
    if split is not None and split not in SPLITS:
        raise DataError(f"unknown split {split!r} (one of {', '.join(SPLITS)})")
    reg = f"regime={regime}" if regime else "regime=*"
    spl = f"split={split}" if split else "split=*"
    return sorted(p for p in root.glob(f"{reg}/{spl}/*.parquet") if not p.name.startswith("."))


def regimes_present(root: str | Path) -> list[str]:
    """Regimes that have at least one flight under ``root``.

    Parameters
    ----------
    root : str or path-like
        A dataset folder (``regime=<r>/split=<s>/<flight>.parquet``).

    Returns
    -------
    list of str
        In :data:`REGIMES` order.
    """
    found = {p.parent.parent.name.removeprefix("regime=") for p in list_flight_files(root)}
    return [r for r in REGIMES if r in found]


def load_flights(
    root: str | Path,
    regime: str | None = None,
    split: str | None = None,
    columns: Iterable[str] | None = None,
) -> list[Flight]:
    """Read every flight of a regime and split.

    Parameters
    ----------
    root : str or path-like
        A dataset folder.
    regime, split : str, optional
        Restrict to one regime and/or split (``None``: all).
    columns : iterable of str, optional
        Load only these columns (see :func:`read_flight`).

    Returns
    -------
    list of Flight
        Sorted by file name.
    """
    return list(read_flights(list_flight_files(root, regime, split), columns))


def read_flights(paths: Iterable[str | Path], columns: Iterable[str] | None = None
                 ) -> Iterator[Flight]:
    """:func:`read_flight` of each file, in order, read ahead on the threads of
    :func:`aoa_vs.threads.flight_map` (pyarrow's decoding releases the GIL); a file that
    cannot be read raises when its turn comes, as in a loop."""
    from .threads import flight_map

    cols = list(columns) if columns is not None else None
    with flight_map() as fmap:
        yield from fmap(lambda p: read_flight(p, cols), paths)


def write_manifest(root: str | Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write ``ROOT/manifest.parquet`` atomically from one dict per flight."""
    import pandas as pd

    path = Path(root) / MANIFEST_NAME
    df = pd.DataFrame(list(rows))
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False, compression="zstd")
    return path


def read_manifest(root: str | Path) -> pd.DataFrame:
    """Read ``ROOT/manifest.parquet``."""
    import pandas as pd

    path = Path(root) / MANIFEST_NAME
    if not path.is_file():
        raise DataError(f"{path}: no manifest (not a dataset written by aoa-vs?)")
    with _reading(path, "cannot read manifest"):
        return pd.read_parquet(path)
