"""Assessment of virtual sensors (paper section 5): metrics, baselines, report, ``make paper``.

Computing and writing are apart: :mod:`.inputs` reads and checks every model and flight,
:mod:`.assessment` computes an :class:`Assessment` (``assess``; nothing written), :mod:`.summary`
turns it into tables, :mod:`.validate` writes the report directory (``validate`` = ``assess`` +
``write_report``). The figures of merit of eqs. 21-22 are in :mod:`.metrics`, the baselines in
:mod:`.baselines`, what limits the error in :mod:`.diagnostics`, the experiment driver in
:mod:`.paper`.
"""

from .assessment import Assessment, assess
from .metrics import aggregate_metrics, flight_metrics, max_mean_abs_error, max_peak_abs_error
from .validate import validate, write_report

__all__ = [
    "Assessment",
    "aggregate_metrics",
    "assess",
    "flight_metrics",
    "max_mean_abs_error",
    "max_peak_abs_error",
    "validate",
    "write_report",
]
