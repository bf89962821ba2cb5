"""``aoa-vs export MODEL.json [--monitor monitor.json] --out DIR``: the sensor in C99."""

from __future__ import annotations

import click


def runtime_inputs(what: str):
    """MODEL, --monitor and --envelope, as export and stream take them."""

    def add(fn):
        fn = click.option("--envelope", type=click.Path(dir_okay=False), default=None,
                          help="Training envelope (a validate summary.json, or an envelope "
                               "JSON): flag the samples outside it.")(fn)
        fn = click.option("--monitor", "monitor", type=click.Path(dir_okay=False),
                          default=None, help=f"monitor.json of `aoa-vs monitor`: {what}")(fn)
        return click.argument("model", type=click.Path(dir_okay=False))(fn)

    return add


@click.command("export")
@runtime_inputs("export the vane monitor too.")
@click.option("--sensitivity/--no-sensitivity", default=True, show_default=True,
              help="Compute d alpha / d ln W of the weight columns (for in-flight "
                   "calibration).")
@click.option("--calibration/--no-calibration", "calibration", default=True, show_default=True,
              help="Export the model file's in-flight calibration, when it has one.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False),
              help="Directory for the C files (replaced only by a complete new export).")
def export(model, monitor, envelope, sensitivity, calibration, out) -> None:
    """Write dependency-free C99 of MODEL (and the monitor): builds with
    `cc -std=c99 -O2 *.c -lm -o aoa_vs_check`."""
    import json

    from ..export import export as write_export

    files = write_export(model, out, monitor, envelope=envelope, sensitivity=sensitivity,
                         calibration=calibration)
    man = json.loads(files["aoa_vs_export.json"])
    click.echo(f"{out}: {', '.join(sorted(files))}")
    click.echo(f"  model {man['model']['file']} ({man['model']['regime']}, "
               f"{man['model']['sample_rate_hz']:g} Hz, {man['model']['data_fingerprint']})")
    click.echo(f"  inputs: {', '.join(man['inputs'])}")
    if man["calibration"] is not None:
        c = man["calibration"]
        click.echo(f"  in-flight calibration: {c['window_s']:g} s window, reads "
                   f"{', '.join(c['columns'])}")
    click.echo(f"  build and check: cd {out} && cc -std=c99 -O2 *.c -lm -o aoa_vs_check && "
               "./aoa_vs_check < flight.csv")
