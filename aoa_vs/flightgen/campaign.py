"""Campaigns: every flight of every split of one or more scenarios, written as a dataset.

Each flight is an independent task (scenario, split, index) that runs in any process: it draws
attempt 0, 1, ... of its conditions until one flies inside the envelope, writes the Parquet
file under a temporary name and renames it (:func:`aoa_vs.dataset.write_flight`), and records
the rejected attempts with their reasons in the file's metadata. Hence:

* the bytes of a flight depend only on the scenario and its (split, index): same output with
  1 or N jobs, a local pool or a Dask cluster, in any completion order;
* a killed run leaves complete files and ignorable ``.*.tmp`` leftovers; running the same
  command again keeps every valid file of the same scenario and flies only the rest;
* ``OUT/manifest.parquet`` is rebuilt from the files' metadata at the end of every run, also
  one that failed or was interrupted (one row per attempt: ``status`` ``ok`` or ``rejected``
  with the ``reason``; ``invalid`` for an unreadable file), so it matches what is on disk.

An output directory that holds flights of the same regime from another scenario (different
name or content hash) or of another version of its aircraft (the description file and the
project's JSBSim model: :func:`~aoa_vs.flightgen.airframe.airframe_sha256`) is refused unless
``force=True``, which deletes those flights first.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import jsbsim

from ..dataset import (
    MANIFEST_NAME,
    FlightMeta,
    flight_path,
    list_flight_files,
    read_flight,
    read_manifest,
    read_meta,
    write_flight,
    write_manifest,
)
from ..errors import ConfigError, DataError, TrimError
from ..threads import blas_threads, requested_threads, reuse_freed_memory
from . import weight_entry
from .airframe import Airframe, find_airframe, load_airframe
from .conditions import check_conditions, draw_flight
from .faults import manifest_columns
from .flight import effective_regime, fly
from .scenario import Scenario


@dataclass(frozen=True)
class FlightTask:
    """One flight to produce: where it goes and what it is."""

    scenario: Scenario
    split: str
    index: int
    duration_s: float
    root: str
    #: The aircraft description file, resolved where the campaign was planned (a worker has
    #: neither the user's ``--aircraft-dir`` nor necessarily the same environment).
    airframe_file: str = ""
    #: Its :attr:`Airframe.sha256` when the campaign was planned: hashed once per campaign,
    #: compared with a kept flight's, and the key of the worker's loaded airframe.
    aircraft_sha256: str = ""

    @property
    def flight_id(self) -> str:
        return flight_id(self.scenario, self.split, self.index)

    @property
    def path(self) -> Path:
        return flight_path(self.root, self.scenario.regime, self.split, self.flight_id)


@dataclass(frozen=True)
class TaskResult:
    flight_id: str
    rejected: int
    simulated_s: float
    wall_s: float
    skipped: bool = False
    cpu_s: float = 0.0
    #: The written file's manifest rows, keyed by its path under the root (POSIX), as
    #: :func:`manifest_rows` would read them back: the worker's metadata, not a re-read of
    #: the file by the campaign's process at the end (serial work after the pool).
    written: tuple[str, tuple[dict[str, Any], ...]] | None = field(default=None, repr=False)


@dataclass(frozen=True)
class CampaignSummary:
    """What :func:`run_campaign` did: flight counts, simulated and wall time, the manifest."""

    planned: int
    generated: int
    skipped: int
    rejected: int
    simulated_s: float
    wall_s: float
    #: CPU seconds the flights took in their workers (load-independent cost).
    cpu_s: float
    manifest: Path

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second of this run."""
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("inf")


def flight_id(scenario: Scenario, split: str, index: int) -> str:
    return f"{scenario.name}-{split}-{index:04d}"


