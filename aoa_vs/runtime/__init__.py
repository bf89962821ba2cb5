"""The on-board runtime: the virtual sensor and the vane monitor one sample at a time.

``load_spec`` reads a model file into a :class:`SensorSpec` (plain arrays); a
:class:`StreamingSensor` evaluates it per sample, holding its lags, with the sensitivity to a
relative gross-weight error and the training-envelope flag; an :class:`OnboardSensor` chains
it with the in-flight calibration (a :class:`Calibration`, issue 11) and the
:class:`~aoa_vs.monitor.VaneMonitor`. :mod:`aoa_vs.export` writes the same in C99. Nothing here
imports pandas: the runtime runs where the fitting stack does not.
"""

from .monitor import MonitorSpec, load_monitor_spec
from .pipeline import Calibration, OnboardOutput, OnboardSensor, output_columns
from .sensor import Estimate, StreamingSensor
from .spec import EnvelopeLimits, SensorSpec, load_spec, read_envelope, spec_from_dict

__all__ = [
    "Calibration",
    "EnvelopeLimits",
    "Estimate",
    "MonitorSpec",
    "OnboardOutput",
    "OnboardSensor",
    "SensorSpec",
    "StreamingSensor",
    "load_monitor_spec",
    "load_spec",
    "output_columns",
    "read_envelope",
    "spec_from_dict",
]
