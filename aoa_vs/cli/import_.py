"""``aoa-vs import``: external flight logs (CSV, ASCII, MATLAB) to the dataset contract."""

from __future__ import annotations

from pathlib import Path

import click

from ..dataset import REGIMES, SPLITS


@click.command("import")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--mapping", "mapping", required=True, type=click.Path(path_type=Path),
              help="Mapping TOML: source channel and unit of every column (mappings/*.toml).")
@click.option("--out", "out", required=True, type=click.Path(path_type=Path),
              help="Dataset directory to write into (created if absent).")
@click.option("--regime", required=True, type=click.Choice(REGIMES),
              help="Flight regime (configuration) of these logs.")
@click.option("--split", "split", required=True, type=click.Choice(SPLITS),
              help="Split the flights go to: structure, estimation or validation.")
@click.option("--resample-hz", type=float, default=None,
              help="Resample every flight to this rate (anti-aliased when down-sampling).")
@click.option("--split-at-gaps/--no-split-at-gaps", default=None,
              help="Import the parts of a log with time gaps as separate flights "
                   "(default: the mapping's split_at_gaps).")
@click.option("--overwrite", is_flag=True,
              help="Replace existing flight files whose content differs.")
@click.option("--dry-run", is_flag=True,
              help="Read, map and check every log, print what would be imported, write nothing.")
def import_logs(sources: tuple[Path, ...], mapping: Path, out: Path, regime: str, split: str,
                resample_hz: float | None, split_at_gaps: bool | None,
                overwrite: bool, dry_run: bool) -> None:
    """Import flight logs SOURCE... into the Parquet dataset OUT."""
    from ..ingest.importer import import_logs as run

    done = run(sources, mapping, out, regime, split, resample_hz=resample_hz,
               split_at_gaps=split_at_gaps, overwrite=overwrite, dry_run=dry_run)
    for f in done:
        lo, hi = f.alpha_range_deg
        click.echo(f"{f.flight_id}: {f.n_samples} samples at {f.sample_rate_hz:g} Hz "
                   f"({f.duration_s:g} s, AoA {lo:.1f} to {hi:.1f} deg) from {f.source}, "
                   f"{f.status} -> {f.path}")
    if dry_run:
        click.echo(f"checked {len(done)} flight(s) from {len(sources)} file(s); nothing written")
        return
    written = sum(f.status != "unchanged" for f in done)
    click.echo(f"imported {len(done)} flight(s) from {len(sources)} file(s) into {out} "
               f"(regime={regime}, split={split}; {written} written, "
               f"{len(done) - written} unchanged)")
