"""Import external flight logs into the :mod:`aoa_vs.dataset` layout (``aoa-vs import``).

Every source is read, mapped, converted and checked before anything is written, so a bad file
leaves the output untouched. Flights are then written through :func:`aoa_vs.dataset.write_flight`
(to a staging directory inside ``out``, renamed into place) and the manifest is updated.

A source is a log file or a folder of channel files. Where the mapping selects samples
(``[select]``), each contiguous selected run (split at time gaps where allowed) of at least
``min_duration_s`` becomes a flight; :attr:`ImportedFlight.selection` says how much was kept.
"""

from __future__ import annotations

import math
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
from .readers import RawLog, read_log, source_sha256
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
    #: what the mapping's sample selection kept of the source (None without ``[select]``)
    selection: dict[str, Any] | None = None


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
    constants: dict[str, float] | None = None,
) -> list[ImportedFlight]:
    """Convert flight logs to contract Parquet flights under ``out`` and update its manifest.

    ``mapping`` is a :class:`Mapping` or the path of a mapping TOML file. ``constants`` give
    values to the mapping's constants (``--set NAME=VALUE``), winning over the mapping's own
    for every source. ``resample_hz``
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
    constants = check_constants(constants or {}, mapping)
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
                                    split_at_gaps=split_at_gaps, constants=constants):
            if flight.flight_id in origin:
                raise DataError(f"{path}: flight id {flight.flight_id!r} also comes from "
                                f"{origin[flight.flight_id]}; set flight_id in an override")
            origin[flight.flight_id] = path
            flights.append(flight)
    if dry_run:
        return [_result(f, dataset.flight_path(out, f.regime, f.split, f.flight_id), "checked")
                for f in flights]
    return _write(flights, out, overwrite)


def check_constants(values: dict[str, float], mapping: Mapping) -> dict[str, float]:
    """``--set`` values checked against the mapping: names it uses, finite numbers."""
    from .expr import CONSTANTS

    known = mapping.constant_names()
    for name, value in values.items():
        if name in CONSTANTS:
            raise ConfigError(f"--set {name}: {name!r} is a built-in constant")
        if name not in known:
            declared = sorted(mapping.constant_names(declared_only=True))
            hint = f" (its constants: {', '.join(declared)})" if declared else ""
            raise ConfigError(f"--set {name}: the mapping {mapping.source} uses no constant "
                              f"{name!r}{hint}")
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise ConfigError(f"--set {name}: value must be a finite number, got {value!r}")
    return {k: float(v) for k, v in values.items()}


def build_flights(
    path: str | os.PathLike,
    mapping: Mapping,
    regime: str,
    split: str,
    *,
    resample_hz: float | None = None,
    split_at_gaps: bool | None = None,
    constants: dict[str, float] | None = None,
) -> list[Flight]:
    """Read, map, convert and check one source (a file or a channel folder); return its
    flight(s), not yet written."""
    path = Path(path)
    fm = mapping.resolve(path.name)
    if constants:
        fm = fm.with_constants(constants, "--set")
    source = str(path)
    _check_constants_given(fm, source)
    raw = read_log(path, fm.source)
    columns, specs = map_columns(raw, fm)
    describe = _describer(specs, raw)
    t = columns["time_s"]
    checks.check_finite({"time_s": t}, t, source, describe)
    checks.check_time(t, source)
    step = checks.sample_step(t)
    gaps = checks.find_gaps(t, step)
    keep = _selected(raw, fm)
    do_split = fm.split_at_gaps if split_at_gaps is None else split_at_gaps
    inner = [int(g) for g in gaps if keep[g] and keep[g + 1]]  # gaps inside selected samples
    if inner and not do_split:
        i = inner[0]
        raise DataError(f"{source}: time gap of {t[i + 1] - t[i]:.6g} s after {t[i]:.6g} s "
                        f"({len(inner)} gap(s)); set split_at_gaps = true in the mapping "
                        "(--split-at-gaps) to import each part as a flight")
    runs = _runs(keep, gaps)
    parts, selection = _kept_parts(runs, keep, step, fm, source)
    sha = source_sha256(path, fm.source)
    flights = []
    for k, (a, b) in enumerate(parts, start=1):
        fid = fm.flight_id if len(parts) == 1 else f"{fm.flight_id}_part{k}"
        where = source if len(parts) == 1 else f"{source} (part {k}, {t[a]:.6g} s..)"
        seg = {c: x[a:b] for c, x in columns.items()}
        checks.check_finite(seg, seg["time_s"], where, describe)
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
        if selection is not None:
            extra["selection"] = selection
        meta = FlightMeta(flight_id=fid, regime=regime, split=split,
                          sample_rate_hz=timing["sample_rate_hz"], aircraft=mapping.aircraft,
                          seed=None, scenario=None, conditions=dict(fm.conditions), extra=extra)
        flights.append(Flight(data=_frame(data, specs), meta=meta))
    return flights


def _check_constants_given(fm: FileMapping, source: str) -> None:
    """A declared constant without a value that a required column or the selection reads is an
    error before the log is read."""
    needed = [s.expr for s in fm.columns.values() if s.expr is not None and not s.optional]
    if fm.select is not None:
        needed.append(fm.select.where)
    for expr in needed:
        for ref in expr.channels:
            c = fm.constants.get(ref) if isinstance(ref, str) else None
            if c is not None and c.value is None:
                raise DataError(_missing_constant(c.name, c.description, source))


def _missing_constant(name: str, description: str | None, source: str) -> str:
    what = f" ({description})" if description else ""
    return (f"{source}: constant {name!r}{what} has no value for this log; give it with "
            f"--set {name}=VALUE or in an override of the mapping")


def _resolver(raw: RawLog, fm: FileMapping):
    """(lookup, has) for expressions: channels of the log, then the mapping's constants."""
    values = {n: c.value for n, c in fm.constants.items()}

    def has(ref) -> bool:
        return raw.has(ref) or ref in values

    def lookup(ref):
        if ref in values:
            if raw.has(ref):
                raise DataError(f"{raw.source}: {ref!r} is both a channel of the log and a "
                                f"constant ({fm.constants[ref].origin}); rename the constant")
            if values[ref] is None:
                raise DataError(_missing_constant(ref, fm.constants[ref].description,
                                                  raw.source))
            return values[ref]
        if isinstance(ref, str) and not raw.has(ref):
            try:
                raw.channel(ref)
            except DataError as exc:
                raise DataError(f"{exc} and no constant of that name (a constant comes from "
                                f"the mapping's [constants] or --set {ref}=VALUE)") from None
        return raw.channel(ref)

    return lookup, has


