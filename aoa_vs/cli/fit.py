"""``aoa-vs fit``: build the per-regime FP-NARX virtual sensor(s) from a dataset."""

from __future__ import annotations

import warnings
from pathlib import Path

import click

from ..dataset import REGIMES, list_flight_files, regimes_present
from ..errors import ConfigError, DataError
from ..fileio import staged_directory
from .executor import dask_option, flight_executor, jobs_option


@click.command("fit")
@click.argument("data", type=click.Path(path_type=Path))
@click.option("--regime", type=click.Choice(REGIMES), default=None,
              help="Fit only this regime (default: every regime present).")
@click.option("--out", "out", required=True, type=click.Path(path_type=Path),
              help="MODEL.json for one regime, or a folder receiving <regime>.json.")
@click.option("--config", "config", default=None, metavar="NAME|FILE",
              help="Fit configuration: a TOML file or a shipped name (paper-table1, lift, "
                   "monitor, citation, ...: scenarios/fit-<name>.toml) [default: the "
                   "recommended design, aoa_vs/ident/default_fit.toml].")
@jobs_option("reducing the estimation flights to pooling blocks")
@dask_option("Reduce the estimation flights")
@click.option("--blas-threads", "blas_threads", default=None, metavar="N",
              help="BLAS threads of the numeric kernels: a number or 'default' (the "
                   "library's own) [default: $AOA_VS_BLAS_THREADS or 1; parallelism belongs "
                   "to --jobs/--dask].")
@click.option("--threads", "workers", type=click.IntRange(min=1), default=None, metavar="N",
              help="Threads of this process reading and reducing flights, each with "
                   "single-threaded kernels [default: the cores available; 1 with "
                   "--jobs/--dask]. The model does not depend on it.")
@click.option("--quiet", is_flag=True, help="No progress on stderr.")
def fit(data: Path, regime: str | None, out: Path, config: str | None, jobs: int,
        dask_address: str | None, blas_threads: str | None, workers: int | None,
        quiet: bool) -> None:
    """Fit FP-NARX virtual sensors on DATA (a dataset written by `aoa-vs generate`).

    Structure (phase a) from the 'structure' split, pooling (phase b) from the 'estimation'
    split; a dataset without a structure split uses its estimation flights for both.
    """
    from .. import progress
    from ..ident import FitConfig, fit_dataset
    from ..resources import fit_config_path
    from ..threads import requested_threads, reuse_freed_memory

    reuse_freed_memory()

    cfg = FitConfig.from_toml(fit_config_path(config)) if config is not None else FitConfig()
    threads = requested_threads(blas_threads)

    regimes = [regime] if regime else regimes_present(data)
    if not regimes:
        raise DataError(f"{data}: no flights found")
    single_file = out.suffix.lower() == ".json"
    if single_file and len(regimes) > 1:
        raise ConfigError(f"--out {out}: {len(regimes)} regimes present "
                          f"({', '.join(regimes)}); give a folder or --regime")
    if out.exists() and not out.is_dir() and not single_file:
        raise ConfigError(f"--out {out}: exists and is not a folder")
    models = {}
    # a tick when the structure is chosen and one per estimation flight reduced
    total = sum(1 + len(list_flight_files(data, r, "estimation")
                        or list_flight_files(data, r, "structure")) for r in regimes)
    with (flight_executor(jobs, dask_address) as pool,
          progress.bar(total, "fit", quiet=quiet) as bar):
        for r in regimes:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                models[r] = fit_dataset(data, r, cfg, progress=bar.say, executor=pool,
                                        blas_threads=threads, tick=bar, workers=workers)
            for w in caught:  # e.g. rank-deficient pooled columns: one line, always shown
                click.echo(f"aoa-vs: warning: {r}: {w.message}", err=True)
    say = progress.Bar(quiet=quiet).say
    for r in regimes:
        say(f"{r}: {len(models[r].terms_)} regressors, {models[r].coef_.size} coefficients")
    if single_file:
        models[regimes[0]].save(out)
        say(f"wrote {out}")
        return
    if out.is_dir():
        # an existing folder may hold other regimes' models: add ours one file at a time
        for r, m in models.items():
            m.save(out / f"{r}.json")
    else:
        with staged_directory(out) as tmp:
            for r, m in models.items():
                m.save(tmp / f"{r}.json")
    say(f"wrote {', '.join(str(out / f'{r}.json') for r in models)}")
