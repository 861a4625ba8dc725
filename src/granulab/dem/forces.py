"""Force kernels: each pair computed once, no atomics, no races.

Pass 1 (:func:`dem_force_body`): particle i computes every interacting pair it *owns*
(its half list: partners j > i) with :func:`contact_response`, keeps the pair's springs
and contact flag (:data:`.neighbors.TOUCH_CONTACT`, ``TOUCH_NEW`` = new contact,
``TOUCH_COHESIVE`` = within the cohesion range but not touching) in the slot, adds the force and
torque to itself and leaves the partner's share (force and torque on j) in the slot's
``share`` row; it also adds walls, meshes, gravity and external forces.  Pass 2
(:func:`dem_gather_body`): particle j adds the shares of its incoming slots.  Every
index writes only its own force, torque and slots, so the result does not depend on
thread count or device: CPU and GPU agree to round-off, and Newton's third law holds
to the bit for the forces and the rolling torques.

Interaction range: a pair is computed while its surface gap is below the cohesion
model's range ``reach`` (0 for dry contact: only overlapping pairs; s_cut for van der
Waals, see :mod:`.contact.registry`).  A touching pair is a contact (collision counts,
contact tallies, springs); a non-touching pair inside the range feels the cohesive
attraction alone, is flagged ``TOUCH_COHESIVE``, keeps no springs and is not a
collision: its later touch counts as a new contact.  Walls and meshes the same (the
attraction of a non-touching wall is not a wall impact and not in the wall tallies).
"""
from __future__ import annotations

import math

from ..backend import kernel, physics
from ..geometry.wall_distance import closest_point_triangle, wall_contact
from .bridges import reset_wet_now
from .contact.cohesion import cohesion_force
from .contact.liquid_bridge import LB_ACTIVE, LB_NEW, LB_STATE, LB_WIDTH
from .contact.registry import C_LB, R_EPSD
from .contact.response import contact_response
from .contact_point import (add_contact, cross, pair_bridge, pair_relative_velocity,  # noqa: F401
                            slot_contact_response, wall_relative_velocity, wall_wet_fraction)
from .wall_film import CG_OFF, slot_wall_cell
from .wet_walls import mesh_bridge_release, wall_bridge_contact
from .mesh_walls import MESH_TYPE
from .neighbors import (TOUCH_APART, TOUCH_COHESIVE, TOUCH_CONTACT, TOUCH_NEW, cell_coords,
                        owner_of_slot)

# wall kinematics row layout: translational velocity, angular velocity, axis point
WK_V, WK_W, WK_P = 0, 3, 6
WALL_KIN_WIDTH = 9
# per-particle per-wall tallies: impacts, sum of impact normal speed, normal force now
# (with liquid bridges the contact's plus the bridge's: nonzero while the particle touches
# or is bridged to the wall), tangential force magnitude now; liquid bridges formed with
# the wall (001's wet contacts, table 5) and the sum of their impact speeds [m/s] (table 6)
WT_IMPACTS, WT_IMPACT_SPEED, WT_FORCE, WT_TFORCE, WT_BRIDGES, WT_BRIDGE_UIM = 0, 1, 2, 3, 4, 5
WALL_TALLY_WIDTH = 6
# wall-contact history slots per particle: a sphere touches at most 3 of the planes,
# cylinders and cones that bound an apparatus at once (a box corner); a 4th contact at
# the same instant is computed without tangential history and not counted as an impact
WALL_SLOTS = 3
# per-particle collision tallies (particle-particle): count, sum impact normal speed, then
# COLL_BINS counts of the impact normal speed in log bins (COLL_BINS_PER_DECADE per decade
# from COLL_V_MIN; below it -> first bin, above the last edge -> last bin)
# the last three: the particle's owned pair contacts at the latest force evaluation:
# number, sum of |F_n| [N], sum of |F_t| [N] (overwritten every step; a pair counts once;
# F_n the net normal force, cohesion included; non-touching cohesive pairs not counted;
# under MPI a pair across a cut counts on the rank owning its lower id only)
CT_COUNT, CT_SPEED, CT_HIST = 0, 1, 2
COLL_BINS, COLL_BINS_PER_DECADE, COLL_V_MIN = 12, 3, 1e-3  # 1 mm/s .. 10 m/s
CT_NOW = CT_HIST + COLL_BINS
CT_NOW_COUNT, CT_NOW_FN, CT_NOW_FT = CT_NOW, CT_NOW + 1, CT_NOW + 2
COLL_WIDTH = CT_NOW + 3
# model ids in the kernels' ``models`` array
M_NORMAL, M_TANGENTIAL, M_ROLLING, M_COHESION = 0, 1, 2, 3
MODELS_WIDTH = 4


