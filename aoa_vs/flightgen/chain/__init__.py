"""The measurement chain: sensor stations, sensor errors, vane dynamics and data buses.

Applied after the JSBSim run to the recorded flight, as pure functions on arrays: one module
per concern (:mod:`.imu` lever arm, :mod:`.vane` flow angle at the vane and its dynamics,
:mod:`.airdata` the pitot-static air-data computer, :mod:`.bus` refresh, latency and hold,
:mod:`.installation` per-airframe residuals), configured by :class:`~.spec.ChainSpec` with the
presets ``ideal`` and ``realistic`` (:mod:`.spec`), put together by :func:`~.measure.apply_chain`.
"""

from .installation import Installation, draw_installation
from .measure import Measured, Record, apply_chain, check_overrides
from .spec import IDEAL, PRESETS, REALISTIC, BusSpec, ChainSpec, parse_chain, preset

__all__ = ["IDEAL", "PRESETS", "REALISTIC", "BusSpec", "ChainSpec", "Installation",
           "Measured", "Record", "apply_chain", "check_overrides", "draw_installation",
           "parse_chain", "preset"]
