"""Beetstra et al. (2007) mono- and polydisperse lattice-Boltzmann drag.

* monodisperse: 003 eqs (16)-(17);
* polydisperse with the per-size correction ``y_i = d_i / <d>``: seed 000, slide "final
  drag closure for mono-disperse and poly-disperse particles".

Normalisation.  Beetstra's ``F`` is the drag force alone divided by the Stokes drag at the
superficial slip, ``F_d = 3 pi mu_g d_p eps_g |w| F`` (003 eq (16):
``beta_p = 18 mu_g eps_g F m_p / (rho_p d_p^2) = 3 pi mu_g d_p eps_g F``).  The slide of
seed 000 instead normalises the *total* fluid force (drag + the mean pressure-gradient
force); its second bracket is ``F / eps_g`` (e.g. ``10 eps_s/eps_g^3`` against Beetstra's
``10 eps_s/eps_g^2``).  In a homogeneous suspension ``F_total = F_d / eps_g``, so the drag
alone is ``eps_g * F_total``: that is what :func:`drag_lb_polydisperse` returns, keeping
the common "drag only" convention (the pressure-gradient force ``-V_p grad p`` is applied
separately).
"""
from __future__ import annotations

import math

from granulab.backend import physics


@physics
def beetstra_inertial_bracket(eps_g, Re):
    """``(eps_g^-1 + 3 eps_s eps_g + 8.4 Re^-0.343) / (1 + 10^(3 eps_s) Re^-(1 + 4 eps_s)/2)``.

    The Re-dependent factor shared by 003 eq (17) and seed 000 (its printed exponent
    ``-0.5 - 2 eps_s`` in 003 equals ``-(1 + 4 eps_s)/2`` in 000).  ``Re > 0``.
    """
    eps_s = 1.0 - eps_g
    num = 1.0 / eps_g + 3.0 * eps_s * eps_g + 8.4 * Re ** -0.343
    den = 1.0 + 10.0 ** (3.0 * eps_s) * Re ** (-0.5 * (1.0 + 4.0 * eps_s))
    return num / den


@physics
def beetstra_F(eps_g, Re_p):
    """Dimensionless drag ``F(eps_g, Re_p)`` of Beetstra et al. (003 eq (17)) [-].

    ``F = 10 eps_s/eps_g^2 + eps_g^2 (1 + 1.5 sqrt(eps_s))
    + 0.413 Re_p / (24 eps_g^2) * bracket(eps_g, Re_p)``, ``Re_p`` with ``eps_g`` (003 eq (13)).
    ``F -> 1`` for ``eps_g -> 1, Re_p -> 0``.
    """
    eps_s = 1.0 - eps_g
    F = 10.0 * eps_s / (eps_g * eps_g) + eps_g * eps_g * (1.0 + 1.5 * math.sqrt(eps_s))
    if Re_p > 0.0:
        F += 0.413 * Re_p / (24.0 * eps_g * eps_g) * beetstra_inertial_bracket(eps_g, Re_p)
    return F


@physics
def drag_beetstra(eps_g, Re_p, d_p, mu_g, y_i):
    """Beetstra drag per particle ``beta_p = 3 pi mu_g d_p eps_g F(eps_g, Re_p)`` [kg/s].

    003 eq (16) with ``m_p = rho_p pi d_p^3 / 6``.  Continuous in ``eps_g`` and ``Re_p``;
    Stokes limit ``3 pi mu_g d_p``; ``y_i`` unused.
    """
    return 3.0 * math.pi * mu_g * d_p * eps_g * beetstra_F(eps_g, Re_p)


@physics
def polydisperse_size_factor(eps_g, y_i):
    """Per-size correction ``eps_g y_i + eps_s y_i^2 + 0.064 eps_g y_i^3`` (seed 000) [-].

    ``y_i = d_i / <d>``.  At ``y_i = 1`` it equals ``1 + 0.064 eps_g``, not 1, exactly as
    printed (so the closure is 6.4 % above Stokes for an isolated sphere).
    """
    eps_s = 1.0 - eps_g
    return eps_g * y_i + eps_s * y_i * y_i + 0.064 * eps_g * y_i * y_i * y_i


@physics
def lb_total_force_bracket(eps_g, Re):
    """Second bracket of the seed-000 closure (total force / Stokes drag at the superficial slip).

    ``10 eps_s/eps_g^3 + eps_g + 1.5 eps_g eps_s^(1/2)
    + 0.413 Re / (24 eps_g^3) * bracket(eps_g, Re)``  (= Beetstra ``F / eps_g``).
    """
    eps_s = 1.0 - eps_g
    e3 = eps_g * eps_g * eps_g
    G = 10.0 * eps_s / e3 + eps_g + 1.5 * eps_g * math.sqrt(eps_s)
    if Re > 0.0:
        G += 0.413 * Re / (24.0 * e3) * beetstra_inertial_bracket(eps_g, Re)
    return G


@physics
def drag_lb_polydisperse(eps_g, Re_p, d_p, mu_g, y_i):
    """Polydisperse LB closure of seed 000 per particle, drag only, ``beta_p`` [kg/s].

    Seed 000: ``F_total,i / (3 pi mu_g d_i eps_g w) = size_factor(eps_g, y_i) * G(eps_g, Re)``;
    drag alone ``F_d,i = eps_g F_total,i``, hence
    ``beta_p = 3 pi mu_g d_i eps_g^2 size_factor(eps_g, y_i) G(eps_g, Re)``.
    ``d_p = d_i`` is this particle's diameter and ``Re_p`` its own Reynolds number
    (``eps_g rho_g |w| d_i / mu_g``); the bracket ``G`` is evaluated at the Reynolds number
    of the mean diameter, ``Re = Re_p / y_i`` (Beetstra et al. 2007: ``Re`` based on ``<d>``).
    """
    Re = Re_p / y_i
    return (3.0 * math.pi * mu_g * d_p * eps_g * eps_g
            * polydisperse_size_factor(eps_g, y_i) * lb_total_force_bracket(eps_g, Re))
