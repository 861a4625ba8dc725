"""Koch & Hill (2001) lattice-Boltzmann drag, 003 eqs (12)-(15)."""
from __future__ import annotations

import math

from granulab.backend import physics

#: Solids fraction at which F_0 switches to the dense form, 003 eq (14).
KOCH_HILL_EPS_S_SWITCH = 0.4


@physics
def koch_hill_f0(eps_s):
    """Stokes-flow drag function ``F_0(eps_s)`` (003 eq (14)) [-].

    ``(1 + 3 sqrt(eps_s/2) + 2.109 eps_s ln eps_s + 16.14 eps_s)
    / (1 + 0.681 eps_s - 8.48 eps_s^2 + 8.14 eps_s^3)`` for ``eps_s < 0.4``,
    ``10 eps_s / eps_g^3`` otherwise.  ``F_0(0) = 1``.  The two branches differ by 0.75 %
    at ``eps_s = 0.4`` (18.38 vs 18.52), a jump the paper does not mention.
    """
    if eps_s <= 0.0:
        return 1.0
    if eps_s < KOCH_HILL_EPS_S_SWITCH:
        num = 1.0 + 3.0 * math.sqrt(0.5 * eps_s) + 2.109 * eps_s * math.log(eps_s) + 16.14 * eps_s
        den = 1.0 + 0.681 * eps_s - 8.48 * eps_s * eps_s + 8.14 * eps_s * eps_s * eps_s
        return num / den
    eps_g = 1.0 - eps_s
    return 10.0 * eps_s / (eps_g * eps_g * eps_g)


@physics
def koch_hill_f3(eps_s):
    """Inertial drag function ``F_3 = 0.0673 + 0.212 eps_s + 0.0232 / eps_g^5`` (003 eq (15))."""
    return 0.0673 + 0.212 * eps_s + 0.0232 / (1.0 - eps_s) ** 5


@physics
def drag_koch_hill(eps_g, Re_p, d_p, mu_g, y_i):
    """Koch-Hill drag per particle, ``beta_p`` [kg/s] (003 eqs (12)-(15)).

    003 eq (12) is already per particle (it carries ``V_p / eps_p``):
    ``beta_p = 18 mu_g eps_g^2 eps_s / d_p^2 (F_0 + 1/2 F_3 eps_g Re_s) V_p / eps_s
    = 3 pi mu_g d_p eps_g^2 (F_0 + 1/2 F_3 Re_p)`` with ``Re_p = eps_g Re_s`` (003 eq (13)).
    Stokes limit ``3 pi mu_g d_p``; ``y_i`` unused.
    """
    eps_s = 1.0 - eps_g
    return 3.0 * math.pi * mu_g * d_p * eps_g * eps_g * (
        koch_hill_f0(eps_s) + 0.5 * koch_hill_f3(eps_s) * Re_p
    )
