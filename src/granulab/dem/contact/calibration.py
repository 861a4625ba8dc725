"""Damping factor alpha(e) calibrated so the achieved restitution equals the input.

For the Hertz law with eta_n = 2 alpha sqrt(m* k_n) delta^(1/4) (001 eqs (11), (13)) the
equation of motion of the overlap, m* x'' = -k_n x^(3/2) - 2 alpha sqrt(m* k_n) x^(1/4) x',
becomes parameter-free apart from alpha after scaling x = X xi, t = T tau with
X = (m* v0^2 / k_n)^(2/5), T = X / v0:

    xi'' = -xi^(3/2) - 2 alpha xi^(1/4) xi',   xi(0) = 0, xi'(0) = 1,

so e = -xi'(tau_end) depends on alpha only.  We integrate it accurately (the singular
start is handled by a short series solution), tabulate e(alpha) once and invert with
Brent's method.  The closed form commonly used, alpha = -sqrt(5/6) ln e / sqrt(ln^2 e +
pi^2) (the linear-oscillator result), is off by several per cent at low e; this is exact
for the integrated law.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


def _hertz_rebound(alpha: float) -> float:
    """Restitution of the dimensionless damped Hertz contact for damping ``alpha``."""
    if alpha <= 0.0:
        return 1.0
    # series start near the singular origin: xi = tau, xi' = 1 - 1.6 alpha tau^(5/4)
    # (leading damping correction, from xi'' ~ -2 alpha tau^(1/4)).
    tau0 = 1e-6
    y0 = [tau0, 1.0 - 1.6 * alpha * tau0 ** 1.25]

    def rhs(_t, y):
        xi = max(y[0], 0.0)
        return [y[1], -(xi ** 1.5) - 2.0 * alpha * xi ** 0.25 * y[1]]

    def leave(_t, y):
        return y[0]

    leave.terminal = True
    leave.direction = -1
    sol = solve_ivp(rhs, (tau0, 50.0), y0, events=leave, rtol=1e-11, atol=1e-13,
                    method="DOP853")
    if not sol.t_events[0].size:  # fully damped: never separates
        return 0.0
    return float(-sol.y_events[0][0][1])


@functools.lru_cache(maxsize=1024)
def hertz_alpha(e: float) -> float:
    """Damping factor alpha in 001 eq (13) giving restitution ``e`` exactly (0 < e <= 1)."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution coefficient must be in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    lo, hi = 0.0, 0.05
    while _hertz_rebound(hi) > e:
        hi *= 2.0
        if hi > 1e3:
            raise ValueError(f"restitution {e} too small to calibrate")
    return brentq(lambda a: _hertz_rebound(a) - e, lo, hi, xtol=1e-12, rtol=1e-12)


def hertz_alpha_closed_form(e: float) -> float:
    """The usual approximation sqrt(5/6)-scaled linear-oscillator value (for reference)."""
    ln_e = math.log(e)
    return -math.sqrt(5.0 / 6.0) * ln_e / math.sqrt(ln_e ** 2 + math.pi ** 2)


def hertz_rebound_restitution(alpha: float) -> float:
    """Public wrapper: achieved restitution of the integrated Hertz law for ``alpha``."""
    return _hertz_rebound(alpha)


def hertz_alpha_table(e_values: np.ndarray) -> np.ndarray:
    """Vectorised :func:`hertz_alpha` (cached per value)."""
    return np.array([hertz_alpha(float(e)) for e in np.asarray(e_values).ravel()])