@physics
def impact_speed_bin(v_n):
    """Log bin (0 .. COLL_BINS - 1) of an impact normal speed v_n [m/s]."""
    if v_n <= COLL_V_MIN:
        return 0
    b = int(COLL_BINS_PER_DECADE * math.log10(v_n / COLL_V_MIN))
    return min(b, COLL_BINS - 1)


@physics(inline=True)
def tally_wet_wall(wall_tally, i, wi, imp, v_imp, formed, u_form):
    """Count a wet wall slot's new touch (with its impact speed [m/s]) and its bridge's
    formation (with u_im [m/s]) in particle i's tallies of wall wi."""
    if imp == 1:
        wall_tally[i, wi, WT_IMPACTS] += 1.0
        wall_tally[i, wi, WT_IMPACT_SPEED] += v_imp
    if formed == 1:
        wall_tally[i, wi, WT_BRIDGES] += 1.0
        wall_tally[i, wi, WT_BRIDGE_UIM] += u_form


# the model ids are compile-time constants (GPU readiness, issue 16): one generated
# kernel per (normal, tangential, rolling, cohesion), the other models' branches gone
@kernel(constants=("models",))
def dem_force_body(i, x, v, w, radius, mass, inertia, mat, force, torque, f_ext,
                   nbr_start, nbr_j, hist, touch, share, coll, pp, models, dt, gravity,
                   wall_type, wall_params, wall_kin, wall_mat, hist_w, slot_wall, wall_tally,
                   tri, tri_wall, m_lo, m_inv_cell, m_dims, m_cell_start, m_tri_index,
                   slot_tri, hist_m, wall_near, reach, liquid, wet, wetfrac, wall_film, cell_area,
                   cell_grid, time, pid, n_counted):
    """Pass 1: owned pairs, walls, meshes, gravity and external forces on particle i.

    Shapes: x, v, w, force, torque, f_ext (N, 3) or (0, 3) (no external force); radius, mass, inertia (N,); mat (N,)
    int32; nbr_start (N+1,) int64; nbr_j (M,) int32 (partners j > i); hist (M, H);
    touch (M,) int8; share (M, 6) [N, N m]; coll (N, COLL_WIDTH); pp (n_mat, n_mat,
    PAIR_WIDTH); models: tuple of MODELS_WIDTH ints [normal, tangential, rolling, cohesion]
    (indices M_*), a compile-time constant of the generated kernel; gravity (3,) [m/s^2];
    wall_type (n_w,) int32; wall_params (n_w, P); wall_kin (n_w, 9); wall_mat (n_w,)
    int32; wall contact history: slot_wall (N, KW) int32 (wall of each slot, -1 free),
    hist_w (N, KW, H) (KW = :data:`WALL_SLOTS`, or fewer walls); wall_tally (N, n_w,
    WALL_TALLY_WIDTH); mesh: tri (T, 9) vertices, tri_wall (T,) int32 wall index, grid
    m_lo (3,), m_inv_cell, m_dims (3,) int64, m_cell_start, m_tri_index (CSR);
    slot_tri (N, S) int32 (-1 = free), hist_m (N, S, H) (see :mod:`.mesh_walls`);
    wall_near (N,) int64: bit wi set = wall wi may touch (see :func:`wall_near_body`);
    reach [m]: the interaction range (gap) of the cohesion model, 0.0 for dry contact;
    liquid (N,) film liquid [kg] and wet (N, WET_WIDTH) tallies: read and written with the
    liquid-bridge cohesion model only (:mod:`.bridges`; (0,) and (0, W) otherwise);
    wetfrac (N,) wetted surface fraction [-] for the wet restitution of pairs that use it
    ((0,): none); wall film cells (liquid bridges only, read only here,
    :mod:`.wall_film`): wall_film (K,) [kg], cell_area (K,) [m^2], cell_grid (n_w,
    CG_WIDTH), time [s] (the angle of rotating walls' cells); pid (N,) int64 particle
    ids and n_counted: the rows below it are this process's own particles (all N on one
    process, the owned rows under MPI), a pair with a partner j >= n_counted (a ghost: the
    pair is evaluated on its other rank too) counts in the CT_NOW tallies only when
    pid[i] < pid[j] (the rank owning the lower id counts it, as it carries the pair's
    history, :mod:`granulab.parallel.domain`).
    """
    normal_id = models[M_NORMAL]
    tang_id = models[M_TANGENTIAL]
    roll_id = models[M_ROLLING]
    coh_id = models[M_COHESION]
    epsd = roll_id == R_EPSD  # its spring torque in columns 3..5 (registry.HISTORY)
    lb = coh_id == C_LB  # liquid bridges: their block is the last LB_WIDTH columns
    n_spring = hist.shape[1]
    if lb:
        n_spring = hist.shape[1] - LB_WIDTH
        reset_wet_now(wet, i)
    phi_i = -1.0  # no wetted fractions: the dry dashpot
    if wetfrac.shape[0] > 0:
        phi_i = wetfrac[i]
    xi = x[i, 0]
    yi = x[i, 1]
    zi = x[i, 2]
    ri = radius[i]
    m_i = mass[i]
    I_i = inertia[i]
    mi = mat[i]
    fx = m_i * gravity[0]
    fy = m_i * gravity[1]
    fz = m_i * gravity[2]
    if f_ext.shape[0] > 0:  # (0, 3) without a gas
        fx += f_ext[i, 0]
        fy += f_ext[i, 1]
        fz += f_ext[i, 2]
    tx = 0.0
    ty = 0.0
    tz = 0.0
    pp_n = 0.0
    pp_fn = 0.0
    pp_ft = 0.0
    # i's motion in locals: the stores in the loop could alias the arrays (no reloads)
    vix = v[i, 0]
    viy = v[i, 1]
    viz = v[i, 2]
    wix = w[i, 0]
    wiy = w[i, 1]
    wiz = w[i, 2]
    for k in range(nbr_start[i], nbr_start[i + 1]):
        j = nbr_j[k]
        dx = xi - x[j, 0]
        dy = yi - x[j, 1]
        dz = zi - x[j, 2]
        d2 = dx * dx + dy * dy + dz * dz
        rj = radius[j]
        rs = ri + rj
        rc = rs + reach  # == rs for dry contact (reach 0.0): the same comparison
        fbn = 0.0
        fbx = 0.0
        fby = 0.0
        fbz = 0.0
        if lb:  # the bridge first: it may rupture beyond the range
            fbn, fbx, fby, fbz = pair_bridge(i, j, k, x, v, w, radius, mat, liquid, wet, hist,
                                             n_spring, pp, xi, yi, zi, ri, mi, vix, viy, viz,
                                             wix, wiy, wiz, dt)
        if d2 >= rc * rc:
            if touch[k] != TOUCH_APART:
                touch[k] = TOUCH_APART
                for h in range(n_spring):
                    hist[k, h] = 0.0
            continue
        d = math.sqrt(d2)
        inv_d = 1.0 / d
        nx = dx * inv_d
        ny = dy * inv_d
        nz = dz * inv_d
        delta = rs - d
        if d2 >= rs * rs:  # inside the cohesion range, not touching (never when dry)
            if touch[k] != TOUCH_COHESIVE:
                touch[k] = TOUCH_COHESIVE
                for h in range(n_spring):
                    hist[k, h] = 0.0
            fa = cohesion_force(coh_id, pp, mi, mat[j], -delta, ri * rj / rs)
            if lb:  # the bridge's forces: normal along n, tangential at the contact point
                fa = -fbn
                b_st = hist[k, n_spring + LB_STATE]
                if (b_st == LB_NEW or b_st == LB_ACTIVE) and (j < n_counted or pid[i] < pid[j]):
                    # a bridge-only contact (001 table 6)
                    pp_n += 1.0
                    pp_fn += abs(fbn)
                    pp_ft += math.sqrt(fbx * fbx + fby * fby + fbz * fbz)
                qx, qy, qz = cross(-ri * nx, -ri * ny, -ri * nz, fbx, fby, fbz)
                tx += qx
                ty += qy
                tz += qz
                fx += fbx
                fy += fby
                fz += fbz
                px, py, pz = cross(rj * nx, rj * ny, rj * nz, -fbx, -fby, -fbz)
                share[k, 0] = fa * nx - fbx
                share[k, 1] = fa * ny - fby
                share[k, 2] = fa * nz - fbz
                share[k, 3] = px
                share[k, 4] = py
                share[k, 5] = pz
                fx -= fa * nx
                fy -= fa * ny
                fz -= fa * nz
                continue
            fx -= fa * nx
            fy -= fa * ny
            fz -= fa * nz
            share[k, 0] = fa * nx
            share[k, 1] = fa * ny
            share[k, 2] = fa * nz
            share[k, 3] = 0.0
            share[k, 4] = 0.0
            share[k, 5] = 0.0
            continue
        # contact-point relative velocity: v_i - v_j - (R_i w_i + R_j w_j) x n (003 eq (20))
        wjx = w[j, 0]
        wjy = w[j, 1]
        wjz = w[j, 2]
        vrx, vry, vrz = pair_relative_velocity(v, w, j, ri, rj, vix, viy, viz, wix, wiy, wiz,
                                               nx, ny, nz)
        m_j = mass[j]
        I_j = inertia[j]
        R_star = ri * rj / rs
        m_star = m_i * m_j / (m_i + m_j)
        I_star = I_i * I_j / (I_i + I_j)
        if touch[k] == TOUCH_APART or touch[k] == TOUCH_COHESIVE:
            touch[k] = TOUCH_NEW
            v_imp = max(-(vrx * nx + vry * ny + vrz * nz), 0.0)
            coll[i, CT_COUNT] += 1.0
            coll[i, CT_SPEED] += v_imp
            coll[i, CT_HIST + impact_speed_bin(v_imp)] += 1.0
        else:
            touch[k] = TOUCH_CONTACT
        r0 = 0.0
        r1 = 0.0
        r2 = 0.0
        if epsd:
            r0 = hist[k, 3]
            r1 = hist[k, 4]
            r2 = hist[k, 5]
        Fn, ftx, fty, ftz, mrx, mry, mrz, s0, s1, s2, r0, r1, r2, ft = contact_response(
            normal_id, tang_id, roll_id, coh_id, pp, mi, mat[j], delta, nx, ny, nz,
            vrx, vry, vrz, wix - wjx, wiy - wjy, wiz - wjz,
            R_star, m_star, I_star, hist[k, 0], hist[k, 1], hist[k, 2], r0, r1, r2, dt, phi_i,
            wetfrac[j] if phi_i >= 0.0 else -1.0)
        if lb:  # the bridge acts in contact too (h = 2 h_a there)
            Fn += fbn
            ftx += fbx
            fty += fby
            ftz += fbz
        hist[k, 0] = s0
        hist[k, 1] = s1
        hist[k, 2] = s2
        if epsd:
            hist[k, 3] = r0
            hist[k, 4] = r1
            hist[k, 5] = r2
        fx, fy, fz, tx, ty, tz = add_contact(fx, fy, fz, tx, ty, tz, Fn, nx, ny, nz,
                                             ftx, fty, ftz, mrx, mry, mrz, ri)
        if j < n_counted or pid[i] < pid[j]:  # a pair across a cut: on the lower id's rank
            pp_n += 1.0
            pp_fn += abs(Fn)
            pp_ft += ft
        # the partner's share: force -F, torque of -F_t at its contact point +R_j n, -M_r
        qx, qy, qz = cross(rj * nx, rj * ny, rj * nz, -ftx, -fty, -ftz)
        share[k, 0] = -(Fn * nx + ftx)
        share[k, 1] = -(Fn * ny + fty)
        share[k, 2] = -(Fn * nz + ftz)
        share[k, 3] = qx - mrx
        share[k, 4] = qy - mry
        share[k, 5] = qz - mrz

    coll[i, CT_NOW_COUNT] = pp_n
    coll[i, CT_NOW_FN] = pp_fn
    coll[i, CT_NOW_FT] = pp_ft
    near = wall_near[i]
    n_ws = slot_wall.shape[1]
    for wi in range(wall_type.shape[0]):
        if wall_type[wi] == MESH_TYPE:  # handled by mesh_contacts, which accumulates
            wall_tally[i, wi, WT_FORCE] = 0.0
            wall_tally[i, wi, WT_TFORCE] = 0.0
            continue
        if wi < 63 and ((near >> wi) & 1) == 0:
            held = False  # a wet slot is evaluated until its bridge has ruptured
            if lb:
                for qs in range(n_ws):
                    if slot_wall[i, qs] == wi:
                        held = True
            if not held:
                continue
        delta, nx, ny, nz, px, py, pz = wall_contact(wall_type[wi], wall_params, wi, xi, yi, zi, ri)
        q = -1  # this wall's history slot
        for qs in range(n_ws):
            if slot_wall[i, qs] == wi:
                q = qs
        if lb:  # wet: the slot is held while the wall is in range or bridged
            if q < 0 and delta > -reach:
                for qs in range(n_ws):
                    if q < 0 and slot_wall[i, qs] < 0:
                        q = qs
                if q >= 0:
                    slot_wall[i, q] = wi
                    for h in range(hist_w.shape[2]):
                        hist_w[i, q, h] = 0.0
            if q >= 0:
                vrx, vry, vrz, wwx, wwy, wwz = wall_relative_velocity(wall_kin, wi, px, py, pz, v,
                                                                      w, i, ri, nx, ny, nz)
                cell = slot_wall_cell(hist_w[i, q, n_spring], wall_type[wi], wall_params,
                                      cell_grid, wall_kin, wi, px, py, pz, nx, ny, nz, time)
                (Fn, ftx, fty, ftz, mrx, mry, mrz, ft, imp, v_imp, release, formed,
                 u_form) = wall_bridge_contact(
                    i, q, hist_w, n_spring, delta, nx, ny, nz, vrx, vry, vrz, wix - wwx,
                    wiy - wwy, wiz - wwz, ri, m_i, I_i, mi, wall_mat[wi], pp, normal_id,
                    tang_id, roll_id, liquid, wet, dt, phi_i, cell, wall_film, cell_area)
                tally_wet_wall(wall_tally, i, wi, imp, v_imp, formed, u_form)
                wall_tally[i, wi, WT_FORCE] = Fn
                wall_tally[i, wi, WT_TFORCE] = ft
                fx, fy, fz, tx, ty, tz = add_contact(fx, fy, fz, tx, ty, tz, Fn, nx, ny, nz,
                                                     ftx, fty, ftz, mrx, mry, mrz, ri)
                if release == 1:
                    slot_wall[i, q] = -1
                    for h in range(hist_w.shape[2]):
                        hist_w[i, q, h] = 0.0
                continue
        if delta <= 0.0:
            if q >= 0:
                slot_wall[i, q] = -1
                for h in range(hist_w.shape[2]):
                    hist_w[i, q, h] = 0.0
            wall_tally[i, wi, WT_FORCE] = 0.0
            wall_tally[i, wi, WT_TFORCE] = 0.0
            if delta > -reach:  # inside the cohesion range (never when dry): attraction
                fa = cohesion_force(coh_id, pp, mi, wall_mat[wi], -delta, ri)
                fx -= fa * nx
                fy -= fa * ny
                fz -= fa * nz
            continue
        vrx, vry, vrz, wwx, wwy, wwz = wall_relative_velocity(wall_kin, wi, px, py, pz, v, w, i, ri,
                                                              nx, ny, nz)
        if q < 0:  # new contact: take a free slot (none free: no history, not counted)
            for qs in range(n_ws):
                if q < 0 and slot_wall[i, qs] < 0:
                    q = qs
            if q >= 0:
                slot_wall[i, q] = wi
                wall_tally[i, wi, WT_IMPACTS] += 1.0
                wall_tally[i, wi, WT_IMPACT_SPEED] += max(-(vrx * nx + vry * ny + vrz * nz), 0.0)
        Fn, ftx, fty, ftz, mrx, mry, mrz, ft = slot_contact_response(
            normal_id, tang_id, roll_id, coh_id, pp, mi, wall_mat[wi], delta, nx, ny, nz,
            vrx, vry, vrz, wix - wwx, wiy - wwy, wiz - wwz, ri, m_i, I_i, hist_w, i, q, dt, phi_i,
            wall_wet_fraction(pp, mi, wall_mat[wi]))
        wall_tally[i, wi, WT_FORCE] = Fn
        wall_tally[i, wi, WT_TFORCE] = ft
        fx, fy, fz, tx, ty, tz = add_contact(fx, fy, fz, tx, ty, tz, Fn, nx, ny, nz,
                                             ftx, fty, ftz, mrx, mry, mrz, ri)

    if tri.shape[0] > 0:
        fx, fy, fz, tx, ty, tz = mesh_contacts(
            i, xi, yi, zi, ri, m_i, I_i, mi, v, w, pp, normal_id, tang_id, roll_id, coh_id,
            reach, dt, wall_kin, wall_mat, wall_tally, tri, tri_wall, m_lo, m_inv_cell, m_dims,
            m_cell_start, m_tri_index, slot_tri, hist_m, fx, fy, fz, tx, ty, tz, liquid, wet,
            n_spring, phi_i, wall_film, cell_area, cell_grid)

    force[i, 0] = fx
    force[i, 1] = fy
    force[i, 2] = fz
    torque[i, 0] = tx
    torque[i, 1] = ty
    torque[i, 2] = tz


