"""Tangential contact laws with history and a Coulomb limit (vector, returned as tuples).

Inputs are the tangential relative velocity of the contact points ``v_t`` [m/s] (already
projected on the tangent plane), the contact normal ``n``, the stored tangential spring
displacement ``s`` [m] from the previous step, the spring stiffness ``k_t`` [N/m], the
damping ``eta_t`` [kg/s], the friction coefficient ``mu`` and the normal force ``F_n``
[N].  Returned: the tangential force on the first partner (F_t, opposing sliding) and the
updated spring.  001 eq (12), 003 eqs (23)-(25).
"""
from __future__ import annotations

import math

from ...backend import physics


@physics
def mindlin_stiffness(a, G_star):
    """Mindlin tangential stiffness k_t = 8 G* sqrt(R* delta_n) = 8 G* a [N/m]
    (001 eq (12)); a the Hertz contact radius (:func:`.normal.hertz_contact_radius`)."""
    return 8.0 * G_star * a


@physics
def project_spring(sx, sy, sz, nx, ny, nz):
    """Rotate the stored spring into the current tangent plane, keeping its length.

    The contact frame turns while the contact lasts; removing the normal part and
    restoring the length keeps the stored elastic energy (standard practice).
    """
    s2 = sx * sx + sy * sy + sz * sz
    if s2 == 0.0:
        return 0.0, 0.0, 0.0
    sn = sx * nx + sy * ny + sz * nz
    px = sx - sn * nx
    py = sy - sn * ny
    pz = sz - sn * nz
    p2 = px * px + py * py + pz * pz
    if p2 == 0.0:
        return 0.0, 0.0, 0.0
    scale = math.sqrt(s2 / p2)
    return px * scale, py * scale, pz * scale


@physics(inline=True)  # LLVM keeps it a call (3 call sites): one per contact
def coulomb_spring_force(vtx, vty, vtz, nx, ny, nz, sx, sy, sz, k_t, eta_t, mu, F_n, dt):
    """Incremental tangential spring-dashpot with Coulomb limit (001 eq (12)).

    s <- R(s) + v_t dt;  F_t = -k_t s - eta_t v_t;  if |F_t| > mu max(F_n, 0):
    F_t <- mu F_n F_t/|F_t| (gross sliding) and the spring is truncated to the length
    consistent with the limited force, s = -(F_t + eta_t v_t)/k_t.

    Returns (Ftx, Fty, Ftz, sx, sy, sz, |F_t|).
    """
    sx, sy, sz = project_spring(sx, sy, sz, nx, ny, nz)
    sx += vtx * dt
    sy += vty * dt
    sz += vtz * dt
    ftx = -k_t * sx - eta_t * vtx
    fty = -k_t * sy - eta_t * vty
    ftz = -k_t * sz - eta_t * vtz
    f_lim = mu * max(F_n, 0.0)
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    if ft > f_lim:
        if ft > 0.0:
            scale = f_lim / ft
            ftx *= scale
            fty *= scale
            ftz *= scale
        ft = f_lim
        if k_t > 0.0:
            inv_k = 1.0 / k_t
            sx = -(ftx + eta_t * vtx) * inv_k
            sy = -(fty + eta_t * vty) * inv_k
            sz = -(ftz + eta_t * vtz) * inv_k
        else:
            sx = 0.0
            sy = 0.0
            sz = 0.0
    return ftx, fty, ftz, sx, sy, sz, ft
