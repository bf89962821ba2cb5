"""Vane fault monitor: sequential tests on the vane - virtual-sensor residual.

``VaneMonitor`` (the on-board, sample-by-sample object), ``MonitorConfig`` (design choices),
``NoiseModel`` / ``calibrate`` (nominal residual statistics from fault-free flights),
``monitor_dataset`` (calibrate, run and score a dataset, write the report) and
``load_monitor`` (rebuild the on-board monitor from a report's ``monitor.json``). The pieces:
:mod:`.theory` (CUSUM run lengths), :mod:`.calibration`, :mod:`.crossval` (out-of-fold
calibration residuals), :mod:`.detector`, :mod:`.evaluate`
(flights and scoring), :mod:`.summary`, :mod:`.figures`, :mod:`.report`.
"""

import importlib

# Imported on first use (PEP 562), so that the on-board pieces (detector, calibration) load
# without the report's pandas: aoa_vs.runtime imports them on a flight computer.
_WHERE = {
    "NoiseModel": ".calibration", "calibrate": ".calibration",
    "MonitorConfig": ".detector", "MonitorState": ".detector", "VaneMonitor": ".detector",
    "load_monitor": ".report", "monitor_dataset": ".report",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "MonitorConfig",
    "MonitorState",
    "NoiseModel",
    "VaneMonitor",
    "calibrate",
    "load_monitor",
    "monitor_dataset",
]