@physics
def _on_triangle(qx, qy, qz, tri, t, tol):
    """True if point q lies on triangle t (within tol)."""
    ax, ay, az, _f = closest_point_triangle(qx, qy, qz, tri[t, 0], tri[t, 1], tri[t, 2],
                                            tri[t, 3], tri[t, 4], tri[t, 5],
                                            tri[t, 6], tri[t, 7], tri[t, 8])
    return (ax - qx) ** 2 + (ay - qy) ** 2 + (az - qz) ** 2 <= tol * tol


@physics
def mesh_contacts(i, xi, yi, zi, ri, m_i, I_i, mi, v, w, pp, normal_id, tang_id, roll_id,
                  coh_id, reach, dt, wall_kin, wall_mat, wall_tally, tri, tri_wall, m_lo, m_inv_cell, m_dims,
                  m_cell_start, m_tri_index, slot_tri, hist_m, fx, fy, fz, tx, ty, tz, liquid, wet,
                  n_spring, phi_i, wall_film, cell_area, cell_grid):
    """Add the triangle-mesh contacts of particle i (dedup rule in :mod:`.mesh_walls`);
    triangles within the cohesion range ``reach`` but not touching attract only.  With
    liquid bridges (:mod:`.wet_walls`) a triangle in range holds a slot (its bridge's
    history, bridge block at column n_spring; its wall film cell is the triangle's);
    liquid, wet, wall_film, cell_area, cell_grid as in :func:`dem_force_body`."""
    lb = coh_id == C_LB
    cx, cy, cz = cell_coords(xi, yi, zi, m_lo, m_inv_cell, m_dims)
    cell = cx + m_dims[0] * (cy + m_dims[1] * cz)
    tol = 1e-9 * ri
    rc = ri + reach  # == ri for dry contact
    seen = 0
    n_slots = slot_tri.shape[1]
    for s in range(m_cell_start[cell], m_cell_start[cell + 1]):
        t = m_tri_index[s]
        qx, qy, qz, _feat = closest_point_triangle(xi, yi, zi, tri[t, 0], tri[t, 1], tri[t, 2],
                                                   tri[t, 3], tri[t, 4], tri[t, 5],
                                                   tri[t, 6], tri[t, 7], tri[t, 8])
        d2 = (xi - qx) ** 2 + (yi - qy) ** 2 + (zi - qz) ** 2
        if d2 >= rc * rc or d2 == 0.0:
            continue
        d = math.sqrt(d2)
        skip = False
        for s2 in range(m_cell_start[cell], m_cell_start[cell + 1]):
            t2 = m_tri_index[s2]
            if t2 == t:
                continue
            bx, by, bz, _f2 = closest_point_triangle(xi, yi, zi, tri[t2, 0], tri[t2, 1], tri[t2, 2],
                                                     tri[t2, 3], tri[t2, 4], tri[t2, 5],
                                                     tri[t2, 6], tri[t2, 7], tri[t2, 8])
            db = math.sqrt((xi - bx) ** 2 + (yi - by) ** 2 + (zi - bz) ** 2)
            if db > d + tol:
                continue
            if _on_triangle(qx, qy, qz, tri, t2, tol):
                if db < d - tol or t2 < t:
                    skip = True
                    break
        if skip:
            continue
        nx = (xi - qx) / d
        ny = (yi - qy) / d
        nz = (zi - qz) / d
        delta = ri - d
        wi = tri_wall[t]
        if lb:
            k = -1
            for q in range(n_slots):
                if slot_tri[i, q] == t:
                    k = q
                    break
            if k < 0:
                for q in range(n_slots):
                    if slot_tri[i, q] < 0:
                        k = q
                        break
                if k >= 0:
                    slot_tri[i, k] = t
                    for h in range(hist_m.shape[2]):
                        hist_m[i, k, h] = 0.0
            if k >= 0:
                seen |= 1 << k
                vrx, vry, vrz, wwx, wwy, wwz = wall_relative_velocity(wall_kin, wi, qx, qy, qz, v,
                                                                      w, i, ri, nx, ny, nz)
                (Fn, ftx, fty, ftz, mrx, mry, mrz, ft, imp, v_imp, release, formed,
                 u_form) = wall_bridge_contact(
                    i, k, hist_m, n_spring, delta, nx, ny, nz, vrx, vry, vrz, w[i, 0] - wwx,
                    w[i, 1] - wwy, w[i, 2] - wwz, ri, m_i, I_i, mi, wall_mat[wi], pp, normal_id,
                    tang_id, roll_id, liquid, wet, dt, phi_i, int(cell_grid[wi, CG_OFF]) + t,
                    wall_film, cell_area)
                tally_wet_wall(wall_tally, i, wi, imp, v_imp, formed, u_form)
                wall_tally[i, wi, WT_FORCE] += Fn
                wall_tally[i, wi, WT_TFORCE] += ft
                fx, fy, fz, tx, ty, tz = add_contact(fx, fy, fz, tx, ty, tz, Fn, nx, ny, nz,
                                                     ftx, fty, ftz, mrx, mry, mrz, ri)
                if release == 1:
                    slot_tri[i, k] = -1
                    for h in range(hist_m.shape[2]):
                        hist_m[i, k, h] = 0.0
                continue
            if delta <= 0.0:  # no free slot: no bridge
                continue
        if d2 >= ri * ri:  # inside the cohesion range, not touching (never when dry)
            fa = cohesion_force(coh_id, pp, mi, wall_mat[wi], -delta, ri)
            fx -= fa * nx
            fy -= fa * ny
            fz -= fa * nz
            continue
        # history slot of this triangle, or a free one (new contact)
        k = -1
        for q in range(n_slots):
            if slot_tri[i, q] == t:
                k = q
                break
        new = k < 0
        if new:
            for q in range(n_slots):
                if slot_tri[i, q] < 0:
                    k = q
                    break
        vrx, vry, vrz, wwx, wwy, wwz = wall_relative_velocity(wall_kin, wi, qx, qy, qz, v, w, i, ri,
                                                              nx, ny, nz)
        if k >= 0:
            seen |= 1 << k
            if new:
                slot_tri[i, k] = t
                for h in range(hist_m.shape[2]):
                    hist_m[i, k, h] = 0.0
        if new:
            wall_tally[i, wi, WT_IMPACTS] += 1.0
            wall_tally[i, wi, WT_IMPACT_SPEED] += max(-(vrx * nx + vry * ny + vrz * nz), 0.0)
        Fn, ftx, fty, ftz, mrx, mry, mrz, ft = slot_contact_response(
            normal_id, tang_id, roll_id, coh_id, pp, mi, wall_mat[wi], delta, nx, ny, nz,
            vrx, vry, vrz, w[i, 0] - wwx, w[i, 1] - wwy, w[i, 2] - wwz, ri, m_i, I_i, hist_m, i,
            k, dt, phi_i, wall_wet_fraction(pp, mi, wall_mat[wi]))
        wall_tally[i, wi, WT_FORCE] += Fn
        wall_tally[i, wi, WT_TFORCE] += ft
        fx, fy, fz, tx, ty, tz = add_contact(fx, fy, fz, tx, ty, tz, Fn, nx, ny, nz,
                                             ftx, fty, ftz, mrx, mry, mrz, ri)
    for q in range(n_slots):
        if slot_tri[i, q] >= 0 and ((seen >> q) & 1) == 0:
            slot_tri[i, q] = -1
            zero = 1
            if lb:
                zero = mesh_bridge_release(hist_m, i, q, n_spring, wet)
            if zero == 1:
                for h in range(hist_m.shape[2]):
                    hist_m[i, q, h] = 0.0
    return fx, fy, fz, tx, ty, tz


