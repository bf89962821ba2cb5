"""Dependency-free C99 for the on-board sensor and monitor (``aoa-vs export``).

:func:`render` turns a model file (and optionally a ``monitor.json`` and a training envelope)
into the text of the exported files, without I/O; :func:`export` writes them into a directory,
which appears complete or not at all. The folder builds with
``cc -std=c99 -O2 *.c -lm -o aoa_vs_check`` and nothing else:

* ``aoa_vs_sensor.h`` / ``.c``: the sensor (init / step / reset, state in the caller's struct);
* ``aoa_vs_monitor.h`` / ``.c``: the vane monitor, when one is given;
* ``aoa_vs_calibration.h`` / ``.c``: the in-flight calibration, when the model file has one;
* ``aoa_vs_check.c``: runs them over a CSV on stdin (the output of ``aoa-vs stream``);
* ``aoa_vs_export.json``: what was exported from what (fingerprints, checksums of the files).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import ModelError
from ..fileio import staged_directory
from ..runtime.calibration import CalibrationSpec
from ..runtime.monitor import load_monitor_spec
from ..runtime.pipeline import check_monitor, model_calibration
from ..runtime.spec import read_envelope, read_json, spec_from_dict
from .c_calibration import calibration_header, calibration_source
from .c_check import check_source
from .c_monitor import monitor_header, monitor_source
from .c_sensor import EXPORT_VERSION, sensor_header, sensor_source

#: Top-level keys of an ``aoa-vs/fp-narx`` version-1 model file this exporter understands; any
#: other key may change what the model computes, so the export refuses it rather than
#: silently leaving it out.
KNOWN_KEYS = frozenset({
    "schema", "schema_version", "regime", "sample_rate_hz", "target", "inputs", "max_lag",
    "scaling", "regressors", "scheduling", "coefficients", "divergence_bound_scaled", "sigma2",
    "flight_offsets", "selection_history", "pooling", "training_flights", "data_fingerprint",
    "config", "software", "envelope", "weight_columns", "calibration",
})
#: Files an export writes (an existing directory holding anything else is not replaced).
FILES = ("aoa_vs_sensor.h", "aoa_vs_sensor.c", "aoa_vs_monitor.h", "aoa_vs_monitor.c",
         "aoa_vs_calibration.h", "aoa_vs_calibration.c", "aoa_vs_check.c", "aoa_vs_export.json")


def render(model: str | Path, monitor: str | Path | None = None, *,
           envelope: str | Path | Mapping[str, Any] | None = None, sensitivity: bool = True,
           calibration: bool = True) -> dict[str, str]:
    """File name -> text of the exported C (see the module docstring); :class:`ModelError`
    naming the file for an unknown schema or a model feature the exporter does not support.
    ``calibration=False`` leaves the model file's calibration out."""
    model = Path(model)
    doc, raw = read_json(model, "model")
    spec = spec_from_dict(doc, str(model))  # schema and version first
    extra = sorted(set(doc) - KNOWN_KEYS)
    if extra:
        raise ModelError(f"{model}: model feature(s) {', '.join(extra)} not supported by this "
                         f"exporter (export format {EXPORT_VERSION}); nothing written")
    if envelope is not None:
        spec = spec.with_envelope(read_envelope(envelope, spec.regime))
    mspec = None if monitor is None else load_monitor_spec(monitor)
    check_monitor(spec, mspec)
    cal = None
    if calibration and model_calibration(spec) is not None:
        cal = CalibrationSpec.from_dict(doc["calibration"], str(model))
        if not sensitivity:
            raise ModelError(f"{model}: the calibration needs d alpha / d ln W: export with "
                             "the sensitivity, or without the calibration; nothing written")
    sha = hashlib.sha256(raw).hexdigest()
    files = {
        "aoa_vs_sensor.h": sensor_header(spec, sha, sensitivity),
        "aoa_vs_sensor.c": sensor_source(spec, sha, sensitivity),
        "aoa_vs_check.c": check_source(spec, mspec is not None, sensitivity, cal),
    }
    if cal is not None:
        files["aoa_vs_calibration.h"] = calibration_header(cal, spec.fingerprint)
        files["aoa_vs_calibration.c"] = calibration_source(cal)
    if mspec is not None:
        files["aoa_vs_monitor.h"] = monitor_header(mspec, spec.fingerprint)
        files["aoa_vs_monitor.c"] = monitor_source(mspec)
    manifest = {
        "export_format": EXPORT_VERSION,
        "aoa_vs": __version__,
        "model": {"file": model.name, "sha256": sha, "schema": "aoa-vs/fp-narx",
                  "schema_version": spec.schema_version, "data_fingerprint": spec.fingerprint,
                  "regime": spec.regime, "sample_rate_hz": spec.sample_rate_hz,
                  "target": spec.target.name},
        "monitor": None if mspec is None else {
            "file": Path(mspec.source).name,
            "sha256": hashlib.sha256(Path(mspec.source).read_bytes()).hexdigest()},
        "inputs": list(spec.columns),
        "weight_columns": list(spec.weight_columns),
        "envelope": spec.envelope is not None,
        "calibration": None if cal is None else {
            "window_s": cal.design.window_s, "rate_hz": cal.rate_hz,
            "columns": [cal.design.vane_column, cal.design.pitch_rate_column,
                        cal.design.airspeed_column],
            "real": "the sensor's (float with -DAOA_VS_FLOAT, unless -DAOA_VS_CAL_DOUBLE)"},
        "files": {n: hashlib.sha256(t.encode()).hexdigest() for n, t in sorted(files.items())},
        "build": "cc -std=c99 -O2 *.c -lm -o aoa_vs_check  (add -DAOA_VS_FLOAT for float, "
                 "-DAOA_VS_CAL_DOUBLE to keep its calibration in double)",
    }
    files["aoa_vs_export.json"] = json.dumps(manifest, indent=1) + "\n"
    return files


def export(model: str | Path, out: str | Path, monitor: str | Path | None = None, *,
           envelope: str | Path | Mapping[str, Any] | None = None, sensitivity: bool = True,
           calibration: bool = True) -> dict[str, str]:
    """Render and write into ``out``, replacing a previous export there (and what building
    it left), never other files."""
    out = Path(out)
    files = render(model, monitor, envelope=envelope, sensitivity=sensitivity,
                   calibration=calibration)
    if out.exists():
        if not out.is_dir():
            raise ModelError(f"{out}: exists and is not a directory")
        foreign = sorted(p.name for p in out.iterdir() if not _replaceable(p.name))
        if foreign:
            raise ModelError(f"{out}: holds other files ({', '.join(foreign[:3])}); give an "
                             "empty or new directory")
    with staged_directory(out) as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text, encoding="utf-8")
    return files


def _replaceable(name: str) -> bool:
    """A file of a previous export, or what building it left (the program, objects)."""
    return name in FILES or name.startswith("aoa_vs_check") or name.endswith(".o")


__all__ = ["FILES", "KNOWN_KEYS", "export", "render"]
