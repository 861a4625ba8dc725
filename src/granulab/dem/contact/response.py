"""One contact: normal + tangential + rolling response for a given normal and overlap.

Shared by particle-particle and particle-wall contacts (a wall is a partner of infinite
mass and radius: R* = R_i, m* = m_i, 003 §3.3).  Kernels call :func:`contact_response`
once per touching pair and side; it branches on the model ids of the registries.
"""
from __future__ import annotations

import math

from ...backend import physics
from ..materials import (P_ALPHA, P_CN_LIN, P_CT_LIN, P_E_STAR, P_G_STAR, P_KN_LIN,
                         P_KT_LIN, P_MU_R, P_MU_S, P_ROLL_DAMP)
from .normal import (hertz_contact_radius, hertz_normal_force, hertz_tangent_stiffness,
                     linear_normal_force)
from .rolling import constant_torque_rolling, epsd_rolling, rolling_part
from .tangential import coulomb_spring_force, mindlin_stiffness


@physics(inline=True)
def contact_response(normal_id, tang_id, roll_id, pp, mi, mj, delta, nx, ny, nz,
                     vrx, vry, vrz, wrx, wry, wrz, R_star, m_star, I_star, s0, s1, s2,
                     r0, r1, r2, dt):
    """Forces of one contact on partner i.

    Parameters
    ----------
    normal_id, tang_id, roll_id : model ids (:mod:`.registry`)
    pp : (n_mat, n_mat, PAIR_WIDTH) pair table; mi, mj material ids
    delta : overlap [m] (> 0);  n : unit normal from partner j to i
    vr : relative velocity of the contact points, i minus j [m/s]
    wr : relative angular velocity omega_i - omega_j [rad/s]
    R_star, m_star : effective radius [m] and mass [kg]
    I_star : effective moment of inertia 1/(1/I_i + 1/I_j) [kg m^2] (rolling cap/damping)
    s : tangential spring [m];  r : rolling spring torque [N m] (epsd)

    Returns
    -------
    (Fn, Ftx, Fty, Ftz, Mrx, Mry, Mrz, s0, s1, s2, r0, r1, r2, Ft):
    normal force magnitude on i along +n [N], tangential force on i [N], rolling torque
    on i [N m], updated springs, |F_t| [N].
    """
    # normal relative velocity: overlap rate, > 0 approaching (n points j -> i)
    vn_dot = vrx * nx + vry * ny + vrz * nz
    v_n = -vn_dot
    a = 0.0  # Hertz contact radius: the one square root of the Hertz-Mindlin terms
    if normal_id == 1 or tang_id == 1:
        a = hertz_contact_radius(delta, R_star)
    if normal_id == 1:
        Fn = hertz_normal_force(delta, a, v_n, pp[mi, mj, P_E_STAR], m_star, pp[mi, mj, P_ALPHA])
    else:
        k_n = pp[mi, mj, P_KN_LIN]
        eta_n = pp[mi, mj, P_CN_LIN] * math.sqrt(m_star * k_n)
        Fn = linear_normal_force(delta, v_n, k_n, eta_n)

    ftx = 0.0
    fty = 0.0
    ftz = 0.0
    ft = 0.0
    if tang_id != 0:
        vtx = vrx - vn_dot * nx
        vty = vry - vn_dot * ny
        vtz = vrz - vn_dot * nz
        if tang_id == 1:
            k_t = mindlin_stiffness(a, pp[mi, mj, P_G_STAR])
            # 001 eq (14): eta_t = 2 alpha sqrt(m* k_t), alpha from the restitution
            eta_t = 2.0 * pp[mi, mj, P_ALPHA] * math.sqrt(m_star * k_t)
        else:
            k_t = pp[mi, mj, P_KT_LIN]
            # 003 eq (26): effective mass (2/7) m_AB for the tangential oscillator
            eta_t = pp[mi, mj, P_CT_LIN] * math.sqrt(2.0 / 7.0 * m_star * k_t)
        ftx, fty, ftz, s0, s1, s2, ft = coulomb_spring_force(
            vtx, vty, vtz, nx, ny, nz, s0, s1, s2, k_t, eta_t, pp[mi, mj, P_MU_S], Fn, dt)

    mrx = 0.0
    mry = 0.0
    mrz = 0.0
    if roll_id != 0:
        wx, wy, wz = rolling_part(wrx, wry, wrz, nx, ny, nz)
        mu_r = pp[mi, mj, P_MU_R]
        if roll_id == 1:
            w = math.sqrt(wx * wx + wy * wy + wz * wz)
            # cap: one step of this torque must not reverse the relative rotation
            cap = w * I_star / dt
            mrx, mry, mrz = constant_torque_rolling(wx, wy, wz, mu_r, R_star, Fn, cap)
        else:
            if normal_id == 1:
                k_n_tan = hertz_tangent_stiffness(a, pp[mi, mj, P_E_STAR])
            else:
                k_n_tan = pp[mi, mj, P_KN_LIN]
            k_r = 2.25 * k_n_tan * mu_r * mu_r * R_star * R_star
            eta_r = 2.0 * pp[mi, mj, P_ROLL_DAMP] * math.sqrt(I_star * k_r)
            mrx, mry, mrz, r0, r1, r2 = epsd_rolling(
                wx, wy, wz, nx, ny, nz, r0, r1, r2, k_r, eta_r, mu_r, R_star, Fn, dt)
    return Fn, ftx, fty, ftz, mrx, mry, mrz, s0, s1, s2, r0, r1, r2, ft
