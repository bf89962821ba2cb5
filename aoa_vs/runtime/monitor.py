"""The vane monitor's file, read for on-board use (no pandas: :mod:`aoa_vs.monitor.report`
writes it, but the runtime needs only the detector and its noise model)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import AoaVsError, ModelError
from ..monitor.calibration import NoiseModel
from ..monitor.detector import MonitorConfig, Thresholds, VaneMonitor
from .spec import read_json

#: ``monitor.json`` versions this runtime reads (``aoa_vs.monitor.report``).
MONITOR_SCHEMA_VERSIONS = (1,)


@dataclass(frozen=True)
class MonitorSpec:
    """What ``monitor.json`` holds: the nominal residual statistics and the design."""

    source: str
    regime: str | None
    noise: NoiseModel
    config: MonitorConfig

    def monitor(self) -> VaneMonitor:
        """A fresh on-board monitor."""
        return VaneMonitor(self.noise, self.config)

    @property
    def thresholds(self) -> Thresholds:
        return self.monitor().thresholds_


def load_monitor_spec(path: str | Path) -> MonitorSpec:
    """Read ``monitor.json`` (written by ``aoa-vs monitor``); :class:`ModelError` naming the
    file otherwise."""
    d, _ = read_json(path, "monitor")
    if "noise_model" not in d:
        raise ModelError(f"{path}: not an aoa-vs monitor file (no 'noise_model')")
    if d.get("schema_version") not in MONITOR_SCHEMA_VERSIONS:
        raise ModelError(f"{path}: monitor schema version {d.get('schema_version')!r}, this "
                         f"runtime reads {', '.join(map(str, MONITOR_SCHEMA_VERSIONS))}")
    try:
        noise = NoiseModel.from_dict(d["noise_model"])
        cfg: dict[str, Any] = dict(d["config"])
        cfg["tests"] = tuple(cfg.get("tests", ()))
        config = MonitorConfig(**cfg)
        VaneMonitor(noise, config)  # the thresholds can be designed
    except KeyError as exc:
        raise ModelError(f"{path}: monitor file lacks key {exc.args[0]!r}") from None
    except AoaVsError as exc:
        raise ModelError(f"{path}: {exc}") from None
    except (TypeError, ValueError, ZeroDivisionError) as exc:
        raise ModelError(f"{path}: malformed monitor file ({exc})") from None
    regime = d.get("regime")
    return MonitorSpec(str(path), str(regime) if regime is not None else None, noise, config)


__all__ = ["MONITOR_SCHEMA_VERSIONS", "MonitorSpec", "load_monitor_spec"]
