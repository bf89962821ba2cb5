"""``aoa-vs validate MODEL.json... DATA --out REPORT_DIR``: assess virtual sensors on flights."""

from __future__ import annotations

import time

import click

from ..errors import ConfigError
from .executor import dask_option, flight_executor, jobs_option


def _parse_extra(values: tuple[str, ...]) -> dict[str, str]:
    out: dict[str, str] = {}
    for v in values:
        label, sep, path = v.partition("=")
        if not sep or not label or not path:
            raise ConfigError(f"--extra {v!r}: expected LABEL=DIR, e.g. moderate=out/moderate")
        if label in out:
            raise ConfigError(f"--extra: label {label!r} given twice")
        out[label] = path
    return out


@click.command("validate")
@click.argument("models", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.argument("data", type=click.Path(file_okay=False))
@click.option("--out", "out", required=True, type=click.Path(file_okay=False),
              help="Report directory (replaced only by a complete new report).")
@click.option("--against", type=click.Choice(["true", "vane"]), default="true", show_default=True,
              help="Measure errors against the true aerodynamic AoA or the vane signal.")
@click.option("--extra", multiple=True, metavar="LABEL=DIR",
              help="Another data set assessed with the same models (extra rows), repeatable.")
@click.option("--label", default="main", show_default=True,
              help="Name of DATA in the report (e.g. 'light').")
@click.option("--baselines/--no-baselines", default=True, show_default=True,
              help="Fit and assess the baselines on the models' training flights.")
@click.option("--split", "splits", multiple=True,
              type=click.Choice(["structure", "estimation", "validation"]),
              help="Splits to assess, repeatable [default: estimation and validation].")
@click.option("--figures/--no-figures", default=True, show_default=True,
              help="Draw the report's figures (most of validate's time); the numbers (summary, "
                   "flights table, predictions) are the same without them.")
@jobs_option("fitting the baselines, running the flights and drawing the figures")
@dask_option("Fit the baselines and run the flights")
@click.option("--quiet", is_flag=True, help="No progress or notes on stderr.")
def validate(models, data, out, against, extra, label, baselines, splits, figures, jobs,
             dask_address, quiet) -> None:
    """Run each MODEL.json (one per regime) on its regime's flights in DATA; write a report."""
    from .. import progress
    from ..assess.assessment import VS, compute
    from ..assess.calibrated import VS_CAL
    from ..assess.inputs import DEFAULT_SPLITS, gather
    from ..assess.validate import write_report

    t0 = time.perf_counter()
    inputs = gather(list(models), data, against=against, extra_data=_parse_extra(extra),
                    splits=splits or DEFAULT_SPLITS, main_label=label)
    with flight_executor(jobs, dask_address) as pool:
        with progress.bar(len(inputs.flights), "validate", quiet=quiet) as bar:
            assessment = compute(inputs, baselines=baselines, progress=bar, executor=pool)
        summary = write_report(assessment, out, figures=figures, executor=pool)
    say = (lambda _m: None) if quiet else (lambda m: click.echo(m, err=True))
    say(f"errors against {summary['target_description']}")
    for row in summary["rows"]:
        if row["estimator"] not in (VS, VS_CAL):
            continue
        cal = " calibrated, after the window" if row["estimator"] == VS_CAL else ""
        click.echo(
            f"{row['dataset']:>10} {row['regime']:>8} {row['split']:>10}: "
            f"{row['n_flights']:3d} flights, max MSE {row['max_mean_abs_error_deg']:.3f} deg, "
            f"max PSE {row['max_peak_abs_error_deg']:.3f} deg{cal}"
        )
    for regime, c in summary.get("calibration", {}).get("per_regime", {}).items():
        say(f"calibration: {regime}: {c['calibrated']} of {c['validation_flights']} validation "
            f"flight(s) calibrated, {c['refused']} refused (alpha_vs_cal_deg NaN)")
    for regime, w in summary.get("weight_check", {}).items():
        det = "n/a" if w["detected_pct"] is None else f"{w['detected_pct']:.1f} %"
        say(f"weight check: {regime}: {det} of {w['gross_flights']} entered weights off by >= "
            f"{w['gross_pct']:g} % flagged within {w['delay_limit_s']:g} s, {w['false_flags']} "
            f"false flag(s) on {w['ordinary_flights']} ordinary flight(s)")
    for regime, env in summary.get("envelope", {}).items():
        outside = env.get("flights_outside") or []
        if outside:
            say(f"note: {regime}: {len(outside)} flight(s) more than "
                f"{env['report_fraction']:.0%} outside the training envelope "
                "(flights.parquet, envelope_outside_frac)")
    for note in summary["notes"]:
        say(f"note: {note}")
    say(f"report: {out}/report.html ({time.perf_counter() - t0:.1f} s)")
