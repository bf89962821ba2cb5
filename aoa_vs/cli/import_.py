"""``aoa-vs import``: external flight logs (CSV, ASCII, MATLAB, channel folders) to the
dataset contract."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..dataset import REGIMES, SPLITS
from ..errors import ConfigError


def parse_set(values: tuple[str, ...]) -> dict[str, float]:
    """``--set NAME=VALUE`` options as a dict (a name given twice is an error)."""
    out: dict[str, float] = {}
    for v in values:
        name, sep, text = v.partition("=")
        name = name.strip()
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not name or not math.isfinite(value):
            raise ConfigError(f"--set {v!r}: expected NAME=NUMBER, e.g. ramp_mass_kg=6700")
        if name in out:
            raise ConfigError(f"--set: {name!r} given twice")
        out[name] = value
    return out


def selection_line(source: str, sel: dict) -> str:
    """What the mapping's sample selection kept of one source, in one line."""
    share = sel["kept_s"] / sel["source_duration_s"] if sel["source_duration_s"] else 0.0
    line = (f"{source}: kept {sel['kept_s']:g} s of {sel['source_duration_s']:g} s "
            f"({share:.1%}) in {sel['parts_kept']} part(s) where {sel['where']}")
    if sel["parts_dropped"]:
        line += (f"; dropped {sel['parts_dropped']} part(s) shorter than "
                 f"{sel['min_duration_s']:g} s ({sel['dropped_s']:g} s)")
    return line


@click.command("import")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--mapping", "mapping", required=True, metavar="NAME|FILE",
              help="Mapping TOML: source channel and unit of every column; a file, or the "
                   "name of a shipped one (attas, citation).")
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
@click.option("--set", "set_values", multiple=True, metavar="NAME=VALUE",
              help="Value of a constant of the mapping's expressions (e.g. ramp_mass_kg=6700), "
                   "for every source; wins over the mapping. Repeatable.")
@click.option("--overwrite", is_flag=True,
              help="Replace existing flight files whose content differs.")
@click.option("--dry-run", is_flag=True,
              help="Read, map and check every log, print what would be imported, write nothing.")
def import_logs(sources: tuple[Path, ...], mapping: str, out: Path, regime: str, split: str,
                resample_hz: float | None, split_at_gaps: bool | None,
                set_values: tuple[str, ...], overwrite: bool, dry_run: bool) -> None:
    """Import flight logs SOURCE... (files, or folders of one file per channel) into the
    Parquet dataset OUT."""
    from ..ingest.importer import import_logs as run
    from ..resources import mapping_path

    constants = parse_set(set_values)
    done = run(sources, mapping_path(mapping), out, regime, split, resample_hz=resample_hz,
               split_at_gaps=split_at_gaps, overwrite=overwrite, dry_run=dry_run,
               constants=constants)
    said = set()
    for f in done:
        if f.selection is not None and f.source not in said:
            said.add(f.source)
            click.echo(selection_line(f.source, f.selection))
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
