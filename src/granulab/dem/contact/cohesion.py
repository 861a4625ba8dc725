"""Cohesion slot: attractive normal forces that act at and near contact (SI units).

Sign convention: every function returns the *magnitude* [N] of an attraction along the
contact normal (>= 0); the kernels subtract it from the repulsive normal force.  ``s`` is
the surface gap [m]: the centre distance minus the radii (< 0 while overlapping; a wall
is a partner of infinite radius).  A model's interaction range (the largest gap at which
it acts) is declared in :func:`interaction_range`.
"""
from __future__ import annotations

import numpy as np

from ...backend import physics
from ..materials import P_HAMAKER, P_LB_LMAX, P_S_CUT, P_S_MIN
from .registry import C_LB, C_VDW


@physics
def van_der_waals_force(A, R_star, s, s_min, s_cut):
    """Van der Waals attraction of two spheres (Israelachvili), 003 eq (28):

        F_va = A / (12 delta^2) * d_a1 d_a2 / (d_a1 + d_a2) = A R* / (6 delta^2),

    A the Hamaker constant [J], delta the surface separation [m], d_a1, d_a2 the
    diameters, R* = R_1 R_2 / (R_1 + R_2) [m] (d_a1 d_a2 / (d_a1 + d_a2) = 2 R*).  A
    sphere and a plate: the limit d_a2 -> infinity, R* = R_1.

    delta = max(s, s_min): touching pairs (s <= s_min, overlaps included) feel the
    capped value A R* / (6 s_min^2) (the force diverges at contact otherwise); no force
    for s >= s_cut.  Returns the attraction magnitude [N].
    """
    if s >= s_cut:
        return 0.0
    delta = max(s, s_min)
    return A * R_star / (6.0 * delta * delta)


@physics(inline=True)  # reads the pair table: IR-inlined, else a real call per pair
def cohesion_force(coh_id, pp, mi, mj, s, R_star):
    """Attraction magnitude [N] of the cohesion model ``coh_id`` for materials (mi, mj)
    at surface gap s [m] with effective radius R_star [m]; 0 for ``C_NONE``.

    The dispatch of the cohesion slot: one line per model of
    :data:`.registry.COHESION_MODELS`.
    """
    if coh_id == C_VDW:
        return van_der_waals_force(pp[mi, mj, P_HAMAKER], R_star, s, pp[mi, mj, P_S_MIN],
                                   pp[mi, mj, P_S_CUT])
    return 0.0


def max_cohesion_force(coh_id: int, pp, mi: int, mj: int, R_star: float) -> float:
    """Largest attraction [N] of the pair (the capped value at s <= s_min)."""
    if coh_id == C_VDW:
        return van_der_waals_force(pp[mi, mj, P_HAMAKER], R_star, 0.0, pp[mi, mj, P_S_MIN],
                                   pp[mi, mj, P_S_CUT])
    return 0.0


def cohesion_potential(coh_id: int, pp, mi, mj, s, R_star):
    """Potential energy V(s) [J] of the attraction, zero at s >= s_cut (numpy arrays or
    scalars; mi, mj, s, R_star broadcast): V(s) = -int_s^s_cut F(s') ds'.

    Van der Waals (capped at s_min): for s_min <= s < s_cut,
    V = -(A R*/6)(1/s - 1/s_cut); below s_min the constant capped force adds
    -F_max (s_min - s).
    """
    s = np.asarray(s, dtype=float)
    if coh_id != C_VDW:
        return np.zeros(np.broadcast(s, R_star).shape)
    A = pp[mi, mj, P_HAMAKER]
    s_min = pp[mi, mj, P_S_MIN]
    s_cut = pp[mi, mj, P_S_CUT]
    k = A * R_star / 6.0
    sc = np.clip(s, s_min, s_cut)
    v = -k * (1.0 / sc - 1.0 / s_cut)
    below = np.minimum(s - s_min, 0.0)  # <= 0
    return np.where(s >= s_cut, 0.0, v + k / (s_min * s_min) * below)


def interaction_range(cohesion_id: int, pp: np.ndarray) -> float:
    """Largest surface gap [m] at which any pair of the table ``pp`` interacts: 0 for
    dry contact (a pair is computed while it overlaps), the largest cut-off gap s_cut for
    van der Waals, the largest bridge length ``max_bridge_length`` for the liquid bridge
    (whose rupture gap 001 eqs (22)-(23) is capped there; its force is not a function of
    the gap alone and is computed by :mod:`granulab.dem.bridges`, so
    :func:`cohesion_force` returns 0 for it).  The neighbour cutoff is
    r_i + r_j + this range + skin; walls and meshes use the same range."""
    if cohesion_id == C_VDW:
        return float(np.max(pp[..., P_S_CUT])) if pp.size else 0.0
    if cohesion_id == C_LB:
        return float(np.max(pp[..., P_LB_LMAX])) if pp.size else 0.0
    return 0.0
