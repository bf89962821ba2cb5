"""Assessment of virtual sensors (paper section 5): metrics, baselines, report, ``make paper``.

``validate(models, data_root, out_dir)`` writes the report directory; ``assess`` computes the
same without writing (an :class:`Assessment` of per-flight results); the figures of merit of
eqs. 21-22 are in :mod:`.metrics`, the baselines in :mod:`.baselines`, what limits the error in
:mod:`.diagnostics`, the experiment driver in :mod:`.paper`.
"""

from .metrics import aggregate_metrics, flight_metrics, max_mean_abs_error, max_peak_abs_error
from .validate import Assessment, assess, validate, write_report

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
