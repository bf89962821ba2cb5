"""The inertial unit at its station: lever-arm terms and the installation (boresight) residual.

A rigid body's specific force at a point ``r`` from the CG (body axes, ft) is

    f_station = f_cg + omega_dot x r + omega x (omega x r)

with ``omega`` the inertial angular rate and ``omega_dot`` its derivative (JSBSim
``velocities/{p,q,r}i-rad_sec`` and ``accelerations/{p,q,r}idot-rad_sec2``; the accelerations
belong to the same instant as the forces, checked in ``tests/flightgen/chain/test_imu.py``).
Gyros read the same rate anywhere on a rigid body, so only the accelerometers move.

Column conventions (``aoa_vs.flightgen.flight``): ``ax_g`` forward, ``ay_g`` right, ``az_g``
the normal load factor (+1 in level flight, positive UP, i.e. minus the body-z specific force).

Station default (realistic chain): 20 ft ahead of and 3 ft below the CG. Transport aircraft
carry their inertial reference units in the main electronics bay under the cockpit or the
forward cabin floor (A320 family, 737, E-Jets, CRJ), by general-arrangement geometry 6-12 m
ahead of the CG; 20 ft (6 m) is the near end of that range. The pitch boresight residual after
installation alignment is drawn once per airframe (default 0.1 deg std, the order of the
alignment tolerance of an IRU mounting tray); it rotates (ax, az) and offsets the pitch attitude.
"""

from __future__ import annotations

import numpy as np


def lever_arm_acceleration(omega: np.ndarray, omega_dot: np.ndarray,
                           arm_ft: np.ndarray) -> np.ndarray:
    """``omega_dot x r + omega x (omega x r)`` (n x 3, ft/s^2) for rates (n x 3, rad/s)."""
    w = np.asarray(omega, dtype=float)
    wd = np.asarray(omega_dot, dtype=float)
    r = np.broadcast_to(np.asarray(arm_ft, dtype=float), w.shape)
    return np.cross(wd, r) + np.cross(w, np.cross(w, r))


def accelerometers_at(ax_g: np.ndarray, ay_g: np.ndarray, az_g: np.ndarray,
                      omega: np.ndarray, omega_dot: np.ndarray, arm_ft, g_fps2: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CG accelerometer columns moved to the station ``arm_ft`` (forward, right, down)."""
    if not np.any(arm_ft):
        return np.asarray(ax_g, float), np.asarray(ay_g, float), np.asarray(az_g, float)
    d = lever_arm_acceleration(omega, omega_dot, np.asarray(arm_ft, dtype=float)) / g_fps2
    return ax_g + d[:, 0], ay_g + d[:, 1], az_g - d[:, 2]


def misaligned(ax_g: np.ndarray, az_g: np.ndarray, theta_deg: np.ndarray, delta_deg: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit pitched ``delta_deg`` nose-up against the body axes: its (ax, az, theta).

    Its x axis tilts up by delta, so it reads ``ax cos d + az sin d`` forward (gravity and
    lift project onto it) and ``az cos d - ax sin d`` up, and its pitch attitude is theta + d.
    """
    if delta_deg == 0.0:
        return np.asarray(ax_g, float), np.asarray(az_g, float), np.asarray(theta_deg, float)
    d = np.radians(delta_deg)
    c, s = np.cos(d), np.sin(d)
    return ax_g * c + az_g * s, az_g * c - ax_g * s, theta_deg + delta_deg