@kernel
def wall_near_body(i, x, radius, reach, wall_type, wall_params, always, wall_near):
    """Bit mask of the walls within ``reach`` (the skin plus the interaction range) of
    particle i at a rebuild.

    A wall outside the mask had a gap >= range + skin; the particle moves < skin/2 before the
    next rebuild, so the wall cannot touch it meanwhile.  ``always`` (int64 mask) marks
    walls that move (translating) and are evaluated every step regardless.
    """
    m = always
    for wi in range(min(wall_type.shape[0], 63)):
        if wall_type[wi] == MESH_TYPE:
            continue
        delta, _nx, _ny, _nz, _px, _py, _pz = wall_contact(wall_type[wi], wall_params, wi,
                                                           x[i, 0], x[i, 1], x[i, 2], radius[i])
        if delta > -reach:
            m |= 1 << wi
    wall_near[i] = m


@kernel
def dem_gather_body(i, x, v, w, radius, force, torque, nbr_start, in_start, in_k, touch,
                    share, coll):
    """Pass 2: add to particle i the shares its owners left in the slots of its incoming
    list (in_k[in_start[i]:in_start[i+1]], owners < i).

    A slot's touch flag is TOUCH_CONTACT, TOUCH_COHESIVE (attraction only: its share is
    added, no collision) or TOUCH_NEW (new contact: counted as a collision of i too, with the
    impact normal speed recomputed from both particles' motion; the
    owner is found by :func:`.neighbors.owner_of_slot`).  Shapes as in
    :func:`dem_force_body`; in_start (N+1,) int64, in_k (M,) int32.
    """
    fx = force[i, 0]
    fy = force[i, 1]
    fz = force[i, 2]
    tx = torque[i, 0]
    ty = torque[i, 1]
    tz = torque[i, 2]
    for q in range(in_start[i], in_start[i + 1]):
        k = in_k[q]
        t = touch[k]
        if t == TOUCH_APART:
            continue
        fx += share[k, 0]
        fy += share[k, 1]
        fz += share[k, 2]
        tx += share[k, 3]
        ty += share[k, 4]
        tz += share[k, 5]
        if t == TOUCH_NEW:
            j = owner_of_slot(nbr_start, k)
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            inv_d = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
            nx = dx * inv_d
            ny = dy * inv_d
            nz = dz * inv_d
            ri = radius[i]
            rj = radius[j]
            ax = ri * w[i, 0] + rj * w[j, 0]
            ay = ri * w[i, 1] + rj * w[j, 1]
            az = ri * w[i, 2] + rj * w[j, 2]
            cx, cy, cz = cross(ax, ay, az, nx, ny, nz)
            vn = ((v[i, 0] - v[j, 0]) - cx) * nx + ((v[i, 1] - v[j, 1]) - cy) * ny + ((v[i, 2] - v[j, 2]) - cz) * nz
            v_imp = max(-vn, 0.0)
            coll[i, CT_COUNT] += 1.0
            coll[i, CT_SPEED] += v_imp
            coll[i, CT_HIST + impact_speed_bin(v_imp)] += 1.0
    force[i, 0] = fx
    force[i, 1] = fy
    force[i, 2] = fz
    torque[i, 0] = tx
    torque[i, 1] = ty
    torque[i, 2] = tz
