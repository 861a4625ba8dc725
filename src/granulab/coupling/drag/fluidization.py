"""Closed-form fluidisation relations and the terminal velocity (host side, for validation).

These are plain Python (not kernels): reference values for tests and for the similarity
scaling in :mod:`granulab.scaling`.  SI units throughout.
"""
from __future__ import annotations

import math

from scipy.optimize import brentq

from granulab.errors import CaseError

from .registry import DRAG_NONE, drag_coefficient, drag_model_id

#: default gravitational acceleration [m/s^2]
STANDARD_GRAVITY = 9.81

#: Re_mf = sqrt(C1^2 + C2 Ar) - C1: Wen & Yu (1966)
WEN_YU_C1, WEN_YU_C2 = 33.7, 0.0408
#: ... and the coarse-particle constants used in 002 eq (14) (Chitester et al. 1984, via Rhodes)
CHITESTER_C1, CHITESTER_C2 = 28.7, 0.0494


class DragInputError(CaseError):
    """A drag / fluidisation input outside its physical range."""


def require_positive(name: str, value: float, unit: str = "") -> float:
    """Return ``float(value)`` or raise :class:`DragInputError` naming it (must be finite and > 0)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DragInputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise DragInputError(f"{name} = {value!r} {unit}".rstrip() + "; allowed: finite and > 0")
    return v


def require_gas_fraction(name: str, value: float) -> float:
    """Return ``float(value)`` or raise unless ``0 < value <= 1``."""
    v = require_positive(name, value)
    if v > 1.0:
        raise DragInputError(f"{name} = {value!r}; allowed: 0 < {name} <= 1")
    return v


def require_heavier(rho_p: float, rho_g: float) -> None:
    """Raise unless the particle is denser than the gas (needed for Ar > 0)."""
    if rho_p <= rho_g:
        raise DragInputError(
            f"rho_p = {rho_p!r} kg/m^3 must exceed rho_g = {rho_g!r} kg/m^3 (particle must sink)"
        )


def archimedes_number(d_p: float, rho_p: float, rho_g: float, mu_g: float,
                      g: float = STANDARD_GRAVITY) -> float:
    """``Ar = g d_p^3 rho_g (rho_p - rho_g) / mu_g^2`` [-] (002 eq (13), 004 eq (7) with ``nu = mu/rho_g``)."""
    d_p = require_positive("d_p", d_p, "m")
    rho_p = require_positive("rho_p", rho_p, "kg/m^3")
    rho_g = require_positive("rho_g", rho_g, "kg/m^3")
    mu_g = require_positive("mu_g", mu_g, "Pa s")
    g = require_positive("g", g, "m/s^2")
    require_heavier(rho_p, rho_g)
    return g * d_p ** 3 * rho_g * (rho_p - rho_g) / mu_g ** 2


def re_mf_from_archimedes(Ar: float, C1: float = WEN_YU_C1, C2: float = WEN_YU_C2) -> float:
    """Minimum-fluidisation Reynolds number ``Re_mf = sqrt(C1^2 + C2 Ar) - C1`` [-].

    Defaults: Wen & Yu (1966), 33.7 and 0.0408; 002 eq (14) uses 28.7 and 0.0494.
    """
    Ar = require_positive("Ar", Ar)
    return math.sqrt(C1 * C1 + C2 * Ar) - C1


def wen_yu_umf(d_p: float, rho_p: float, rho_g: float, mu_g: float,
               g: float = STANDARD_GRAVITY) -> float:
    """Minimum fluidisation velocity of Wen & Yu (1966), ``U_mf = Re_mf mu_g / (rho_g d_p)`` [m/s]."""
    Ar = archimedes_number(d_p, rho_p, rho_g, mu_g, g)
    return re_mf_from_archimedes(Ar) * mu_g / (rho_g * d_p)


def ergun_pressure_gradient(U: float, eps: float, d_p: float, mu: float, rho: float) -> float:
    """Ergun (1952) pressure drop per bed length ``-dp/dz`` [Pa/m] at superficial velocity ``U``.

    ``150 mu U (1-eps)^2 / (eps^3 d_p^2) + 1.75 rho U^2 (1-eps) / (eps^3 d_p)``.  This is
    ``n beta_p (U/eps) / eps`` with the per-particle ``drag_ergun`` and ``n = eps_s/V_p``:
    the bed carries the total fluid force ``F_d / eps`` per particle.
    """
    U = require_positive("U", U, "m/s")
    eps = require_gas_fraction("eps", eps)
    d_p = require_positive("d_p", d_p, "m")
    mu = require_positive("mu", mu, "Pa s")
    rho = require_positive("rho", rho, "kg/m^3")
    eps_s = 1.0 - eps
    return (150.0 * mu * U * eps_s ** 2 / (eps ** 3 * d_p ** 2)
            + 1.75 * rho * U ** 2 * eps_s / (eps ** 3 * d_p))


def stokes_terminal_velocity(d_p: float, rho_p: float, rho_g: float, mu_g: float,
                             g: float = STANDARD_GRAVITY) -> float:
    """Stokes settling velocity ``u_t = (rho_p - rho_g) g d_p^2 / (18 mu_g)`` [m/s]."""
    return (rho_p - rho_g) * g * d_p ** 2 / (18.0 * mu_g)


def terminal_velocity(model: str | int, d_p: float, rho_p: float, rho_g: float, mu_g: float,
                      eps_g: float = 1.0, g: float = STANDARD_GRAVITY, y_i: float = 1.0) -> float:
    """Terminal slip velocity ``u_t`` [m/s] of one sphere under drag closure ``model``.

    Solves (scipy ``brentq``) ``beta_p(eps_g, Re_p(u), d_p, mu_g, y_i) u = (rho_p - rho_g) V_p g``
    with ``Re_p = eps_g rho_g u d_p / mu_g``: the drag balances weight minus the buoyancy of
    the hydrostatic gas pressure gradient (``-V_p grad p = rho_g V_p g``).  ``eps_g < 1``
    gives the slip of a particle in a cell of that gas fraction under the same balance.
    """
    mid = drag_model_id(model)
    if mid == DRAG_NONE:
        raise DragInputError("terminal_velocity: drag model 'none' has no terminal velocity")
    d_p = require_positive("d_p", d_p, "m")
    rho_p = require_positive("rho_p", rho_p, "kg/m^3")
    rho_g = require_positive("rho_g", rho_g, "kg/m^3")
    mu_g = require_positive("mu_g", mu_g, "Pa s")
    g = require_positive("g", g, "m/s^2")
    eps_g = require_gas_fraction("eps_g", eps_g)
    y_i = require_positive("y_i", y_i)
    require_heavier(rho_p, rho_g)
    weight = (rho_p - rho_g) * math.pi * d_p ** 3 / 6.0 * g

    def residual(u: float) -> float:
        Re_p = eps_g * rho_g * u * d_p / mu_g
        return drag_coefficient(mid, eps_g, Re_p, d_p, mu_g, y_i) * u - weight

    u_hi = stokes_terminal_velocity(d_p, rho_p, rho_g, mu_g, g)
    for _ in range(200):
        if residual(u_hi) > 0.0:
            break
        u_hi *= 2.0
    else:  # pragma: no cover - every closure grows without bound in u
        raise DragInputError(f"terminal_velocity: no bracket found for model {model!r}")
    return brentq(residual, 0.0, u_hi, xtol=1e-15 * u_hi, rtol=1e-13, maxiter=500)