def plan(scenarios: Sequence[Scenario], root: str | Path,
         aircraft_dirs: Sequence[Path] | None = None) -> list[FlightTask]:
    """All flights of all splits of ``scenarios``, in a fixed order.

    ``aircraft_dirs``: where the aircraft are looked up (default
    :func:`aoa_vs.resources.aircraft_dirs`).
    """
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"scenario name {dup[0]!r} given twice")
    regimes = [s.regime for s in scenarios]
    for s in scenarios:
        if regimes.count(s.regime) > 1:
            raise ConfigError(f"{s.source}: two scenarios for regime {s.regime!r} cannot share "
                              "one output directory (the regime partition would mix them)")
    files = {s.aircraft: str(find_airframe(s.aircraft, aircraft_dirs)) for s in scenarios}
    sha = {name: load_airframe(file).sha256 for name, file in files.items()}
    return [FlightTask(s, split, i, spec.duration_s, str(root), files[s.aircraft],
                       sha[s.aircraft])
            for s in scenarios for split, spec in s.splits.items() for i in range(spec.flights)]


# --- one task (runs in a worker) ----------------------------------------------------------

_AIRFRAMES: dict[tuple[str, str], Airframe] = {}


def _airframe(name_or_file: str, sha256: str = "") -> Airframe:
    """The aircraft a task flies, loaded once per process and version: keyed by its planned
    hash, so a long-lived worker does not fly a description edited since it loaded it."""
    key = (name_or_file, sha256)
    if key not in _AIRFRAMES:
        af = load_airframe(name_or_file)
        _AIRFRAMES[key] = _AIRFRAMES[name_or_file, af.sha256] = af
    return _AIRFRAMES[key]


#: What a kept flight must share with the run that would fly it (its metadata ``extra`` key,
#: also a manifest column) -> why a flight that differs is stale (:func:`stale`).
_STALE = {
    "scenario_hash": "flights of another version of scenario {sc.name!r}",
    "aircraft_sha256": ("flights of another version of aircraft {sc.aircraft!r} (its "
                        "description file or JSBSim model)"),
    "jsbsim_version": "flights of JSBSim {have} (this is {want})",
}


def versions(scenario: Scenario, aircraft_sha256: str | None) -> dict[str, str]:
    """What a kept flight's metadata and manifest row must hold to be kept: the scenario's
    digest, the aircraft's hash (``None``: not checked) and the JSBSim version (an upgrade
    changes every aircraft, the stock models' files included)."""
    want = {"scenario_hash": scenario.digest, "aircraft_sha256": aircraft_sha256,
            "jsbsim_version": jsbsim.__version__}
    return {k: v for k, v in want.items() if v is not None}


def stale(extra: Mapping[str, Any], want: Mapping[str, str], scenario: Scenario) -> str:
    """Why a flight whose metadata is ``extra`` is not of the :func:`versions` ``want`` (''
    if it is)."""
    for key, value in want.items():
        if extra.get(key) != value:
            return _STALE[key].format(sc=scenario, have=extra.get(key), want=value)
    return ""


def existing_is_valid(task: FlightTask) -> bool:
    """True if the task's file exists, reads and validates, and comes from this scenario,
    this version of its aircraft and this JSBSim (:func:`versions`)."""
    path = task.path
    if not path.is_file():
        return False
    try:
        meta = read_meta(path)
        if meta.flight_id != task.flight_id or stale(
                meta.extra, versions(task.scenario, task.aircraft_sha256), task.scenario):
            return False
        read_flight(path)
    except DataError:
        return False
    return True


def run_task(task: FlightTask) -> TaskResult:
    """Produce one flight (or keep a valid existing one); raise if every attempt is rejected."""
    # A flight allocates and drops the same few MB as the one before (the log, the frame, the
    # Parquet buffer): kept for reuse instead of page-faulted anew (aoa_vs.threads).
    reuse_freed_memory()
    # Single-threaded BLAS (aoa_vs.threads): parallelism belongs to the flights.
    with blas_threads(requested_threads()):
        return _run_task(task)


