"""Contact-point helpers shared by the force kernels (:mod:`.forces`) and the wet wall
contacts (:mod:`.wet_walls`): cross products, accumulation of a contact on a particle,
relative velocities of pairs and walls, a wall or mesh contact with its springs in a
history slot, and a particle pair's liquid bridge."""
from __future__ import annotations

import math

from ..backend import physics
from .bridges import bridge_update, tally_bridge
from .contact.registry import R_EPSD
from .contact.response import contact_response
from .materials import P_LB_HWALL


@physics
def cross(ax, ay, az, bx, by, bz):
    """a x b."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@physics
def add_contact(fx, fy, fz, tx, ty, tz, Fn, nx, ny, nz, ftx, fty, ftz, mrx, mry, mrz, ri):
    """Accumulate one contact on particle i: force Fn n + F_t, torque of F_t at the
    contact point -R_i n plus the rolling torque."""
    qx, qy, qz = cross(-ri * nx, -ri * ny, -ri * nz, ftx, fty, ftz)
    return (fx + Fn * nx + ftx, fy + Fn * ny + fty, fz + Fn * nz + ftz,
            tx + qx + mrx, ty + qy + mry, tz + qz + mrz)


@physics
def wall_relative_velocity(wall_kin, wi, px, py, pz, v, w, i, ri, nx, ny, nz):
    """Velocity of particle i's contact point relative to wall wi's surface at p, and the
    wall's angular velocity.  Wall surface: v_w + w_w x (p - axis point); particle
    contact point: v_i - R_i w_i x n (n from the wall into the particle)."""
    wwx = wall_kin[wi, 3]
    wwy = wall_kin[wi, 4]
    wwz = wall_kin[wi, 5]
    ux, uy, uz = cross(wwx, wwy, wwz, px - wall_kin[wi, 6], py - wall_kin[wi, 7], pz - wall_kin[wi, 8])
    cx, cy, cz = cross(w[i, 0], w[i, 1], w[i, 2], nx, ny, nz)
    return (v[i, 0] - ri * cx - (wall_kin[wi, 0] + ux), v[i, 1] - ri * cy - (wall_kin[wi, 1] + uy),
            v[i, 2] - ri * cz - (wall_kin[wi, 2] + uz), wwx, wwy, wwz)


@physics
def pair_relative_velocity(v, w, j, ri, rj, vix, viy, viz, wix, wiy, wiz, nx, ny, nz):
    """Contact-point relative velocity of pair (i, j), i minus j:
    v_i - v_j - (R_i w_i + R_j w_j) x n (003 eq (20)); i's motion passed in locals."""
    ax = ri * wix + rj * w[j, 0]
    ay = ri * wiy + rj * w[j, 1]
    az = ri * wiz + rj * w[j, 2]
    cx, cy, cz = cross(ax, ay, az, nx, ny, nz)
    return (vix - v[j, 0]) - cx, (viy - v[j, 1]) - cy, (viz - v[j, 2]) - cz


@physics(inline=True)
def pair_bridge(i, j, k, x, v, w, radius, mat, liquid, wet, hist, c, pp, xi, yi, zi, ri, mi,
                vix, viy, viz, wix, wiy, wiz, dt):
    """The liquid bridge of pair slot k (owner i, partner j), bridge block at column c of
    hist: advance it (:func:`.bridges.bridge_update`), tally it on i, return its forces on
    i (F_n along +n from j to i, tangential vector) [N]."""
    dx = xi - x[j, 0]
    dy = yi - x[j, 1]
    dz = zi - x[j, 2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    rj = radius[j]
    nx = dx / d
    ny = dy / d
    nz = dz / d
    vrx, vry, vrz = pair_relative_velocity(v, w, j, ri, rj, vix, viy, viz, wix, wiy, wiz,
                                           nx, ny, nz)
    vn_dot = vrx * nx + vry * ny + vrz * nz
    R_star = ri * rj / (ri + rj)
    fbn, fbx, fby, fbz, ev, life, u_im, capped = bridge_update(
        hist[k], c, pp, mi, mat[j], d - ri - rj, R_star, 2.0 * R_star, 0, -vn_dot,
        vrx - vn_dot * nx, vry - vn_dot * ny, vrz - vn_dot * nz, liquid[i], liquid[j], ri, rj,
        dt)
    tally_bridge(wet, i, ev, life, u_im, capped, fbn, math.sqrt(fbx * fbx + fby * fby + fbz * fbz), 0)
    return fbn, fbx, fby, fbz


@physics(inline=True)  # takes the history array: IR-inlined, else a real call per contact
def slot_contact_response(normal_id, tang_id, roll_id, coh_id, pp, mi, mj, delta, nx, ny, nz,
                          vrx, vry, vrz, wrx, wry, wrz, R_star, m_star, I_star, hist_s, i, q,
                          dt, phi_i, phi_j):
    """:func:`contact_response` of a wall or mesh contact whose springs live in history
    slot q of particle i, hist_s (N, S, H): loaded before, stored after; q < 0 (no free
    slot) computes with zero springs and stores nothing.

    Returns (Fn, Ftx, Fty, Ftz, Mrx, Mry, Mrz, |F_t|) as :func:`contact_response`.
    """
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    r0 = 0.0
    r1 = 0.0
    r2 = 0.0
    epsd = roll_id == R_EPSD  # its spring torque in columns 3..5 (registry.HISTORY)
    if q >= 0:
        s0 = hist_s[i, q, 0]
        s1 = hist_s[i, q, 1]
        s2 = hist_s[i, q, 2]
        if epsd:
            r0 = hist_s[i, q, 3]
            r1 = hist_s[i, q, 4]
            r2 = hist_s[i, q, 5]
    Fn, ftx, fty, ftz, mrx, mry, mrz, s0, s1, s2, r0, r1, r2, ft = contact_response(
        normal_id, tang_id, roll_id, coh_id, pp, mi, mj, delta, nx, ny, nz, vrx, vry, vrz,
        wrx, wry, wrz, R_star, m_star, I_star, s0, s1, s2, r0, r1, r2, dt, phi_i, phi_j)
    if q >= 0:
        hist_s[i, q, 0] = s0
        hist_s[i, q, 1] = s1
        hist_s[i, q, 2] = s2
        if epsd:
            hist_s[i, q, 3] = r0
            hist_s[i, q, 4] = r1
            hist_s[i, q, 5] = r2
    return Fn, ftx, fty, ftz, mrx, mry, mrz, ft


@physics
def wall_wet_fraction(pp, mi, mw):
    """Wetted fraction [-] of a wall for the wet restitution: 1 with a wall film
    (``wall_film_thickness`` > 0 for the pair), else 0."""
    if pp[mi, mw, P_LB_HWALL] > 0.0:
        return 1.0
    return 0.0
