"""Vane fault monitor: sequential tests on the vane - virtual-sensor residual.

``VaneMonitor`` (the on-board, sample-by-sample object), ``MonitorConfig`` (design choices),
``NoiseModel`` / ``calibrate`` (nominal residual statistics from fault-free flights),
``monitor_dataset`` (calibrate, run and score a dataset, write the report) and
``load_monitor`` (rebuild the on-board monitor from a report's ``monitor.json``). The pieces:
:mod:`.theory` (CUSUM run lengths), :mod:`.calibration`, :mod:`.crossval` (out-of-fold
calibration residuals), :mod:`.detector`, :mod:`.evaluate`
(flights and scoring), :mod:`.summary`, :mod:`.figures`, :mod:`.report`.
"""

from .calibration import NoiseModel, calibrate
from .detector import MonitorConfig, MonitorState, VaneMonitor
from .report import load_monitor, monitor_dataset

__all__ = [
    "MonitorConfig",
    "MonitorState",
    "NoiseModel",
    "VaneMonitor",
    "calibrate",
    "load_monitor",
    "monitor_dataset",
]
