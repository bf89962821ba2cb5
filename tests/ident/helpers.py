"""Known-answer synthetic systems shared by the identification tests."""

from __future__ import annotations

import numpy as np

from aoa_vs.ident.candidates import parse_term
from aoa_vs.ident.synthetic import make_flights, smooth_noise

#: zero-mean, unit-spread inputs: raw monomials are well identifiable
LEVELS = {n: (0.0, 0.3, 1.0) for n in ("az_g", "ax_g", "qbar_psf", "tas_kt", "elevator_deg",
                                        "stabilizer_deg", "theta_deg")}
INPUTS3 = ("az_g", "ax_g", "tas_kt")


def static_system(noise: float = 0.0):
    """y[t] = 2 + 3 az[t-1] + 1.5 ax[t] + 0.8 tas[t] az[t] - 0.6 ax[t]^2 (+ white noise)."""

    def system(s, rng):
        az, ax, tas = s["az_g"], s["ax_g"], s["tas_kt"]
        y = np.zeros_like(az)
        y[1:] = 2 + 3 * az[:-1] + 1.5 * ax[1:] + 0.8 * tas[1:] * az[1:] - 0.6 * ax[1:] ** 2
        return y + noise * rng.standard_normal(len(y))

    return system


TRUE_STATIC_TERMS = {"1", "az_g[t-1]", "ax_g[t]", "az_g[t]*tas_kt[t]", "ax_g[t]^2"}


def static_flights(n_flights=3, n=1500, noise=0.0, seed=1):
    return make_flights(static_system(noise), n_flights, n, seed=seed, inputs=INPUTS3, pole=0.6,
                        levels=LEVELS)


def disturbance_flights(n_flights=4, n=3000, seed=3):
    """y = u[t] + d[t], d a slow AR(1) disturbance: no true AR term, but y[t-1] has top ERR."""

    def system(s, rng):
        u = s["elevator_deg"]
        return u + 2.0 * smooth_noise(len(u), rng, 0.995)

    return make_flights(system, n_flights, n, seed=seed, inputs=("elevator_deg",), pole=0.9,
                        levels={"elevator_deg": (0.0, 0.0, 1.0)})


def raw_monomials(flight, terms, lag):
    """Raw (unscaled) regressor matrix of a flight from monomial strings, rows t >= lag."""
    df = flight.data
    n = len(df)
    cols = []
    for t in terms:
        col = np.ones(n - lag)
        for name, k in parse_term(t):
            col = col * df[name].to_numpy()[lag - k: n - k]
        cols.append(col)
    return np.column_stack(cols)


def fp_theta(tas):
    """Known parameter functions of the FP system (eq. 7), in raw units."""
    tas = np.asarray(tas, dtype=float)
    return np.column_stack([0.5 + 0.2 * tas, 2 + 0.5 * tas - 0.1 * tas**2, 1 - 0.3 * tas])


def fp_flights(n_flights=8, n=800, noise=0.0, seed=11, noise_per_flight=None):
    """y = th0(tas) + th1(tas) az[t] + th2(tas) ax[t-1]: parameters vary with airspeed."""
    counter = iter(range(10_000))

    def system(s, rng):
        th = fp_theta(s["tas_kt"])
        y = np.zeros_like(s["az_g"])
        y[1:] = th[1:, 0] + th[1:, 1] * s["az_g"][1:] + th[1:, 2] * s["ax_g"][:-1]
        k = next(counter)
        sd = noise if noise_per_flight is None else noise_per_flight[k]
        return y + sd * rng.standard_normal(len(y))

    levels = dict(LEVELS, tas_kt=(0.0, 1.5, 0.3))
    return make_flights(system, n_flights, n, seed=seed, inputs=INPUTS3, pole=0.6, levels=levels)


FP_TERMS = ["1", "az_g[t]", "ax_g[t-1]"]