def _run_task(task: FlightTask) -> TaskResult:
    c0 = time.process_time()
    if existing_is_valid(task):
        return TaskResult(task.flight_id, 0, 0.0, 0.0, skipped=True)
    sc = task.scenario
    af = _airframe(task.airframe_file or sc.aircraft, task.aircraft_sha256)
    reg = effective_regime(af, sc)
    rejected: list[dict[str, Any]] = []
    simulated = wall = 0.0
    for attempt in range(sc.simulation.max_attempts):
        draw = draw_flight(sc, reg, task.split, task.index, attempt)
        with quiet_native_stdout():
            res = fly(sc, af, draw, task.duration_s, task.flight_id)
        simulated += res.simulated_s
        wall += res.wall_s
        if res.ok:
            assert res.meta is not None and res.frame is not None
            meta = replace(res.meta, extra={**res.meta.extra, "rejected_attempts": rejected,
                                            "duration_s": task.duration_s})
            write_flight(task.path, res.frame, meta)
            return TaskResult(task.flight_id, len(rejected), simulated, wall,
                              cpu_s=time.process_time() - c0, written=_written(task, meta))
        rejected.append({"attempt": attempt, "reason": res.reason, **draw.conditions(),
                         "seeds": draw.seeds()})
    last = rejected[-1]["reason"]
    # Trim failures keep their type; envelope exceedances mean the scenario's ranges or pilot
    # programme do not fit the aircraft.
    error = TrimError if last.startswith("trim: ") else ConfigError
    raise error(f"{sc.source}: flight {task.flight_id}: all {sc.simulation.max_attempts} "
                f"attempts rejected; last: {last}")


def _written(task: FlightTask, meta: FlightMeta) -> tuple[str, tuple[dict[str, Any], ...]]:
    """(path under the root, manifest rows) of the flight just written with ``meta``.

    The rows come from the metadata's JSON round trip, which is what :func:`read_meta` of
    the file gives (the units it also stores are not part of :class:`FlightMeta`).
    """
    rel = task.path.relative_to(task.root)
    as_read = FlightMeta.from_json(meta.to_json({}), str(task.path))
    return rel.as_posix(), tuple(_rows(as_read, rel))


_QUIET_LOCK = threading.Lock()
_quiet_depth = 0
_quiet_saved: tuple[int, int, Any] | None = None


@contextlib.contextmanager
def quiet_native_stdout() -> Iterator[None]:
    """Silence JSBSim's chatter (banner, 'Sorry, ... not trimmable') on stdout.

    It writes to file descriptor 1 from C++ or through Python's ``sys.stdout``: both go to the
    null device while any flight is being flown. Reference-counted under a lock, so threads
    (e.g. a threaded Dask worker) flying at once restore the real stdout only when the last
    one leaves.
    """
    global _quiet_depth, _quiet_saved
    with _QUIET_LOCK:
        if _quiet_depth == 0:
            with contextlib.suppress(AttributeError, OSError, ValueError):
                sys.stdout.flush()
            saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            _quiet_saved = (saved, devnull, sys.stdout)
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - closed on the last exit
        _quiet_depth += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _quiet_depth -= 1
            if _quiet_depth == 0 and _quiet_saved is not None:
                saved, devnull, py_stdout = _quiet_saved
                sys.stdout.close()
                sys.stdout = py_stdout
                os.dup2(saved, 1)
                os.close(saved)
                os.close(devnull)
                _quiet_saved = None


# --- the campaign -------------------------------------------------------------------------


def check_scenarios(scenarios: Sequence[Scenario],
                    aircraft_dirs: Sequence[Path] | None = None) -> None:
    """Fail early on an unknown aircraft or regime, or a bad configuration override."""
    for sc in scenarios:
        try:
            af = load_airframe(sc.aircraft, aircraft_dirs)
            check_conditions(sc, effective_regime(af, sc))
        except ConfigError as exc:
            raise ConfigError(f"{sc.source}: {exc}") from None


