"""``validate``: assess each regime's virtual sensor and write the report directory.

The report directory (built in a staging directory, so it appears complete or not at all)::

    REPORT_DIR/summary.json                          per regime and split: eqs. 21-22 and more
    REPORT_DIR/flights.parquet                       one row per flight: conditions + metrics
    REPORT_DIR/predictions/<regime>/<flight_id>.parquet
        time_s, alpha_true_deg, alpha_vane_deg, alpha_vs_deg
        [, alpha_vs_cal_deg: with a calibrated model; NaN inside the calibration window and,
           when the calibration was refused, over the whole flight]
    REPORT_DIR/extra/<label>/predictions/<regime>/<flight_id>.parquet   (extra data sets)
    REPORT_DIR/*.png, REPORT_DIR/report.html

The computing is :func:`aoa_vs.assess.assessment.assess` (models + data -> an assessment, no
output); this module only writes. Each flight is also checked against the training envelope of
its regime's model (``flights.parquet``: ``envelope_outside_frac``/``envelope_signal``/
``envelope_excess_span``; ``summary.json``: an ``envelope`` entry per regime listing the
flights more than 5 % outside).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..fileio import json_text, staged_directory
from .assessment import VS, Assessment, FlightResult, assess
from .calibrated import CAL_COLUMN, VS_CAL
from .diagnostics import diagnostics
from .inputs import DEFAULT_SPLITS
from .report import write_figures, write_html
from .summary import build_summary, flights_table

#: The columns of ``predictions/<regime>/<flight_id>.parquet``.
PREDICTION_COLUMNS = ("time_s", "alpha_true_deg", "alpha_vane_deg", "alpha_vs_deg")


def _prediction_table(r: FlightResult) -> pa.Table:
    return pa.table(
        {
            "time_s": r.time_s,
            "alpha_true_deg": r.column("alpha_true_deg"),
            "alpha_vane_deg": r.column("alpha_vane_deg"),
            "alpha_vs_deg": r.estimates[VS],
            **({CAL_COLUMN: r.estimates[VS_CAL]} if VS_CAL in r.estimates else {}),
        }
    )


def _write_tables(tables: Sequence[tuple[Path, pa.Table]]) -> None:
    for path, table in tables:
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path, compression="zstd")


def prediction_path(report_dir: Path, r: FlightResult, main_label: str) -> Path:
    base = report_dir if r.dataset == main_label else report_dir / "extra" / r.dataset
    return base / "predictions" / r.regime / f"{r.flight_id}.parquet"


def write_report(a: Assessment, out_dir: str | Path, *, figures: bool = True,
                 executor: Any = None) -> dict[str, Any]:
    """Write the whole report directory atomically; return the summary.

    ``executor`` (``concurrent.futures``-style) draws the figures side by side. Meanwhile
    (and during the diagnostics) a thread of this process compresses and writes the
    prediction files (arrays gathered here first: the thread touches no frame).
    """
    summary = build_summary(a)
    with staged_directory(out_dir) as tmp, ThreadPoolExecutor(max_workers=1) as writer:
        predictions = writer.submit(_write_tables, [
            (prediction_path(tmp, r, a.main_label), _prediction_table(r)) for r in a.results])
        summary["diagnostics"] = diagnostics(a)
        table = flights_table(a)
        table.to_parquet(tmp / "flights.parquet", index=False, compression="zstd")
        pngs = write_figures(a, summary, tmp, executor, flights=table) if figures else {}
        summary["figures"] = sorted(pngs)
        (tmp / "summary.json").write_text(json_text(summary))
        write_html(a, summary, pngs, tmp / "report.html", flights=table)
        predictions.result()  # its error, if any, before the directory is moved into place
    return summary


def validate(
    models: Sequence,
    data_root: str | Path,
    out_dir: str | Path,
    *,
    against: str = "true",
    baselines: bool = True,
    extra_data: Mapping[str, str | Path] | None = None,
    splits: Sequence[str] = DEFAULT_SPLITS,
    main_label: str = "main",
    figures: bool = True,
    progress: Callable[[], None] | None = None,
    executor: Any = None,
) -> dict[str, Any]:
    """Assess the models (paths or fitted models, one per regime) on ``data_root``.

    ``extra_data`` maps a label (e.g. ``"moderate"``) to another data set assessed with the
    same models (extra rows, e.g. other turbulence levels). Returns the summary written to
    ``out_dir/summary.json``. Bad input raises :class:`aoa_vs.errors.AoaVsError` before anything
    is written; ``out_dir`` is replaced only by a complete report. ``progress`` is called once
    per assessed flight. ``executor`` (a process pool, ``distributed.Client.get_executor()``)
    runs the baselines' fits, the flights and the figures there, with the same report.
    """
    a = assess(
        models,
        data_root,
        against=against,
        baselines=baselines,
        extra_data=extra_data,
        splits=splits,
        main_label=main_label,
        progress=progress,
        executor=executor,
    )
    return write_report(a, out_dir, figures=figures, executor=executor)
