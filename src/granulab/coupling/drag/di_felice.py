"""Di Felice (1994) drag, 001 eqs (5)-(8)."""
from __future__ import annotations

import math

from granulab.backend import physics


@physics
def di_felice_exponent(Re_p):
    """Voidage exponent ``chi = 3.7 - 0.65 exp(-(1.5 - log10 Re_p)^2 / 2)`` (001 eq (8)).

    (Printed as ``beta`` in 001; renamed here to avoid confusion with the momentum exchange
    coefficient.)  ``Re_p -> 0`` gives the limit 3.7.
    """
    if Re_p <= 0.0:
        return 3.7
    a = 1.5 - math.log10(Re_p)
    return 3.7 - 0.65 * math.exp(-0.5 * a * a)


@physics
def di_felice_cd(Re_p):
    """Dallavalle drag coefficient ``C_D = (0.63 + 4.8 / sqrt(Re_p))^2`` (001 eq (6)); Re_p > 0."""
    c = 0.63 + 4.8 / math.sqrt(Re_p)
    return c * c


@physics
def drag_di_felice(eps_g, Re_p, d_p, mu_g, y_i):
    """Di Felice drag per particle, ``beta_p`` [kg/s] (001 eqs (5)-(8)).

    ``F = 1/8 C_D rho_g pi d_p^2 |w| w eps_g^(2 - chi)`` (001 eq (5)) with ``Re_p`` of
    001 eq (7) (includes ``eps_g``), so ``rho_g |w| d_p = Re_p mu_g / eps_g`` and
    ``beta_p = pi/8 mu_g d_p (C_D Re_p) eps_g^(1 - chi)``, ``C_D Re_p = (0.63 sqrt(Re_p) + 4.8)^2``.
    Stokes limit (``eps_g = 1``, ``Re_p -> 0``): ``4.8^2/24 * 3 pi mu_g d_p = 0.96 * 3 pi mu_g d_p``.
    This is the drag force alone; the pressure-gradient force is applied separately.
    ``y_i`` is unused (common signature).
    """
    chi = di_felice_exponent(Re_p)
    c = 0.63 * math.sqrt(Re_p) + 4.8
    return math.pi / 8.0 * mu_g * d_p * c * c * eps_g ** (1.0 - chi)
