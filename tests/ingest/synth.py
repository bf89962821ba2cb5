"""A small synthetic flight log with consistent physics, written as CSV, ASCII or MAT."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Source channels of the synthetic log, all in SI units except angles (deg).
CHANNELS = ("T", "AX", "AZ", "ALPHA", "THETA", "V", "RHO", "H", "DE", "IH")

MAPPING_TOML = """
name = "synth"
aircraft = "synthetic"

[source]
channel_names = ["T", "AX", "AZ", "ALPHA", "THETA", "V", "RHO", "H", "DE", "IH"]

[columns]
time_s = { channel = "T", unit = "s" }
alpha_true_deg = { channel = "ALPHA", unit = "deg" }
alpha_vane_deg = { channel = 4, unit = "deg" }
az_g = { expr = "-AZ", unit = "m/s^2" }
ax_g = { channel = "AX", unit = "m/s^2" }
qbar_psf = { expr = "0.5 * RHO * V**2", unit = "Pa" }
tas_kt = { channel = "V", unit = "m/s" }
elevator_deg = { channel = "DE", unit = "deg" }
stabilizer_deg = { channel = "IH", unit = "deg" }
theta_deg = { channel = "THETA", unit = "deg" }
altitude_ft = { channel = "H", unit = "m" }
"""


def synth_log(n: int = 500, rate_hz: float = 25.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Channels of a gentle manoeuvre: AoA 1.5..4.5 deg, 100 m/s, 3000 m, climbing a little."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    alpha = 3.0 + 1.5 * np.sin(0.5 * t) + 0.01 * rng.normal(size=n)
    gamma = 0.5 * np.sin(0.2 * t)
    v = 100.0 + 2.0 * np.cos(0.1 * t)
    climb = v * np.sin(np.radians(gamma))
    h = 3000.0 + np.concatenate([[0.0], np.cumsum(climb[1:])]) / rate_hz
    return {
        "T": t,
        "AX": 0.5 + 0.1 * np.sin(0.3 * t),
        "AZ": -9.80665 * (1.0 + 0.1 * np.sin(0.5 * t)),
        "ALPHA": alpha,
        "THETA": alpha + gamma,
        "V": v,
        "RHO": np.full(n, 0.909) + 0.001 * np.sin(0.05 * t),
        "H": h,
        "DE": -2.0 + 0.5 * np.sin(0.7 * t),
        "IH": np.full(n, -1.5),
    }


def as_matrix(log: dict[str, np.ndarray]) -> np.ndarray:
    return np.column_stack([log[c] for c in CHANNELS])


def write_ascii(path: Path, log: dict[str, np.ndarray], header: bool = False) -> Path:
    lines = []
    if header:
        lines += ["Data file: synthetic test flight", "",
                  " ".join(f"{c:>14s}" for c in CHANNELS),
                  " ".join(f"{u:>14s}" for u in ("s", "M/S**2", "M/S**2", "DEG", "DEG", "M/S",
                                                  "Kg/m3", "M", "DEG", "°")), ""]
    lines += [" ".join(f"{x: .7e}" for x in row) for row in as_matrix(log)]
    path.write_bytes(("\n".join(lines) + "\n").encode("latin-1"))
    return path


def write_csv(path: Path, log: dict[str, np.ndarray], header: bool = True) -> Path:
    rows = [",".join(CHANNELS)] if header else []
    rows += [",".join(repr(float(x)) for x in row) for row in as_matrix(log)]
    path.write_text("\n".join(rows) + "\n")
    return path


def write_mat(path: Path, log: dict[str, np.ndarray], vectors: bool = False) -> Path:
    import scipy.io

    if vectors:
        scipy.io.savemat(path, {c: log[c][:, None] for c in CHANNELS})
    else:
        scipy.io.savemat(path, {"flight": as_matrix(log)})
    return path


def write_mapping(path: Path, extra: str = "") -> Path:
    path.write_text(MAPPING_TOML + extra)
    return path


#: The synthetic mapping for a channel folder: channels by name (a folder has no positions to
#: rely on), the sample rate for folders without a time file.
FOLDER_MAPPING_TOML = MAPPING_TOML.replace(
    '[source]\nchannel_names = ["T", "AX", "AZ", "ALPHA", "THETA", "V", "RHO", "H", "DE", "IH"]',
    "[source]\nsample_rate_hz = 25.0").replace("channel = 4,", 'channel = "ALPHA",')


def write_channel_folder(folder: Path, log: dict[str, np.ndarray], suffix: str = ".txt",
                         skip: tuple[str, ...] = ()) -> Path:
    """One file per channel, one value per line, the channel name as the file name."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, x in log.items():
        if name not in skip:
            (folder / f"{name}{suffix}").write_text("\n".join(repr(float(v)) for v in x) + "\n")
    return folder
