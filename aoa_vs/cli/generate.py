"""``aoa-vs generate``: fly the scenarios' campaigns and write the Parquet dataset.

With ``--live SPLIT:INDEX`` it flies one flight of one scenario in real time (or ``--speed``
times faster) and sends its samples to ``--to`` as they are flown
(:mod:`aoa_vs.flightgen.live`; ``docs/onboard.md``, "The live loop").
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from typing import Any

import click

from ..resources import AIRCRAFT_PATH_ENV


class _Speed(click.ParamType):
    """A factor > 0, or ``max`` (as fast as the machine flies)."""

    name = "speed"

    def convert(self, value: Any, param: Any, ctx: Any) -> float:
        if isinstance(value, float):
            return value
        if str(value).strip().lower() == "max":
            return math.inf
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not (v > 0 and math.isfinite(v)):
            self.fail(f"expected a factor > 0 or max, got {value!r}", param, ctx)
        return v


@click.command()
@click.argument("scenarios", nargs=-1, required=True, metavar="SCENARIO...")
@click.option("--out", "out", default=None, type=click.Path(file_okay=False, path_type=str),
              help="Dataset directory (OUT/regime=*/split=*/*.parquet + manifest.parquet); "
                   "required without --live.")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Local worker processes [default: all cores].")
@click.option("--dask", "dask_address", default=None, metavar="ADDRESS",
              help="Run the flights on a Dask distributed scheduler (e.g. tcp://host:8786); "
                   "the workers write into --out, which they must all see.")
@click.option("--force", is_flag=True,
              help="Replace flights of another scenario found in OUT for the same regime.")
@click.option("--aircraft-dir", "aircraft_dir", multiple=True,
              type=click.Path(file_okay=False, exists=True),
              help=f"A folder of your own aircraft (<name>.toml + JSBSim model folders), "
                   f"searched before the shipped ones; repeatable. Also: ${AIRCRAFT_PATH_ENV}.")
@click.option("--quiet", is_flag=True,
              help="No progress on stderr (the summary still goes to stdout; with --live "
                   "the summary and lag warnings go to stderr).")
@click.option("--live", "live", default=None, metavar="SPLIT:INDEX",
              help="Fly this one flight of SCENARIO live instead of the campaign (e.g. "
                   "validation:3): its samples, those the campaign writes for it, go to --to "
                   "as they are flown.")
@click.option("--to", "to", default=None, metavar="-|udp://HOST:PORT",
              help="With --live: where the samples go: - (stdout, the default) or one UDP "
                   "datagram per line.")
@click.option("--speed", type=_Speed(), default=None, metavar="FACTOR|max",
              help="With --live: simulated seconds per wall-clock second [default: 1, real "
                   "time; max: as fast as the machine flies].")
def generate(scenarios: tuple[str, ...], out: str | None, jobs: int | None,
             dask_address: str | None, force: bool, aircraft_dir: tuple[str, ...], quiet: bool,
             live: str | None, to: str | None, speed: float | None) -> None:
    """Generate the flights of SCENARIO... into --out (or fly one of them --live).

    A SCENARIO is a TOML file or the name of a shipped one (landing, takeoff, clean, demo, ...).
    Re-running the same command resumes: only missing or invalid flights are flown.
    """
    if live is not None:
        given = [name for name, v in (("--out", out), ("--jobs", jobs),
                                      ("--dask", dask_address), ("--force", force)) if v]
        if given:
            raise click.UsageError(f"--live flies one flight to --to and writes no dataset: "
                                   f"drop {', '.join(given)}")
        _live(scenarios, live, to or "-", 1.0 if speed is None else speed, aircraft_dir, quiet)
        return
    if to is not None or speed is not None:
        raise click.UsageError("--to and --speed go with --live")
    if out is None:
        raise click.UsageError("Missing option '--out'.")
    from .. import progress
    from ..flightgen.campaign import check_scenarios, plan, run_campaign
    from ..flightgen.scenario import load_scenario
    from ..resources import aircraft_dirs, scenario_path

    loaded = [load_scenario(scenario_path(p)) for p in scenarios]
    dirs = aircraft_dirs(aircraft_dir)
    check_scenarios(loaded, dirs)
    n_tasks = len(plan(loaded, out, dirs))
    executor = None
    client = None
    if dask_address:
        from .executor import dask_client

        client = dask_client(dask_address)
        executor = client.get_executor()
    n_jobs = jobs or os.cpu_count() or 1
    where = f"Dask {dask_address}" if dask_address else f"{n_jobs} job(s)"
    if not quiet:
        click.echo(f"generating {n_tasks} flight(s) of {', '.join(s.name for s in loaded)} "
                   f"into {out} on {where}", err=True)
    try:
        with progress.bar(n_tasks, "generate", quiet=quiet) as bar:
            summary = run_campaign(loaded, out, jobs=n_jobs, executor=executor, force=force,
                                   progress=lambda _r: bar(), aircraft_dirs=dirs)
    finally:
        if client is not None:
            client.close()
    click.echo(
        f"flights: {summary.planned} planned, {summary.generated} generated, "
        f"{summary.skipped} already present; rejected and replaced: {summary.rejected}\n"
        f"wall time: {summary.wall_s:.1f} s; simulated: {summary.simulated_s:.0f} s; "
        f"realtime factor: {summary.realtime_factor:.0f}x\n"
        f"manifest: {summary.manifest}")


def _live(scenarios: tuple[str, ...], live: str, to: str, speed: float,
          aircraft_dir: tuple[str, ...], quiet: bool) -> None:
    """``--live``: every input checked before the pre-flight, then the flight, then a summary."""
    from ..flightgen.campaign import check_scenarios
    from ..flightgen.live import FlightRef, fly_live, live_task
    from ..flightgen.scenario import load_scenario
    from ..resources import aircraft_dirs, scenario_path

    if len(scenarios) != 1:
        raise click.UsageError(f"--live flies one flight of one SCENARIO, got {len(scenarios)}")
    try:
        ref = FlightRef.parse(live)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="'--live'") from None
    scenario = load_scenario(scenario_path(scenarios[0]))
    dirs = aircraft_dirs(aircraft_dir)
    check_scenarios([scenario], dirs)
    task = live_task(scenario, ref, dirs)
    sink = _sink(to)

    def say(message: str) -> None:
        click.echo(f"aoa-vs generate: {message}", err=True)

    def before(task: Any, extra: dict[str, Any]) -> None:
        if not quiet:
            f = extra.get("faults")
            fault = ("no fault" if not f else
                     f"fault {f['kind']} from {f['onset_s']:g} s ({f['size']:g} {f['size_unit']})")
            say(f"flying {task.flight_id} live (attempt {extra['attempt']}, "
                f"{task.duration_s:g} s, {fault}) to {to} at speed {_speed(speed)}")

    try:
        s = fly_live(task, sink.send, speed=speed, warn=say, before=before)
    finally:
        sink.close()
    if math.isfinite(s.speed):
        at = f" at t = {s.lag.max_at_s:.2f} s" if s.lag.max_s > 0 else ""
        paced = (f"paced: due {s.due_s:.2f} s at speed {_speed(s.speed)}, each sample "
                 f"{s.delay_s / s.speed:.2f} s after its time ({s.final_s:.2f} s flown past "
                 f"it before it is final); lag median {s.lag.quantile_s(0.5):.4f} s, 99 % "
                 f"{s.lag.quantile_s(0.99):.4f} s, max {s.lag.max_s:.3f} s{at}, {s.lag.late} "
                 f"sample(s) later than one period ({1e3 * s.lag.period_s:.3g} ms)")
    else:
        paced = f"unpaced; {s.final_s:.2f} s flown past a sample before it is final"
    say(f"live: {s.samples} samples x {s.columns} columns of {s.flight_id} sent to {to} in "
        f"{s.wall_s:.2f} s ({paced}); {s.measurements} measurement(s); equal to the batch "
        f"flight, bit for bit")


def _sink(to: str) -> Any:
    """Where ``--to`` sends the lines: stdout or UDP (errors name the option)."""
    from urllib.parse import urlsplit

    from ..errors import ConfigError

    if to == "-":
        return _Stdout()
    try:
        u = urlsplit(to)
        ok = u.scheme == "udp" and bool(u.hostname) and u.port is not None and not u.path
    except ValueError:  # a port out of range, a bad IPv6 literal
        ok = False
    if not ok:
        raise click.BadParameter(f"expected - or udp://HOST:PORT, got {to!r}",
                                 param_hint="'--to'")
    import socket

    try:
        family, _, _, _, addr = socket.getaddrinfo(u.hostname, u.port,
                                                   type=socket.SOCK_DGRAM)[0]
    except OSError as exc:
        raise ConfigError(f"--to {to}: cannot resolve {u.hostname} ({exc.strerror})") from None
    return _Udp(socket.socket(family, socket.SOCK_DGRAM), addr, to)


class _Stdout:
    """Lines to standard output, through a duplicate of file descriptor 1: JSBSim's chatter
    goes to the null device while it flies (campaign.quiet_native_stdout)."""

    def __init__(self) -> None:
        sys.stdout.flush()
        try:
            self._file = os.fdopen(os.dup(sys.stdout.fileno()), "w")
        except (AttributeError, OSError, ValueError):  # no real descriptor (captured in tests)
            self._file = sys.stdout
        self._lines = 0

    def send(self, line: str) -> None:
        try:
            self._file.write(line)
            self._file.flush()
        except BrokenPipeError:
            from ..errors import DataError

            raise DataError(f"--to -: the reader closed the stream after {self._lines} "
                            "line(s)") from None
        self._lines += 1

    def close(self) -> None:
        if self._file is not sys.stdout:
            with contextlib.suppress(BrokenPipeError):
                self._file.close()


class _Udp:
    """One datagram per line."""

    def __init__(self, sock: Any, addr: Any, to: str) -> None:
        self._sock, self._addr, self._to = sock, addr, to

    def send(self, line: str) -> None:
        try:
            self._sock.sendto(line.encode("ascii"), self._addr)
        except OSError as exc:
            from ..errors import DataError

            raise DataError(f"--to {self._to}: cannot send ({exc.strerror})") from None

    def close(self) -> None:
        self._sock.close()


def _speed(speed: float) -> str:
    return f"{speed:g}" if math.isfinite(speed) else "max"
