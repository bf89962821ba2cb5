"""The on-board chain per sample: FP-NARX sensor -> calibration (optional) -> vane monitor.

::

    inputs ──▶ StreamingSensor ──raw, d raw/d ln W──▶ Calibration.correct ──▶ estimate
                                                                                │
                                                      vane ──▶ VaneMonitor ◀────┘
                                                                  │ alarm
                              Calibration.observe(raw, d raw/d ln W, vane, alarm) ◀┘

The calibration stage (issue 11, :mod:`.calibration`, written separately) sits between the
FP-NARX output and the estimate: :meth:`Calibration.correct` applies what it has learned so far
(so the monitor tests the vane against the calibrated sensor), and after the monitor has seen
the sample :meth:`Calibration.observe` may learn from it, given the monitor's alarm of this
very sample, so that it can freeze at once on an alarm. Samples without an estimate (warm-up,
bad input) reach neither stage; a sample whose vane is not finite does not reach the monitor.

:class:`OnboardSensor` keeps the stages' order in one place; ``aoa-vs stream`` and the C
check program print its :func:`output_columns`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Protocol, runtime_checkable

from ..errors import ModelError
from ..monitor.detector import MonitorState, VaneMonitor
from .monitor import MonitorSpec, load_monitor_spec
from .sensor import Estimate, StreamingSensor
from .spec import SensorSpec, load_spec

VANE_COLUMN = "alpha_vane_deg"


@runtime_checkable
class Calibration(Protocol):
    """In-flight calibration between the FP-NARX output and the estimate (see module doc).

    ``raw_deg`` is the uncalibrated estimate, ``dalpha_dlnw_deg`` its derivative with respect
    to ``ln W`` of the model's weight columns (a relative weight error ``eps`` moves it by
    about ``eps * dalpha_dlnw_deg``), ``alarm`` the monitor's (latched) alarm after this
    sample (False without a monitor).
    """

    def correct(self, raw_deg: float, dalpha_dlnw_deg: float) -> float: ...

    def observe(self, raw_deg: float, dalpha_dlnw_deg: float, vane_deg: float,
                alarm: bool) -> None: ...

    def reset(self) -> None: ...


class OnboardOutput(NamedTuple):
    """One sample through the chain: the sensor's :class:`Estimate` (uncalibrated), the
    estimate after calibration (``alpha_deg``; the raw one without calibration) and the
    monitor's state (its last one when this sample did not reach it; ``None`` before its
    first sample or without a monitor)."""

    estimate: Estimate
    alpha_deg: float
    monitor: MonitorState | None


class OnboardSensor:
    """Sensor, optional calibration and optional monitor, run one sample at a time.

    ``columns`` is the input vector of :meth:`step`: the sensor's columns, then the vane
    column when a monitor or calibration needs it and the sensor does not read it.
    """

    def __init__(self, sensor: StreamingSensor, monitor: VaneMonitor | None = None,
                 calibration: Calibration | None = None, vane_column: str = VANE_COLUMN):
        if monitor is not None and abs(monitor.noise.rate_hz - sensor.spec.sample_rate_hz) \
                > 1e-9 * sensor.spec.sample_rate_hz:
            raise ModelError(f"monitor calibrated at {monitor.noise.rate_hz:g} Hz, the model "
                             f"runs at {sensor.spec.sample_rate_hz:g} Hz")
        if calibration is not None and not isinstance(calibration, Calibration):
            raise TypeError("calibration must have correct(), observe() and reset()")
        self.sensor, self.monitor, self.calibration = sensor, monitor, calibration
        self.vane_column = vane_column
        cols = list(sensor.columns)
        self._vane = None
        if monitor is not None or calibration is not None:
            if vane_column not in cols:
                cols.append(vane_column)
            self._vane = cols.index(vane_column)
        self.columns: tuple[str, ...] = tuple(cols)
        self._state: MonitorState | None = None

    @classmethod
    def from_files(cls, model: str | Path | SensorSpec, monitor: str | Path | None = None, *,
                   envelope: str | Path | Mapping[str, Any] | None = None,
                   calibration: Calibration | None = None, **sensor_options: Any
                   ) -> OnboardSensor:
        """Build from a model file, a ``monitor.json`` and a training envelope (optional)."""
        spec = model if isinstance(model, SensorSpec) else load_spec(model, envelope)
        if isinstance(model, SensorSpec) and envelope is not None:
            from .spec import read_envelope

            spec = spec.with_envelope(read_envelope(envelope, spec.regime))
        mspec = None if monitor is None else load_monitor_spec(monitor)
        check_monitor(spec, mspec)
        return cls(StreamingSensor(spec, **sensor_options),
                   None if mspec is None else mspec.monitor(), calibration)

    def reset(self) -> None:
        """Restart every stage (a latched alarm is cleared too: after maintenance)."""
        self.sensor.reset()
        if self.monitor is not None:
            self.monitor.reset()
        if self.calibration is not None:
            self.calibration.reset()
        self._state = None

    def step(self, x: Sequence[float]) -> OnboardOutput:
        """One sample: ``x[k]`` is the value of ``columns[k]``."""
        est = self.sensor.step(x)  # reads its own columns, the first ones, only
        if not est.valid:
            return OnboardOutput(est, math.nan, self._state)
        cal = self.calibration
        alpha = est.alpha_deg if cal is None else cal.correct(est.alpha_deg,
                                                               est.dalpha_dlnw_deg)
        vane = x[self._vane] if self._vane is not None else math.nan
        if self.monitor is not None and math.isfinite(vane) and math.isfinite(alpha):
            self._state = self.monitor.update(vane, alpha)
        if cal is not None and math.isfinite(vane):
            alarm = self._state is not None and self._state.alarm
            cal.observe(est.alpha_deg, est.dalpha_dlnw_deg, vane, alarm)
        return OnboardOutput(est, alpha, self._state)

    def step_mapping(self, sample: Mapping[str, float]) -> OnboardOutput:
        try:
            return self.step([sample[c] for c in self.columns])
        except KeyError as exc:
            raise ModelError(f"sample lacks input column {exc.args[0]!r}") from None

    # ------------------------------------------------------------------ output rows
    def output_columns(self) -> list[str]:
        return output_columns(self.sensor.spec, monitor=self.monitor is not None,
                              calibration=self.calibration is not None,
                              sensitivity=self.sensor.features.sensitivity)

    def output_row(self, time_s: float, out: OnboardOutput) -> list[str]:
        """The text fields of :meth:`output_columns` for one sample."""
        e = out.estimate
        row = [fmt(time_s), fmt(out.alpha_deg)]
        if self.calibration is not None:
            row.append(fmt(e.alpha_deg))
        if self.sensor.features.sensitivity:
            row.append(fmt(e.dalpha_dlnw_deg))
        row.append(e.status)
        if self.sensor.spec.envelope is not None:
            row.append("" if e.outside_envelope is None else str(int(e.outside_envelope)))
        if self.monitor is not None:
            row += monitor_fields(out.monitor)
        return row


def check_monitor(spec: SensorSpec, mspec: MonitorSpec | None) -> None:
    """A monitor must have been calibrated for this sensor's regime and sample rate."""
    if mspec is None:
        return
    if mspec.regime is not None and mspec.regime != spec.regime:
        raise ModelError(f"{mspec.source}: monitor of regime {mspec.regime!r}, the model "
                         f"{spec.source} is of regime {spec.regime!r}")
    if abs(mspec.noise.rate_hz - spec.sample_rate_hz) > 1e-9 * spec.sample_rate_hz:
        raise ModelError(f"{mspec.source}: monitor calibrated at {mspec.noise.rate_hz:g} Hz, "
                         f"the model {spec.source} runs at {spec.sample_rate_hz:g} Hz")


