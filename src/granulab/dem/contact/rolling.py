"""Rolling resistance laws: torque on the first partner from the relative rotation.

``w_r`` is the relative rolling angular velocity (omega_i - omega_j with its component
along the normal removed) [rad/s].  Returned torques are on partner i [N m].
"""
from __future__ import annotations

import math

from ...backend import physics


@physics
def rolling_part(wx, wy, wz, nx, ny, nz):
    """Remove the twisting (normal) component of a relative angular velocity."""
    wn = wx * nx + wy * ny + wz * nz
    return wx - wn * nx, wy - wn * ny, wz - wn * nz


@physics
def constant_torque_rolling(wx, wy, wz, mu_r, R_star, F_n, max_torque):
    """Constant directional torque M_r = -mu_r R* F_n w/|w| (001 §2.2.1 rolling friction).

    ``max_torque`` [N m] caps the magnitude so one step cannot reverse the relative
    rotation (the torque's direction is undefined at w = 0; without the cap the model
    chatters around rest).  A sphere rolling on a plane then decelerates at
    (5/7) mu_r g exactly until it stops.
    """
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if w == 0.0 or F_n <= 0.0:
        return 0.0, 0.0, 0.0
    s = min(mu_r * R_star * F_n, max_torque) / w
    return -s * wx, -s * wy, -s * wz


@physics
def epsd_rolling(wx, wy, wz, nx, ny, nz, mx, my, mz, k_r, eta_r, mu_r, R_star, F_n, dt):
    """Elastic-plastic spring-dashpot rolling resistance (Ai et al. 2011, model C).

    Spring torque M_k <- R(M_k) - k_r w dt, limited to |M_k| <= mu_r R* F_n (then fully
    mobilised, no damping); viscous torque -eta_r w while below the limit.
    k_r = 2.25 k_n mu_r^2 R*^2 and eta_r = 2 C_r sqrt(I_r k_r) are set by the caller.

    Returns (Mx, My, Mz, mx, my, mz): total torque and updated spring torque.
    """
    # keep the spring torque in the tangent plane (rotate with the contact frame)
    m2 = mx * mx + my * my + mz * mz
    if m2 > 0.0:
        mn = mx * nx + my * ny + mz * nz
        px = mx - mn * nx
        py = my - mn * ny
        pz = mz - mn * nz
        p2 = px * px + py * py + pz * pz
        if p2 > 0.0:
            s = math.sqrt(m2 / p2)
            mx = px * s
            my = py * s
            mz = pz * s
        else:
            mx = 0.0
            my = 0.0
            mz = 0.0
    mx -= k_r * wx * dt
    my -= k_r * wy * dt
    mz -= k_r * wz * dt
    m_lim = mu_r * R_star * max(F_n, 0.0)
    mk = math.sqrt(mx * mx + my * my + mz * mz)
    if mk > m_lim:
        s = m_lim / mk if mk > 0.0 else 0.0
        mx *= s
        my *= s
        mz *= s
        return mx, my, mz, mx, my, mz
    return mx - eta_r * wx, my - eta_r * wy, mz - eta_r * wz, mx, my, mz