def check_output(scenarios: Sequence[Scenario], tasks: Sequence[FlightTask], root: str | Path,
                 force: bool) -> list[Path]:
    """Refuse (or, with ``force``, delete) files in our regimes that the plan does not own.

    That is: flights of another scenario, of another version of the same scenario or of its
    aircraft (files written before flights recorded the aircraft's hash count as another
    version), beyond the current split sizes, or unreadable files under names the plan does
    not use. Unreadable files under planned names are ours and get regenerated. Returns the
    files deleted.
    """
    root = Path(root)
    if not root.exists():
        return []
    if not root.is_dir():
        raise DataError(f"{root}: exists and is not a directory")
    planned = {t.path: t for t in tasks}
    sha = {t.scenario.name: t.aircraft_sha256 for t in tasks}
    deleted: list[Path] = []
    for sc in scenarios:
        part = root / f"regime={sc.regime}"
        if not part.is_dir():
            continue
        for tmp in part.glob("split=*/.*.tmp"):
            tmp.unlink(missing_ok=True)
        for path in list_flight_files(root, sc.regime):
            problem = _foreign(path, sc, path in planned, versions(sc, sha.get(sc.name)))
            if not problem:
                continue
            if not force:
                raise ConfigError(
                    f"{root}: regime={sc.regime} holds {problem} ({path.name}); refusing to "
                    f"mix it with {sc.source} (use --force to replace it)")
            path.unlink()
            deleted.append(path)
    return deleted


def _foreign(path: Path, sc: Scenario, is_planned: bool, want: Mapping[str, str]) -> str:
    """Why ``path`` does not belong to scenario ``sc`` of the :func:`versions` ``want`` (''
    if it does)."""
    try:
        meta = read_meta(path)
    except DataError:
        return "" if is_planned else "an unreadable file"
    if meta.scenario != sc.name:
        return f"flights of scenario {meta.scenario!r}"
    problem = stale(meta.extra, want, sc)
    if problem or is_planned:
        return problem
    return "a flight beyond the scenario's split sizes"


def manifest_rows(root: str | Path,
                  known: Mapping[str, Sequence[dict[str, Any]]] | None = None
                  ) -> list[dict[str, Any]]:
    """One row per attempt of every flight under ``root``, from the files' metadata.

    ``known``: rows of files this run wrote, by path under ``root`` (:attr:`TaskResult.written`),
    taken instead of reading those files back; every other file on disk is read.
    """
    known = known or {}
    rows: list[dict[str, Any]] = []
    for path in list_flight_files(root):
        rel = path.relative_to(root)
        if rel.as_posix() in known:
            rows.extend(known[rel.as_posix()])
            continue
        try:
            meta = read_meta(path)
        except DataError as exc:  # listed, not dropped: the next run of its scenario redoes it
            rows.append({"flight_id": path.stem, "regime": rel.parts[0].removeprefix("regime="),
                         "split": rel.parts[1].removeprefix("split="), "status": "invalid",
                         "reason": str(exc), "path": rel.as_posix()})
            continue
        rows.extend(_rows(meta, rel))
    return rows


def _rows(meta: FlightMeta, rel: Path) -> list[dict[str, Any]]:
    ex = meta.extra
    base = {"flight_id": meta.flight_id, "scenario": meta.scenario,
            "scenario_hash": ex.get("scenario_hash"), "aircraft": meta.aircraft,
            "aircraft_sha256": ex.get("aircraft_sha256"),
            "jsbsim_version": ex.get("jsbsim_version"),
            "regime": meta.regime, "split": meta.split, "index": ex.get("index"),
            "duration_s": ex.get("duration_s")}
    rows = []
    for rej in ex.get("rejected_attempts", []):
        rej = dict(rej)
        seeds = rej.pop("seeds", {})
        rows.append({**base, "attempt": rej.pop("attempt"), "status": "rejected",
                     "reason": rej.pop("reason"), "path": "", **rej,
                     "turbulence_seed": seeds.get("turbulence")})
    rows.append({**base, "attempt": ex.get("attempt"), "status": "ok", "reason": "",
                 "path": rel.as_posix(), **meta.conditions,
                 "turbulence_seed": ex.get("seeds", {}).get("turbulence"),
                 **ex.get("summary", {}), **manifest_columns(ex),
                 **weight_entry.manifest_columns(ex)})
    return rows


