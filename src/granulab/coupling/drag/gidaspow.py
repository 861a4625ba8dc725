"""Ergun, Wen-Yu, Gidaspow (switch at eps_g = 0.8) and the Huilin-Gidaspow blend.

Sources: 003 eqs (7)-(11); 002 eqs (9)-(10).  The papers give the per-volume coefficient
``beta`` [kg/(m^3 s)] of ``S = beta (u_g - v_p)``; the per-particle coefficient is
``beta_p = beta V_p / eps_s`` (004 eq (1): ``V_i beta_m / eps_p``), ``V_p = pi d_p^3 / 6``.
It is written out per particle below so that ``eps_s -> 0`` is regular.

The slip Reynolds number of 003 eq (9) has no gas fraction, ``Re_s = rho_g |w| d_p/mu_g``;
with the common ``Re_p = eps_g Re_s``: ``rho_g |w| = Re_p mu_g / (eps_g d_p)``.

Wen-Yu follows Gidaspow (1994): ``beta = 3/4 C_D eps_s eps_g rho_g |w| eps_g^-2.65 / d_p``
with ``C_D = C_D(eps_g Re_s)`` of 003 eq (8), switching to 0.44 at ``eps_g Re_s = 1000``.
003 eq (7) as printed lacks the ``eps_g`` factor, and 002 eq (10) carries
``eps_g^-3.65``; both differ from Gidaspow (1994) by a factor ``eps_g^-1`` (see tests).
"""
from __future__ import annotations

import math

from granulab.backend import physics

from .single_sphere import schiller_naumann_cd_re

#: Gas fraction below which Gidaspow uses Ergun, 003 eq (7).
GIDASPOW_EPS_SWITCH = 0.8


@physics
def drag_ergun(eps_g, Re_p, d_p, mu_g, y_i):
    """Ergun (1952) packed-bed drag per particle, ``beta_p`` [kg/s] (003 eq (7), dense).

    ``beta = 150 eps_s^2 mu_g/(eps_g d_p^2) + 1.75 eps_s rho_g |w| / d_p``;
    ``beta_p = beta V_p/eps_s = pi mu_g d_p (150 eps_s + 1.75 Re_p) / (6 eps_g)``.
    No isolated-sphere limit (vanishes for eps_s -> 0, Re_p -> 0); ``y_i`` unused.
    """
    eps_s = 1.0 - eps_g
    return math.pi * mu_g * d_p * (150.0 * eps_s + 1.75 * Re_p) / (6.0 * eps_g)


@physics
def drag_wen_yu(eps_g, Re_p, d_p, mu_g, y_i):
    """Wen & Yu (1966) drag as used by Gidaspow (1994), ``beta_p`` [kg/s] (003 eqs (7)-(8)).

    ``beta = 3/4 C_D eps_s eps_g rho_g |w| eps_g^-2.65 / d_p`` with
    ``C_D = 24/Re_p (1 + 0.15 Re_p^0.687)`` (``Re_p = eps_g Re_s < 1000``), else 0.44;
    ``beta_p = beta V_p / eps_s = pi/8 mu_g d_p (C_D Re_p) eps_g^-2.65``.
    Stokes limit ``3 pi mu_g d_p`` at ``eps_g = 1``; ``y_i`` unused.
    """
    return math.pi / 8.0 * mu_g * d_p * schiller_naumann_cd_re(Re_p) * eps_g ** -2.65


@physics
def drag_gidaspow(eps_g, Re_p, d_p, mu_g, y_i):
    """Gidaspow (1994): Ergun for ``eps_g < 0.8``, Wen-Yu otherwise (003 eq (7), 002 eqs (9)-(10)).

    Discontinuous at ``eps_g = 0.8`` (the known jump; in the Stokes regime
    Ergun/Wen-Yu = 7.5 / (18 * 0.2 * 0.8^-2.65) = 1.153).  Returns ``beta_p`` [kg/s].
    """
    if eps_g < GIDASPOW_EPS_SWITCH:
        return drag_ergun(eps_g, Re_p, d_p, mu_g, y_i)
    return drag_wen_yu(eps_g, Re_p, d_p, mu_g, y_i)


@physics
def huilin_gidaspow_weight(eps_s):
    """Blending function ``phi_gs = arctan(150 * 1.75 (0.2 - eps_s)) / pi + 0.5`` (003 eq (10)).

    ``phi_gs -> 1`` (Wen-Yu) for dilute, ``-> 0`` (Ergun) for dense; 0.5 at ``eps_s = 0.2``.
    """
    return math.atan(150.0 * 1.75 * (0.2 - eps_s)) / math.pi + 0.5


@physics
def drag_huilin_gidaspow(eps_g, Re_p, d_p, mu_g, y_i):
    """Huilin & Gidaspow (2003) continuous blend, ``beta_p`` [kg/s] (003 eqs (10)-(11)).

    ``beta = (1 - phi_gs) beta_Ergun + phi_gs beta_WenYu``; continuous in ``eps_g``.
    """
    phi = huilin_gidaspow_weight(1.0 - eps_g)
    return (1.0 - phi) * drag_ergun(eps_g, Re_p, d_p, mu_g, y_i) + phi * drag_wen_yu(
        eps_g, Re_p, d_p, mu_g, y_i
    )
