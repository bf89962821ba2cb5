"""``aoa-vs generate``: fly the scenarios' campaigns and write the Parquet dataset."""

from __future__ import annotations

import os

import click

from ..resources import AIRCRAFT_PATH_ENV


@click.command()
@click.argument("scenarios", nargs=-1, required=True, metavar="SCENARIO...")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=str),
              help="Dataset directory (OUT/regime=*/split=*/*.parquet + manifest.parquet).")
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
              help="No progress on stderr (the summary still goes to stdout).")
def generate(scenarios: tuple[str, ...], out: str, jobs: int | None, dask_address: str | None,
             force: bool, aircraft_dir: tuple[str, ...], quiet: bool) -> None:
    """Generate the flights of SCENARIO... into --out.

    A SCENARIO is a TOML file or the name of a shipped one (landing, takeoff, clean, demo, ...).
    Re-running the same command resumes: only missing or invalid flights are flown.
    """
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
        client = _dask_client(dask_address)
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


def _dask_client(address: str):  # noqa: ANN202 - distributed is an optional extra
    try:
        from distributed import Client
    except ImportError:
        from ..errors import ConfigError

        raise ConfigError("--dask needs the optional extra: pip install 'aoa-vs[dask]'"
                          ) from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        from ..errors import ConfigError

        raise ConfigError(f"--dask {address}: cannot connect ({exc})") from None