def campaign_flown(scenarios: Sequence[Scenario], root: str | Path,
                   aircraft_dirs: Sequence[Path] | None = None) -> bool:
    """Does ``root``'s manifest list every flight the campaign plans, of this version of its
    scenario and aircraft? For callers that keep a campaign without running it (a quick
    check, no file read but the manifest).

    A campaign stopped by a flight it could not fly keeps its manifest of the flights it did;
    flights of an edited scenario or aircraft are stale: neither is a campaign to keep.
    """
    root = Path(root)
    if not (root / MANIFEST_NAME).is_file():
        return False
    rows = read_manifest(root)
    # no columns: a campaign whose first flight failed; a missing version column: a manifest
    # written before the manifest recorded it
    ok = rows[rows["status"] == "ok"] if "status" in rows else rows
    keys = ("flight_id", *_STALE)
    have = set(zip(*(ok.get(c, [None] * len(ok)) for c in keys), strict=True))
    return all((t.flight_id, *versions(t.scenario, t.aircraft_sha256).values()) in have
               for t in plan(scenarios, root, aircraft_dirs))


def run_campaign(scenarios: Sequence[Scenario], root: str | Path, *, jobs: int = 1,
                 executor: cf.Executor | None = None, force: bool = False,
                 progress: Callable[[TaskResult], None] | None = None,
                 aircraft_dirs: Sequence[Path] | None = None) -> CampaignSummary:
    """Generate every missing flight of ``scenarios`` under ``root`` and write the manifest.

    Parameters
    ----------
    scenarios : sequence of Scenario
        At most one per regime.
    root : str or path-like
        The dataset folder; flights already there are kept unless ``force``.
    jobs : int
        Worker processes; ``1`` without an executor runs in this process.
    executor : concurrent.futures.Executor, optional
        E.g. a Dask ``distributed.Client.get_executor()``; takes precedence over ``jobs``.
    force : bool
        Regenerate flights that exist.
    progress : callable, optional
        Called with each finished flight's :class:`TaskResult`.
    aircraft_dirs : sequence of pathlib.Path, optional
        Where the aircraft are looked up (default :func:`aoa_vs.resources.aircraft_dirs`).

    Returns
    -------
    CampaignSummary

    Raises
    ------
    ConfigError
        Before any flight, for scenarios that cannot be flown (unknown aircraft, duplicate
        names) or an output that would overwrite another campaign.
    """
    t0 = time.perf_counter()
    root = Path(root)
    check_scenarios(scenarios, aircraft_dirs)
    tasks = plan(scenarios, root, aircraft_dirs)
    check_output(scenarios, tasks, root, force)
    root.mkdir(parents=True, exist_ok=True)
    results: list[TaskResult] = []

    def done(r: TaskResult) -> None:
        results.append(r)
        if progress is not None:
            progress(r)

    try:
        if executor is None and jobs <= 1:
            for task in tasks:
                done(run_task(task))
        elif executor is not None:
            _drain(executor, tasks, done)
        else:
            with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
                _drain(pool, tasks, done)
    finally:
        # Also after an error or Ctrl-C: the manifest then lists what is on disk.
        written = dict(r.written for r in results if r.written is not None)
        manifest = write_manifest(root, manifest_rows(root, written))
    generated = [r for r in results if not r.skipped]
    return CampaignSummary(
        planned=len(tasks), generated=len(generated), skipped=len(results) - len(generated),
        rejected=sum(r.rejected for r in generated),
        simulated_s=sum(r.simulated_s for r in generated),
        wall_s=time.perf_counter() - t0,
        cpu_s=sum(r.cpu_s for r in generated),
        manifest=manifest,
    )


def _drain(executor: cf.Executor, tasks: Sequence[FlightTask],
           done: Callable[[TaskResult], None]) -> None:
    # Longest flights first (stable: plan order among equals), so that the last flights to
    # finish are short ones and the workers run out of work together; the bytes of a flight
    # do not depend on when it is flown.
    futures = [executor.submit(run_task, t) for t in sorted(tasks, key=_by_length)]
    try:
        for fut in cf.as_completed(futures):
            done(fut.result())
    except BaseException:
        for f in futures:
            f.cancel()
        raise


def _by_length(task: FlightTask) -> float:
    return -task.duration_s
