"""The on-board chain per sample: FP-NARX sensor -> calibration (optional) -> vane monitor.

::

    inputs ──▶ StreamingSensor ──raw, d raw/d ln W──▶ Calibration.correct ──▶ estimate
                                                                                │
                                                      vane ──▶ VaneMonitor ◀────┘
                                                                  │ alarm
                  Calibration.observe(raw, d raw/d ln W, vane, alarm, q, V) ◀┘

The calibration stage (:mod:`.calibration`, on board :class:`.onboard_calibration.
OnboardCalibrator`) sits between the FP-NARX output and the estimate: :meth:`Calibration.
correct` applies what it has learned so far (so the monitor tests the vane against the
calibrated sensor once it is frozen), and after the monitor has seen the sample
:meth:`Calibration.observe` learns from it, given the monitor's (latched) alarm of this very
sample, so that it freezes at once on an alarm. The calibration sees every sample from the
sensor's start, as the batch :func:`~.calibration.calibrate_flight` does (its window is
counted in samples from there): it skips those without an estimate (warm-up, bad input) or a
vane itself. A sample whose vane or estimate is not finite does not reach the monitor.

:class:`OnboardSensor` keeps the stages' order in one place and builds the calibration of a
model file that has one; ``aoa-vs stream`` and the C check program print its
:func:`output_columns`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Protocol, runtime_checkable

from ..errors import ModelError
from ..monitor.detector import MonitorState, VaneMonitor
from .calibration import CalibrationSpec
from .monitor import MonitorSpec, load_monitor_spec
from .onboard_calibration import OnboardCalibrator
from .sensor import Estimate, StreamingSensor
from .spec import SensorSpec, load_spec

VANE_COLUMN = "alpha_vane_deg"


@runtime_checkable
class Calibration(Protocol):
    """In-flight calibration between the FP-NARX output and the estimate (see module doc).

    ``raw_deg`` is the uncalibrated estimate, ``dalpha_dlnw_deg`` its derivative with respect
    to ``ln W`` of the model's weight columns (a relative weight error ``eps`` moves it by
    about ``eps * dalpha_dlnw_deg``), ``alarm`` the monitor's (latched) alarm after this
    sample (False without a monitor); ``calibration`` the model file's entry (its design names
    the vane, pitch-rate and airspeed columns); ``frozen`` is ``None`` while calibrating.
    :class:`.onboard_calibration.OnboardCalibrator` and :class:`.calibration.Calibrator` are
    such stages.
    """

    calibration: CalibrationSpec
    frozen: Any

    def correct(self, raw_deg: float, dalpha_dlnw_deg: float) -> float: ...

    def observe(self, raw_deg: float, dalpha_dlnw_deg: float, vane_deg: float,
                alarm: bool, q_dps: float = math.nan, tas_kt: float = math.nan) -> None: ...

    def reset(self) -> None: ...


class OnboardOutput(NamedTuple):
    """One sample through the chain: the sensor's :class:`Estimate` (uncalibrated), the
    chain's estimate (``alpha_deg``: calibrated once the calibration is frozen, else the raw
    one; what the monitor tests), the calibrated estimate (``alpha_cal_deg``: NaN without a
    calibration and up to its freeze, the raw one after a refusal) and the monitor's state
    (its last one when this sample did not reach it; ``None`` before its first sample or
    without a monitor)."""

    estimate: Estimate
    alpha_deg: float
    monitor: MonitorState | None
    alpha_cal_deg: float = math.nan


class OnboardSensor:
    """Sensor, optional calibration and optional monitor, run one sample at a time.

    ``columns`` is the input vector of :meth:`step`: the sensor's columns, then the vane
    column when a monitor or calibration needs it, then the calibration's pitch-rate and
    airspeed columns, each only when not already there.
    """

    def __init__(self, sensor: StreamingSensor, monitor: VaneMonitor | None = None,
                 calibration: Calibration | None = None, vane_column: str = VANE_COLUMN):
        rate = sensor.spec.sample_rate_hz
        if monitor is not None and abs(monitor.noise.rate_hz - rate) > 1e-9 * rate:
            raise ModelError(f"monitor calibrated at {monitor.noise.rate_hz:g} Hz, the model "
                             f"runs at {rate:g} Hz")
        if calibration is not None and not isinstance(calibration, Calibration):
            raise TypeError("calibration must have calibration, frozen, correct(), observe() "
                            "and reset()")
        self.sensor, self.monitor, self.calibration = sensor, monitor, calibration
        cols = list(sensor.columns)
        self._vane = self._q = self._tas = None
        if calibration is not None:
            cal = calibration.calibration
            if abs(cal.rate_hz - rate) > 1e-9 * rate:
                raise ModelError(f"calibration learned at {cal.rate_hz:g} Hz, the model runs "
                                 f"at {rate:g} Hz")
            if not sensor.features.sensitivity:
                raise ModelError(f"{sensor.spec.source}: the calibration needs the sensor's "
                                 f"d alpha / d ln W of {cal.design.weight_column}")
            vane_column = cal.design.vane_column
        if monitor is not None or calibration is not None:
            self._vane = _index(cols, vane_column)
        if calibration is not None:
            self._q = _index(cols, calibration.calibration.design.pitch_rate_column)
            self._tas = _index(cols, calibration.calibration.design.airspeed_column)
        self.vane_column = vane_column
        self.columns: tuple[str, ...] = tuple(cols)
        self._state: MonitorState | None = None

    @classmethod
    def from_files(cls, model: str | Path | SensorSpec, monitor: str | Path | None = None, *,
                   envelope: str | Path | Mapping[str, Any] | None = None,
                   calibration: Calibration | None = None, calibrate: bool = True,
                   **sensor_options: Any) -> OnboardSensor:
        """Build from a model file, a ``monitor.json`` and a training envelope (optional).

        The model file's ``calibration`` entry becomes an :class:`OnboardCalibrator` unless
        ``calibrate`` is false or another ``calibration`` stage is given.
        """
        spec = model if isinstance(model, SensorSpec) else load_spec(model, envelope)
        if isinstance(model, SensorSpec) and envelope is not None:
            from .spec import read_envelope

            spec = spec.with_envelope(read_envelope(envelope, spec.regime))
        mspec = None if monitor is None else load_monitor_spec(monitor)
        check_monitor(spec, mspec)
        if calibration is None and calibrate:
            calibration = model_calibration(spec)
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
        cal = self.calibration
        vane = x[self._vane] if self._vane is not None else math.nan
        if cal is None:
            if est.status == "ok" and self.monitor is not None and vane - vane == 0.0:
                self._state = self.monitor.update(vane, est.alpha_deg)
            return OnboardOutput(est, est.alpha_deg, self._state)
        raw, d = est.alpha_deg, est.dalpha_dlnw_deg
        frozen = cal.frozen is not None
        alpha = cal.correct(raw, d) if est.status == "ok" else math.nan
        if self.monitor is not None and vane - vane == 0.0 and alpha - alpha == 0.0:
            self._state = self.monitor.update(vane, alpha)
        alarm = self._state is not None and self._state.alarm
        cal.observe(raw, d, vane, alarm, x[self._q], x[self._tas])  # type: ignore[index]
        return OnboardOutput(est, alpha, self._state, alpha if frozen else math.nan)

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
        """The text fields of :meth:`output_columns` for one sample (the calibration's state
        is read from the stage: call it right after :meth:`step`)."""
        e = out.estimate
        row = [fmt(time_s), fmt(e.alpha_deg)]
        if self.calibration is not None:
            row.append(fmt(out.alpha_cal_deg))
        if self.sensor.features.sensitivity:
            row.append(fmt(e.dalpha_dlnw_deg))
        row.append(e.status)
        if self.sensor.spec.envelope is not None:
            row.append("" if e.outside_envelope is None else str(int(e.outside_envelope)))
        if self.calibration is not None:
            row += calibration_fields(self.calibration)
        if self.monitor is not None:
            row += monitor_fields(out.monitor)
        return row


def _index(cols: list[str], name: str) -> int:
    if name not in cols:
        cols.append(name)
    return cols.index(name)


def model_calibration(spec: SensorSpec) -> OnboardCalibrator | None:
    """The on-board calibration of a model file's ``calibration`` entry (``None`` without
    one); :class:`ModelError` naming the file when it does not fit the sensor."""
    entry = spec.document.get("calibration")
    if not entry:
        return None
    cal = CalibrationSpec.from_dict(entry, spec.source)
    if cal.design.weight_column not in spec.weight_columns:
        raise ModelError(f"{spec.source}: the calibration scales {cal.design.weight_column}, "
                         f"the sensor's weight columns are {', '.join(spec.weight_columns)}")
    return OnboardCalibrator(cal)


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


#: Calibration columns of the output (:mod:`.calibration`): status (calibrating, calibrated,
#: refused), the estimated error of the entered weight (%, ``100 eps``), the correction
#: ``alpha_cal = alpha - correction_scale * d alpha / d ln W - correction_deg``, the posterior
#: probabilities of a gross entry error and of a vane offset, the residual RMS of the vane
#: against the model, and the weight check's flag (latched).
CALIBRATION_COLUMNS = ("cal_status", "cal_weight_error_pct", "cal_correction_scale",
                       "cal_correction_deg", "cal_p_entry", "cal_p_vane",
                       "cal_residual_rms_deg", "weight_flag_bool")

#: Monitor columns of the output, after the sensor's.
MONITOR_COLUMNS = ("alarm_bool", "alarm_test", "fault_class", "cusum_mean_up_norm",
                   "cusum_mean_down_norm", "cusum_variance_norm", "cusum_stuck_norm")


def output_columns(spec: SensorSpec, *, monitor: bool = False, calibration: bool = False,
                   sensitivity: bool = True) -> list[str]:
    """Header of the per-sample output of ``aoa-vs stream`` and ``aoa_vs_check``.

    ``time_s``, ``alpha_vs_deg`` (the FP-NARX estimate, uncalibrated; NaN without one),
    ``alpha_vs_cal_deg`` (with a calibration: the calibrated estimate, NaN inside the
    calibration window, the uncalibrated one after a refusal), ``dalpha_vs_dlnw_deg``
    (d estimate / d ln W, when the model reads a weight column), ``sensor_status`` (ok,
    warmup, input, diverged), ``envelope_outside_bool`` (with a training envelope), the
    calibration's :data:`CALIBRATION_COLUMNS`, then the monitor's :data:`MONITOR_COLUMNS`
    (alarm latched; test and fault class empty until known; the CUSUM statistics). The
    monitor tests the vane against ``alpha_vs_cal_deg`` where it is a number, else against
    ``alpha_vs_deg``.
    """
    cols = ["time_s", "alpha_vs_deg"]
    if calibration:
        cols.append("alpha_vs_cal_deg")
    if sensitivity and spec.weight_columns:
        cols.append("dalpha_vs_dlnw_deg")
    cols.append("sensor_status")
    if spec.envelope is not None:
        cols.append("envelope_outside_bool")
    if calibration:
        cols += CALIBRATION_COLUMNS
    if monitor:
        cols += MONITOR_COLUMNS
    return cols


def fmt(v: float) -> str:
    """Round-trip text of a float, as the C check program prints it (``%.17g``, ``nan``)."""
    return format(v, ".17g") if math.isfinite(v) else ("nan" if v != v else
                                                        ("inf" if v > 0 else "-inf"))


def calibration_fields(c: Any) -> list[str]:
    """The :data:`CALIBRATION_COLUMNS` of a calibration stage's state after a sample (the
    attributes of an :class:`.onboard_calibration.OnboardCalibrator`)."""
    return [c.status, fmt(100.0 * c.weight_error), fmt(c.correction_scale),
            fmt(c.correction_deg), fmt(c.p_entry), fmt(c.p_vane), fmt(c.residual_rms_deg),
            str(int(c.weight_flag))]


def monitor_fields(s: MonitorState | None) -> list[str]:
    if s is None:
        return ["0", "", "", "0", "0", "0", "0"]
    return [str(int(s.alarm)), s.test or "", s.fault_class or "", fmt(s.mean_up),
            fmt(s.mean_down), fmt(s.variance), fmt(s.stuck)]


__all__ = ["CALIBRATION_COLUMNS", "Calibration", "MONITOR_COLUMNS", "OnboardOutput",
           "OnboardSensor", "VANE_COLUMN", "calibration_fields",
           "check_monitor", "fmt", "model_calibration", "output_columns"]
