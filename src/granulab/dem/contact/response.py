"""One contact: the slots' laws (normal, tangential, rolling, cohesion) for a given
normal and overlap.

Shared by particle-particle and particle-wall contacts (a wall is a partner of infinite
mass and radius: R* = R_i, m* = m_i, 003 §3.3).  Each slot is one physics function that
dispatches on its model id through the named constants of :mod:`.registry`
(:func:`normal_force`, :func:`tangential_force`, :func:`rolling_torque`,
:func:`.cohesion.cohesion_force`); :func:`contact_response` chains them once per
touching pair and side.
"""
from __future__ import annotations

import math

from ...backend import physics
from ..materials import (P_ALPHA, P_CN_LIN, P_CT_LIN, P_E_N, P_E_PARTLY_WET, P_E_STAR,
                         P_E_WET, P_G_STAR, P_KN_LIN, P_KT_LIN, P_MU_R, P_MU_S, P_ROLL_DAMP)
from .cohesion import cohesion_force
from .normal import (hertz_contact_radius, hertz_normal_force, hertz_tangent_stiffness,
                     linear_damping_coefficient, linear_normal_force, wet_restitution)
from .registry import C_NONE, N_HERTZ, R_CDT, R_NONE, T_MINDLIN, T_NONE
from .rolling import constant_torque_rolling, epsd_rolling, rolling_part
from .tangential import coulomb_spring_force, mindlin_stiffness


@physics(inline=True)
def normal_force(normal_id, pp, mi, mj, delta, a, v_n, m_star, phi_i, phi_j):
    """Normal slot: repulsive normal force [N] (> 0 pushes apart) at overlap delta [m],
    overlap rate v_n [m/s], Hertz contact radius a [m] (Hertz only).  With wet
    restitution on for the pair (``restitution_wet`` > 0, linear model; the builder
    refuses it with Hertz) and wetted fractions phi_i, phi_j >= 0 the dashpot is that of
    the restitution :func:`.normal.wet_restitution` (000), exact for the linear law
    (003 eq (19)); phi_i < 0: no wetted fractions (dry dashpot)."""
    if normal_id == N_HERTZ:
        return hertz_normal_force(delta, a, v_n, pp[mi, mj, P_E_STAR], m_star, pp[mi, mj, P_ALPHA])
    k_n = pp[mi, mj, P_KN_LIN]
    e3 = pp[mi, mj, P_E_WET]
    if e3 > 0.0 and phi_i >= 0.0:
        e1 = pp[mi, mj, P_E_N]
        e2 = pp[mi, mj, P_E_PARTLY_WET]
        if e2 <= 0.0:
            e2 = 0.5 * (e1 + e3)
        eta_n = linear_damping_coefficient(wet_restitution(e1, e2, e3, phi_i, phi_j), m_star, k_n)
    else:
        eta_n = pp[mi, mj, P_CN_LIN] * math.sqrt(m_star * k_n)
    return linear_normal_force(delta, v_n, k_n, eta_n)


@physics(inline=True)
def tangential_force(tang_id, pp, mi, mj, a, vtx, vty, vtz, nx, ny, nz, s0, s1, s2, Fn,
                     m_star, dt):
    """Tangential slot: (Ftx, Fty, Ftz, s0, s1, s2, |F_t|) from the tangential relative
    velocity v_t [m/s], the spring s [m] and the Coulomb limit on Fn [N]."""
    if tang_id == T_MINDLIN:
        k_t = mindlin_stiffness(a, pp[mi, mj, P_G_STAR])
        # 001 eq (14): eta_t = 2 alpha sqrt(m* k_t), alpha from the restitution
        eta_t = 2.0 * pp[mi, mj, P_ALPHA] * math.sqrt(m_star * k_t)
    else:
        k_t = pp[mi, mj, P_KT_LIN]
        # 003 eq (26): effective mass (2/7) m_AB for the tangential oscillator
        eta_t = pp[mi, mj, P_CT_LIN] * math.sqrt(2.0 / 7.0 * m_star * k_t)
    return coulomb_spring_force(vtx, vty, vtz, nx, ny, nz, s0, s1, s2, k_t, eta_t,
                                pp[mi, mj, P_MU_S], Fn, dt)


