"""Import external flight logs into the :mod:`aoa_vs.dataset` layout (``aoa-vs import``).

Every source is read, mapped, converted and checked before anything is written, so a bad file
leaves the output untouched. Flights are then written through :func:`aoa_vs.dataset.write_flight`
(to a staging directory inside ``out``, renamed into place) and the manifest is updated.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import dataset
from ..dataset import REGIMES, REQUIRED_COLUMNS, SPLITS, Flight, FlightMeta, unit_of
from ..errors import AoaVsError, ConfigError, DataError
from . import checks
from .expr import CONSTANTS
from .mapping import ColumnSpec, FileMapping, Mapping, load_mapping
from .readers import RawLog, read_log
from .resample import lowpass, resample_columns
from .units import convert, get_unit


@dataclass(frozen=True)
class ImportedFlight:
    """What :func:`import_logs` did with one flight."""

    flight_id: str
    path: Path
    source: str
    n_samples: int
    sample_rate_hz: float
    status: str  # "written", "unchanged", "replaced" or "checked" (dry run)
    duration_s: float = 0.0
    alpha_range_deg: tuple[float, float] = (0.0, 0.0)


def import_logs(
    sources: Iterable[str | os.PathLike],
    mapping: Mapping | str | os.PathLike,
    out: str | os.PathLike,
    regime: str,
    split: str,
    *,
    resample_hz: float | None = None,
    split_at_gaps: bool | None = None,
    overwrite: bool = False,
    dry_run: bool = False,
) -> list[ImportedFlight]:
    """Convert flight logs to contract Parquet flights under ``out`` and update its manifest.

    ``mapping`` is a :class:`Mapping` or the path of a mapping TOML file. ``resample_hz``
    resamples every flight to that rate (otherwise the rate is the source's own, which must be
    uniform). ``split_at_gaps`` (default: the mapping's setting) turns a time gap into a split
    into numbered flights instead of an error. An existing flight file is left alone if the new
    one would be identical, and replaced only with ``overwrite``. ``dry_run`` reads, maps and
    checks everything but writes nothing (status ``"checked"``).
    """
    if regime not in REGIMES:
        raise ConfigError(f"unknown regime {regime!r} (one of {', '.join(REGIMES)})")
    if split not in SPLITS:
        raise ConfigError(f"unknown split {split!r} (one of {', '.join(SPLITS)})")
    if not isinstance(mapping, Mapping):
        mapping = load_mapping(mapping)
    paths = [Path(s) for s in sources]
    if not paths:
        raise ConfigError("no source files given")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DataError(f"{out}: exists and is not a directory")

    flights: list[Flight] = []
    origin: dict[str, Path] = {}
    for path in paths:
        for flight in build_flights(path, mapping, regime, split, resample_hz=resample_hz,
                                    split_at_gaps=split_at_gaps):
            if flight.flight_id in origin:
                raise DataError(f"{path}: flight id {flight.flight_id!r} also comes from "
                                f"{origin[flight.flight_id]}; set flight_id in an override")
            origin[flight.flight_id] = path
            flights.append(flight)
    if dry_run:
        return [_result(f, dataset.flight_path(out, f.regime, f.split, f.flight_id), "checked")
                for f in flights]
    return _write(flights, out, overwrite)


def build_flights(
    path: str | os.PathLike,
    mapping: Mapping,
    regime: str,
    split: str,
    *,
    resample_hz: float | None = None,
    split_at_gaps: bool | None = None,
) -> list[Flight]:
    """Read, map, convert and check one source file; return its flight(s), not yet written."""
    path = Path(path)
    fm = mapping.resolve(path.name)
    raw = read_log(path, fm.source)
    source = str(path)
    columns, specs = map_columns(raw, fm)
    describe = _describer(specs, raw)
    t = columns["time_s"]
    checks.check_finite(columns, t, source, describe)
    checks.check_time(t, source)
    step = checks.sample_step(t)
    gaps = checks.find_gaps(t, step)
    do_split = fm.split_at_gaps if split_at_gaps is None else split_at_gaps
    if len(gaps) and not do_split:
        i = int(gaps[0])
        raise DataError(f"{source}: time gap of {t[i + 1] - t[i]:.6g} s after {t[i]:.6g} s "
                        f"({len(gaps)} gap(s)); set split_at_gaps = true in the mapping "
                        "(--split-at-gaps) to import each part as a flight")
    bounds = [0, *(int(i) + 1 for i in gaps), len(t)]
    parts = [(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    flights = []
    for k, (a, b) in enumerate(parts, start=1):
        fid = fm.flight_id if len(parts) == 1 else f"{fm.flight_id}_part{k}"
        where = source if len(parts) == 1 else f"{source} (part {k}, {t[a]:.6g} s..)"
        seg = {c: x[a:b] for c, x in columns.items()}
        data, timing = _on_uniform_grid(seg, step, resample_hz, where)
        for col, spec in specs.items():
            if spec.lowpass_hz is not None:
                data[col] = lowpass(data[col], spec.lowpass_hz, timing["sample_rate_hz"],
                                    order=spec.lowpass_order, zero_phase=spec.zero_phase,
                                    source=where, column=col)
        expected = {c for c, s in specs.items() if s.varies}
        checks.check_varies(data, expected, where, describe)
        checks.check_magnitudes(data, where, describe,
                                {c: s.range for c, s in specs.items() if s.range})
        if fm.checks["consistency"]:
            checks.check_consistency(data, where, describe)
        extra = _extra(raw, fm, mapping, specs, path, sha, timing, (k, len(parts)), data)
        meta = FlightMeta(flight_id=fid, regime=regime, split=split,
                          sample_rate_hz=timing["sample_rate_hz"], aircraft=mapping.aircraft,
                          seed=None, scenario=None, conditions=dict(fm.conditions), extra=extra)
        flights.append(Flight(data=_frame(data, specs), meta=meta))
    return flights


def map_columns(raw: RawLog, fm: FileMapping) -> tuple[dict[str, np.ndarray],
                                                        dict[str, ColumnSpec]]:
    """Evaluate every column of the mapping on ``raw`` and convert it to its contract unit.

    Optional columns whose channels the file lacks are left out.
    """
    columns: dict[str, np.ndarray] = {}
    specs: dict[str, ColumnSpec] = {}
    for name, spec in fm.columns.items():
        refs = [spec.channel] if spec.expr is None else [
            r for r in spec.expr.channels if raw.has(r) or r not in CONSTANTS]
        missing = [r for r in refs if not raw.has(r)]
        if missing and spec.optional:
            continue
        try:
            if spec.expr is not None:
                values = spec.expr.evaluate(raw.channel, raw.has)
            else:
                values = raw.channel(spec.channel)
        except DataError as exc:
            raise DataError(f"{exc} (needed for column {name!r})") from None
        values = np.broadcast_to(np.asarray(values, dtype=float), (raw.data.shape[0],))
        columns[name] = convert(values, spec.unit, unit_of(name))
        specs[name] = spec
    return columns, specs


def _describer(specs: dict[str, ColumnSpec], raw: RawLog):
    def describe(col: str) -> str:
        spec = specs.get(col)
        if spec is None:
            return ""
        src = raw.name_of(spec.channel) if spec.expr is None else spec.expr.text
        return f"from {src} in {spec.unit}"

    return describe


def _on_uniform_grid(seg: dict[str, np.ndarray], step: float, resample_hz: float | None,
                     where: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    t = seg["time_s"]
    if len(t) < 2:
        raise DataError(f"{where}: only {len(t)} sample(s)")
    if resample_hz is not None:
        others = {c: x for c, x in seg.items() if c != "time_s"}
        grid, res, record = resample_columns(t, others, float(resample_hz), where)
        return {"time_s": grid, **res}, {"sample_rate_hz": float(resample_hz),
                                         "resampled": record}
    jitter = checks.check_uniform(t, step, where)
    rate = float(f"{1.0 / step:.9g}")
    # Snap to the nominal grid: the contract's time step is exact, source jitter is recorded.
    grid = t[0] + np.arange(len(t)) / rate
    return {**seg, "time_s": grid}, {"sample_rate_hz": rate, "resampled": None,
                                     "time_jitter_max_s": jitter}


def _frame(data: dict[str, np.ndarray], specs: dict[str, ColumnSpec]) -> pd.DataFrame:
    order = [*REQUIRED_COLUMNS, *(c for c in specs if c not in REQUIRED_COLUMNS)]
    return pd.DataFrame({c: np.ascontiguousarray(data[c], dtype=float) for c in order})


def _extra(raw: RawLog, fm: FileMapping, mapping: Mapping, specs: dict[str, ColumnSpec],
           path: Path, sha: str, timing: dict[str, Any], part: tuple[int, int],
           data: dict[str, np.ndarray]) -> dict[str, Any]:
    t = data["time_s"]
    extra: dict[str, Any] = {
        "imported": True,
        "source_file": path.name,
        "source_sha256": sha,
        "source_format": raw.format,
        "source_time_range_s": [float(t[0]), float(t[-1])],
        "part": list(part),
        "mapping": {"name": mapping.name, "sha256": mapping.sha256,
                    "overrides": list(fm.overrides)},
        "columns": {c: s.describe() for c, s in specs.items()},
        "skipped_optional_columns": sorted(set(fm.columns) - set(specs)),
        **{k: v for k, v in timing.items() if k != "sample_rate_hz"},
    }
    if raw.header_units is not None:
        header = dict(zip(raw.names, raw.header_units, strict=True))
        extra["header_units"] = header
        extra["header_unit_overridden"] = _header_disagreements(header, specs, raw)
    if raw.preamble:
        extra["preamble"] = list(raw.preamble[:5])
    return extra


def _header_disagreements(header: dict[str, str], specs: dict[str, ColumnSpec], raw: RawLog
                          ) -> dict[str, dict[str, str]]:
    """Columns whose mapping unit differs from the file's unit line (the mapping wins; this
    records that it did, e.g. ATTAS angles stored in rad under a DEG header)."""
    out = {}
    for col, spec in specs.items():
        if spec.expr is not None:
            continue
        name = raw.name_of(spec.channel)
        try:
            declared = get_unit(header.get(name, "")).name
        except ConfigError:
            continue  # a unit spelling the table does not know: nothing to compare
        if declared != spec.unit:
            out[col] = {"channel": name, "header": header[name], "mapping": spec.unit}
    return out


def _write(flights: Sequence[Flight], out: Path, overwrite: bool) -> list[ImportedFlight]:
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".import.", suffix=".tmp", dir=out))
    try:
        planned = []
        for f in flights:
            staged = dataset.write_flight(stage / f"{f.flight_id}.parquet", f.data, f.meta)
            target = dataset.flight_path(out, f.regime, f.split, f.flight_id)
            status = "written"
            if target.exists():
                if target.read_bytes() == staged.read_bytes():
                    status = "unchanged"
                elif not overwrite:
                    raise DataError(f"{target}: exists with other content (from "
                                    f"{f.meta.extra['source_file']}); use --overwrite to "
                                    "replace it")
                else:
                    status = "replaced"
            planned.append((f, staged, target, status))
        done = []
        for f, staged, target, status in planned:
            if status != "unchanged":
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(staged, target)
            done.append(_result(f, target, status))
        _update_manifest(out, flights)
        return done
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _result(f: Flight, path: Path, status: str) -> ImportedFlight:
    t = f.data["time_s"]
    return ImportedFlight(flight_id=f.flight_id, path=path, source=f.meta.extra["source_file"],
                          n_samples=len(f), sample_rate_hz=f.meta.sample_rate_hz, status=status,
                          duration_s=float(t.iloc[-1] - t.iloc[0]),
                          alpha_range_deg=(float(f.data["alpha_vane_deg"].min()),
                                           float(f.data["alpha_vane_deg"].max())))


def _update_manifest(out: Path, flights: Sequence[Flight]) -> None:
    rows = [_manifest_row(f) for f in flights]
    new_ids = {r["flight_id"] for r in rows}
    try:
        old = dataset.read_manifest(out)
    except AoaVsError:
        old = pd.DataFrame()
    keep = (old[~old["flight_id"].isin(new_ids)].to_dict("records")
            if "flight_id" in old.columns else [])
    merged = sorted([*keep, *rows], key=lambda r: (str(r.get("regime")), str(r.get("split")),
                                                   str(r["flight_id"])))
    dataset.write_manifest(out, merged)


def _manifest_row(f: Flight) -> dict[str, Any]:
    t = f.data["time_s"].to_numpy()
    return {
        "flight_id": f.flight_id,
        "regime": f.regime,
        "split": f.split,
        "status": "imported",
        "aircraft": f.meta.aircraft,
        "source_file": f.meta.extra["source_file"],
        "sample_rate_hz": f.meta.sample_rate_hz,
        "n_samples": len(f),
        "duration_s": float(t[-1] - t[0]),
        "alpha_min_deg": float(f.data["alpha_vane_deg"].min()),
        "alpha_max_deg": float(f.data["alpha_vane_deg"].max()),
        "tas_mean_kt": float(f.data["tas_kt"].mean()),
    }