#: Monitor columns of the output, after the sensor's.
MONITOR_COLUMNS = ("alarm_bool", "alarm_test", "fault_class", "cusum_mean_up_norm",
                   "cusum_mean_down_norm", "cusum_variance_norm", "cusum_stuck_norm")


def output_columns(spec: SensorSpec, *, monitor: bool = False, calibration: bool = False,
                   sensitivity: bool = True) -> list[str]:
    """Header of the per-sample output of ``aoa-vs stream`` and ``aoa_vs_check``.

    ``time_s``, ``alpha_vs_deg`` (the estimate; NaN without one), ``alpha_vs_raw_deg`` (before
    calibration, when there is one), ``dalpha_vs_dlnw_deg`` (d estimate / d ln W, when the
    model reads a weight column), ``sensor_status`` (ok, warmup, input, diverged),
    ``envelope_outside_bool`` (with a training envelope), then the monitor's
    :data:`MONITOR_COLUMNS` (alarm latched; test and fault class empty until known; the
    CUSUM statistics).
    """
    cols = ["time_s", "alpha_vs_deg"]
    if calibration:
        cols.append("alpha_vs_raw_deg")
    if sensitivity and spec.weight_columns:
        cols.append("dalpha_vs_dlnw_deg")
    cols.append("sensor_status")
    if spec.envelope is not None:
        cols.append("envelope_outside_bool")
    if monitor:
        cols += MONITOR_COLUMNS
    return cols


def fmt(v: float) -> str:
    """Round-trip text of a float, as the C check program prints it (``%.17g``, ``nan``)."""
    return format(v, ".17g") if math.isfinite(v) else ("nan" if v != v else
                                                        ("inf" if v > 0 else "-inf"))


def monitor_fields(s: MonitorState | None) -> list[str]:
    if s is None:
        return ["0", "", "", "0", "0", "0", "0"]
    return [str(int(s.alarm)), s.test or "", s.fault_class or "", fmt(s.mean_up),
            fmt(s.mean_down), fmt(s.variance), fmt(s.stuck)]


__all__ = ["Calibration", "MONITOR_COLUMNS", "OnboardOutput", "OnboardSensor", "VANE_COLUMN",
           "check_monitor", "fmt", "output_columns"]