def _selected(raw: RawLog, fm: FileMapping) -> np.ndarray:
    """Boolean mask of the samples the mapping's ``[select]`` keeps (all without one)."""
    n = raw.data.shape[0]
    if fm.select is None:
        return np.ones(n, dtype=bool)
    lookup, has = _resolver(raw, fm)
    try:
        mask = fm.select.where.evaluate(lookup, has)
    except DataError as exc:
        raise DataError(f"{exc} (needed for select.where)") from None
    return np.broadcast_to(mask, (n,)).copy()


def _runs(keep: np.ndarray, gaps: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of kept samples, cut at the time gaps."""
    edges = np.diff(np.concatenate([[0], keep.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    cuts = [int(g) + 1 for g in gaps]
    runs = []
    for a, b in zip(starts, stops, strict=True):
        inner = [c for c in cuts if a < c < b]
        bounds = [int(a), *inner, int(b)]
        runs += list(zip(bounds[:-1], bounds[1:], strict=True))
    return runs


def _kept_parts(runs: list[tuple[int, int]], keep: np.ndarray, step: float, fm: FileMapping,
                source: str) -> tuple[list[tuple[int, int]], dict[str, Any] | None]:
    """The runs long enough to be flights, and what the selection kept (None without one)."""
    minimum = fm.select.min_duration_s if fm.select is not None else 0.0
    # durations count samples (each stands for one step), so 10 Hz x 600 samples is 60 s
    long_enough = [(a, b) for a, b in runs if b - a >= 2 and (b - a) * step >= minimum - 1e-9]
    if fm.select is None:
        return runs, None
    dropped = [(a, b) for a, b in runs if (a, b) not in long_enough]
    n = len(keep)
    sel = {"where": fm.select.where.text, "min_duration_s": minimum,
           "source_duration_s": round(n * step, 6),
           "selected_s": round(int(keep.sum()) * step, 6),
           "kept_s": round(sum(b - a for a, b in long_enough) * step, 6),
           "parts_kept": len(long_enough), "parts_dropped": len(dropped),
           "dropped_s": round(sum(b - a for a, b in dropped) * step, 6)}
    if not long_enough:
        raise DataError(f"{source}: select.where {fm.select.where.text!r} keeps no part of at "
                        f"least {minimum:g} s (selected {sel['selected_s']:g} s of "
                        f"{sel['source_duration_s']:g} s in {len(runs)} part(s))")
    return long_enough, sel


def map_columns(raw: RawLog, fm: FileMapping) -> tuple[dict[str, np.ndarray],
                                                        dict[str, ColumnSpec]]:
    """Evaluate every column of the mapping on ``raw`` and convert it to its contract unit.

    Optional columns whose channels (or constants) the log lacks are left out. Where the log
    has no time channel, ``source.sample_rate_hz`` gives the time (0 at the first sample);
    where it has one, the rate must agree with it.
    """
    lookup, has = _resolver(raw, fm)
    n = raw.data.shape[0]
    columns: dict[str, np.ndarray] = {}
    specs: dict[str, ColumnSpec] = {}
    for name, spec in fm.columns.items():
        refs = [spec.channel] if spec.expr is None else [
            r for r in spec.expr.channels if has(r) or r not in CONSTANTS]
        missing = [r for r in refs if not has(r)]
        if missing and spec.optional:
            continue
        if name == "time_s" and missing and fm.source.sample_rate_hz is not None:
            columns[name] = np.arange(n) / fm.source.sample_rate_hz
            specs[name] = spec
            continue
        try:
            if spec.expr is not None:
                values = spec.expr.evaluate(lookup, has)
            else:
                values = raw.channel(spec.channel)
        except DataError as exc:
            hint = ""
            if name == "time_s":
                hint = "; a log without a time channel needs source.sample_rate_hz"
            raise DataError(f"{exc} (needed for column {name!r}{hint})") from None
        values = np.broadcast_to(np.asarray(values, dtype=float), (n,))
        columns[name] = convert(values, spec.unit, unit_of(name))
        specs[name] = spec
    rate = fm.source.sample_rate_hz
    if rate is not None and "time_s" in columns and n > 1:
        step = checks.sample_step(columns["time_s"])
        if abs(step * rate - 1.0) > 1e-3:
            raise DataError(f"{raw.source}: time channel steps {step:.6g} s, but the mapping's "
                            f"source.sample_rate_hz is {rate:g} Hz")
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
    if "time_s" in specs and not raw.has(specs["time_s"].channel or ""):
        extra["time_from"] = f"source.sample_rate_hz = {fm.source.sample_rate_hz:g} Hz, 0 s " \
                             "at the first sample (the log has no time channel)"
    used = {r for s in specs.values()
            for r in ((s.channel,) if s.expr is None else s.expr.channels)}
    constants = {n: {"value": c.value, "from": c.origin} for n, c in sorted(fm.constants.items())
                 if n in used and c.value is not None}
    if constants:
        extra["constants"] = constants
    case = {str(r): raw.name_of(r) for r in sorted(used, key=str)
            if isinstance(r, str) and raw.has(r) and raw.name_of(r) != r}
    if case:
        extra["channels_matched_by_case"] = case
    if raw.notes:
        extra["source_notes"] = list(raw.notes)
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
                                           float(f.data["alpha_vane_deg"].max())),
                          selection=f.meta.extra.get("selection"))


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