@physics(inline=True)
def rolling_torque(roll_id, normal_id, pp, mi, mj, a, wx, wy, wz, nx, ny, nz, r0, r1, r2,
                   R_star, I_star, Fn, dt):
    """Rolling slot: (Mrx, Mry, Mrz, r0, r1, r2) from the rolling relative angular
    velocity w [rad/s] (normal part removed) and the spring torque r [N m] (epsd)."""
    mu_r = pp[mi, mj, P_MU_R]
    if roll_id == R_CDT:
        w = math.sqrt(wx * wx + wy * wy + wz * wz)
        # cap: one step of this torque must not reverse the relative rotation
        cap = w * I_star / dt
        mrx, mry, mrz = constant_torque_rolling(wx, wy, wz, mu_r, R_star, Fn, cap)
        return mrx, mry, mrz, r0, r1, r2
    if normal_id == N_HERTZ:
        k_n_tan = hertz_tangent_stiffness(a, pp[mi, mj, P_E_STAR])
    else:
        k_n_tan = pp[mi, mj, P_KN_LIN]
    k_r = 2.25 * k_n_tan * mu_r * mu_r * R_star * R_star
    eta_r = 2.0 * pp[mi, mj, P_ROLL_DAMP] * math.sqrt(I_star * k_r)
    return epsd_rolling(wx, wy, wz, nx, ny, nz, r0, r1, r2, k_r, eta_r, mu_r, R_star, Fn, dt)


@physics(inline=True)
def contact_response(normal_id, tang_id, roll_id, coh_id, pp, mi, mj, delta, nx, ny, nz,
                     vrx, vry, vrz, wrx, wry, wrz, R_star, m_star, I_star, s0, s1, s2,
                     r0, r1, r2, dt, phi_i, phi_j):
    """Forces of one touching contact on partner i.

    Parameters
    ----------
    normal_id, tang_id, roll_id, coh_id : model ids (:mod:`.registry`)
    pp : (n_mat, n_mat, PAIR_WIDTH) pair table; mi, mj material ids
    delta : overlap [m] (> 0);  n : unit normal from partner j to i
    vr : relative velocity of the contact points, i minus j [m/s]
    wr : relative angular velocity omega_i - omega_j [rad/s]
    R_star, m_star : effective radius [m] and mass [kg]
    I_star : effective moment of inertia 1/(1/I_i + 1/I_j) [kg m^2] (rolling cap/damping)
    s : tangential spring [m];  r : rolling spring torque [N m] (epsd)
    phi_i, phi_j : wetted surface fractions [-] for the wet restitution (< 0: none)

    Returns
    -------
    (Fn, Ftx, Fty, Ftz, Mrx, Mry, Mrz, s0, s1, s2, r0, r1, r2, Ft):
    normal force on i along +n [N] (contact repulsion minus the cohesive attraction at
    gap -delta), tangential force on i [N], rolling torque on i [N m], updated springs,
    |F_t| [N].  The Coulomb and rolling limits use the contact repulsion alone.
    """
    # normal relative velocity: overlap rate, > 0 approaching (n points j -> i)
    vn_dot = vrx * nx + vry * ny + vrz * nz
    v_n = -vn_dot
    a = 0.0  # Hertz contact radius: the one square root of the Hertz-Mindlin terms
    if normal_id == N_HERTZ or tang_id == T_MINDLIN:
        a = hertz_contact_radius(delta, R_star)
    Fn = normal_force(normal_id, pp, mi, mj, delta, a, v_n, m_star, phi_i, phi_j)

    ftx = 0.0
    fty = 0.0
    ftz = 0.0
    ft = 0.0
    if tang_id != T_NONE:
        vtx = vrx - vn_dot * nx
        vty = vry - vn_dot * ny
        vtz = vrz - vn_dot * nz
        ftx, fty, ftz, s0, s1, s2, ft = tangential_force(
            tang_id, pp, mi, mj, a, vtx, vty, vtz, nx, ny, nz, s0, s1, s2, Fn, m_star, dt)

    mrx = 0.0
    mry = 0.0
    mrz = 0.0
    if roll_id != R_NONE:
        wx, wy, wz = rolling_part(wrx, wry, wrz, nx, ny, nz)
        mrx, mry, mrz, r0, r1, r2 = rolling_torque(
            roll_id, normal_id, pp, mi, mj, a, wx, wy, wz, nx, ny, nz, r0, r1, r2,
            R_star, I_star, Fn, dt)
    if coh_id != C_NONE:
        Fn -= cohesion_force(coh_id, pp, mi, mj, -delta, R_star)
    return Fn, ftx, fty, ftz, mrx, mry, mrz, s0, s1, s2, r0, r1, r2, ft
