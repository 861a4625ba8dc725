"""Isolated-sphere drag (Schiller-Naumann) and the particle Reynolds number.

Convention shared by every closure in :mod:`granulab.coupling.drag` (see its docstring):
``beta_p`` [kg/s] per particle, drag force only, ``F_drag = beta_p * (u_g - v_p)``, with
``Re_p = eps_g * rho_g * |u_g - v_p| * d_p / mu_g`` (001 eq (7), 003 eq (13)).
"""
from __future__ import annotations

import math

from granulab.backend import physics

#: Reynolds number above which C_D = 0.44 (Newton regime), 003 eq (8).
RE_NEWTON = 1000.0


@physics
def particle_reynolds(eps_g, rho_g, slip, d_p, mu_g):
    """Particle Reynolds number with the gas fraction, 001 eq (7) / 003 eq (13).

    ``Re_p = eps_g rho_g |u_g - v_p| d_p / mu_g``; ``slip = |u_g - v_p|`` [m/s],
    ``rho_g`` [kg/m^3], ``d_p`` [m], ``mu_g`` [Pa s]; returns [-].
    """
    return eps_g * rho_g * slip * d_p / mu_g


@physics
def schiller_naumann_cd_re(Re):
    """``C_D * Re`` of an isolated sphere (Schiller & Naumann 1933; 003 eq (8)).

    ``C_D = 24/Re (1 + 0.15 Re^0.687)`` for ``Re < 1000`` and ``0.44`` above; the product
    ``C_D Re`` is returned so that ``Re = 0`` is regular (Stokes: 24).
    """
    if Re < RE_NEWTON:
        return 24.0 * (1.0 + 0.15 * Re ** 0.687)
    return 0.44 * Re


@physics
def drag_schiller_naumann(eps_g, Re_p, d_p, mu_g, y_i):
    """Single-sphere drag, no crowding correction: ``beta_p`` [kg/s].

    ``F = 1/2 C_D rho_g (pi d_p^2/4) |w| w`` with ``w = u_g - v_p`` and
    ``C_D(Re)`` of Schiller-Naumann evaluated at the slip Reynolds number without the gas
    fraction, ``Re = Re_p / eps_g`` (003 eq (9)).  With ``rho_g |w| d_p = Re mu_g``:
    ``beta_p = pi/8 mu_g d_p (C_D Re)``; Stokes limit ``3 pi mu_g d_p``.
    ``eps_g`` only converts Re_p; ``y_i`` is unused (common signature).
    """
    Re = Re_p / eps_g
    return math.pi / 8.0 * mu_g * d_p * schiller_naumann_cd_re(Re)
