"""``aoa-vs monitor MODEL.json DATA --out DIR``: the vane fault monitor on a dataset."""

from __future__ import annotations

import time

import click

from ..monitor.detector import MonitorConfig
from .executor import dask_option, flight_executor, jobs_option

_D = MonitorConfig()


@click.command("monitor")
@click.argument("model", type=click.Path(dir_okay=False))
@click.argument("data", type=click.Path(file_okay=False))
@click.option("--out", "out", required=True, type=click.Path(file_okay=False),
              help="Report directory (replaced only by a complete new report).")
@click.option("--calibration", type=click.Path(file_okay=False), default=None,
              help="Dataset whose fault-free flights calibrate the monitor [default: DATA].")
@click.option("--calibration-split", "cal_splits", multiple=True,
              default=("structure", "estimation"), show_default=True,
              help="Split(s) of the calibration dataset to use (repeatable).")
@click.option("--split", "splits", multiple=True, default=("validation",), show_default=True,
              help="Split(s) of DATA to monitor (repeatable).")
@click.option("--far-per-hour", type=float, default=_D.far_per_hour, show_default=True,
              help="Target false alarms per flight hour (all tests together).")
@click.option("--bias-deg", type=float, default=_D.bias_deg, show_default=True,
              help="Residual shift the mean test is tuned for (uncalibrated sensor: the "
                   "calibration window, or the whole flight without in-flight calibration).")
@click.option("--bias-calibrated-deg", type=float, default=_D.bias_calibrated_deg,
              show_default=True,
              help="Residual shift the mean test is tuned for once the in-flight "
                   "calibration has frozen (after its window).")
@click.option("--centre-window/--no-centre-window", default=_D.centre_window, show_default=True,
              help="In the calibration window, test the residual about its running mean (the "
                   "per-flight offset the calibration removes at the window's end).")
@click.option("--variance-ratio", type=float, default=_D.variance_ratio, show_default=True,
              help="Residual standard-deviation increase the variance test is tuned for.")
@click.option("--inflation", default="auto", show_default=True,
              help="Factor (>= 1) on the calibrated innovation standard deviation, 'auto' "
                   "(extreme value, for the mean and the variance test each: the Gumbel quantile "
                   "of the calibration flights' silencing factors at the test's share of the "
                   "design per-flight false-alarm probability, >= 1) or "
                   "'silent' (the smallest that keeps every calibration flight free of alarms).")
@click.option("--calibration-residuals", "residuals", type=click.Choice(["cv", "in-sample"]),
              default="cv", show_default=True,
              help="Calibrate on out-of-fold residuals of the model's training flights (refit "
                   "with its terms on the other folds) or on the fitted model's own.")
@click.option("--folds", type=click.IntRange(min=2), default=5, show_default=True,
              help="Folds of the training flights for --calibration-residuals cv.")
@click.option("--in-flight-calibration/--no-in-flight-calibration", "in_flight", default=True,
              show_default=True,
              help="With a model that carries a calibration entry: monitor against the "
                   "in-flight calibrated sensor (docs/calibration.md).")
@click.option("--figures/--no-figures", default=True, show_default=True)
@jobs_option("monitoring the flights")
@dask_option("Monitor the flights")
@click.option("--quiet", is_flag=True, help="No progress on stderr.")
def monitor(model, data, out, calibration, cal_splits, splits, far_per_hour, bias_deg,
            bias_calibrated_deg, centre_window, variance_ratio, inflation, residuals, folds,
            in_flight, figures, jobs, dask_address, quiet) -> None:
    """Detect vane faults in DATA with MODEL's virtual sensor; write alarms and statistics."""
    from .. import progress
    from ..errors import ConfigError
    from ..monitor.report import monitor_dataset

    if inflation not in ("auto", "silent"):
        try:
            inflation = float(inflation)
        except ValueError:
            inflation = -1.0
        if not inflation >= 1.0:
            raise ConfigError("--inflation must be 'auto', 'silent' or a number >= 1")
    cfg = MonitorConfig(far_per_hour=far_per_hour, bias_deg=bias_deg,
                        bias_calibrated_deg=bias_calibrated_deg, centre_window=centre_window,
                        variance_ratio=variance_ratio)
    t0 = time.perf_counter()
    say = (lambda _m: None) if quiet else (lambda m: click.echo(m, err=True))
    with (flight_executor(jobs, dask_address) as pool,
          progress.bar(None, "monitor", quiet=quiet) as bar):
        s = monitor_dataset(model, data, out, config=cfg, calibration=calibration,
                            calibration_splits=cal_splits, splits=splits, inflation=inflation,
                            residuals=residuals, folds=folds, figures=figures, progress=bar.say,
                            tick=bar, executor=pool, in_flight_calibration=in_flight)
    fl = s["flights"]
    click.echo(f"{s['regime']}: {fl['total']} flights ({fl['faulty']} faulty), "
               f"{fl['hours']:.2f} flight hours")
    for kind, d in s["monitor"]["detection"].items():
        fx = s["fixed_threshold_5p5deg"]["detection"].get(kind, {})
        med = d["delay"]["median_s"]
        click.echo(f"  {kind:>11}: detected {d['detected']:4d}/{d['n']:<4d} ({d['rate']:.1%}), "
                   f"median delay {'-' if med is None else f'{med:.2f} s'}; "
                   f"fixed 5.5 deg: {fx.get('rate', 0):.1%}")
    for turb, d in s["monitor"]["false_alarms"].items():
        fx = s["fixed_threshold_5p5deg"]["false_alarms"][turb]
        click.echo(f"  false alarms, {turb}: {d['false_alarms']} in {d['hours']:.2f} h "
                   f"({d['per_flight_hour'] or 0:.3g}/h); fixed 5.5 deg: {fx['false_alarms']}")
    ifc = s.get("in_flight_calibration")
    if ifc:
        st = ifc["states"]
        click.echo(f"  in-flight calibration ({ifc['window_s']:g} s window): "
                   + ", ".join(f"{k} {v}" for k, v in sorted(st.items())))
    for name, d in s["targets"].items():
        mon = d["monitor"]
        if not d.get("n", d.get("flights")):
            click.echo(f"  target {name}: n/a (no such flights)")
            continue
        value = mon["rate"] if "rate" in mon else f"{mon['false_alarms']} false alarms"
        click.echo(f"  target {name}: {'met' if mon.get('met') else 'NOT met'} ({value})")
    say(f"report: {out} ({time.perf_counter() - t0:.1f} s)")
