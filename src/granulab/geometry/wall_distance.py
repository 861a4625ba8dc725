"""Particle-wall contact geometry for the kernels (CPU and CUDA, one source).

Every function here is a ``@physics`` scalar function: it reads one row ``w`` of the
packed wall array ``wp (n_walls, WALL_PARAM_LEN)`` (layout in
:mod:`granulab.geometry.primitives`) and returns plain floats, so the DEM kernels call
it from their bodies on both targets.

Contact tuple ``(delta, nx, ny, nz, cx, cy, cz)`` for a sphere of centre p and radius r:

* ``delta`` [m] = r - (distance from p to the surface); ``delta > 0`` means contact.
  Sided surfaces (plane, the lateral faces of cylinder / frustum, box faces) use the
  *signed* distance, so a centre that crossed the surface gives delta > r and the
  normal still pushes it back; edges (rims, apex, box edges) use the true distance.
* ``(nx, ny, nz)``: unit normal pointing from the wall into the particle centre;
* ``(cx, cy, cz)`` [m]: contact point on the surface (the closest surface point).

Walls that are far away return a negative ``delta`` (never NaN).  Closest-point
regions of a finite surface of revolution are found in the meridional half-plane
(rho, z) from the closest point on the generating segment; for a triangle by Ericson's
Voronoi-region method (Ericson, Real-Time Collision Detection, 2005, sec. 5.1.5).
"""
from __future__ import annotations

import math

from ..backend import physics
from .primitives import BOX, CYLINDER, DISK, FRUSTUM, PLANE, SIDE_INSIDE

NO_CONTACT_DELTA = -1.0e300  # delta of an unknown wall type (never in contact)

# triangle closest-point features (closest_point_triangle)
TRI_FACE = 0
TRI_EDGE_AB = 1
TRI_EDGE_BC = 2
TRI_EDGE_CA = 3
TRI_VERTEX_A = 4
TRI_VERTEX_B = 5
TRI_VERTEX_C = 6


@physics
def any_perpendicular(ax, ay, az):
    """A unit vector perpendicular to the unit vector a (used when a direction is undefined)."""
    if abs(ax) < 0.9:
        # a x e_x
        ux, uy, uz = 0.0, az, -ay
    else:
        # a x e_y
        ux, uy, uz = -az, 0.0, ax
    n = math.sqrt(ux * ux + uy * uy + uz * uz)
    return ux / n, uy / n, uz / n


@physics
def plane_contact(wp, w, px, py, pz, radius):
    """One-sided plane: signed distance d = (p - point)·n, delta = r - d, normal = n."""
    nx = wp[w, 3]
    ny = wp[w, 4]
    nz = wp[w, 5]
    d = (px - wp[w, 0]) * nx + (py - wp[w, 1]) * ny + (pz - wp[w, 2]) * nz
    return radius - d, nx, ny, nz, px - d * nx, py - d * ny, pz - d * nz


@physics
def revolution_segment_contact(ox, oy, oz, ax, ay, az, ra, za, rb, zb, side, px, py, pz, radius):
    """Contact with the surface of revolution swept by the meridional segment
    (ra, za) -> (rb, zb) (rho = distance from the axis, z along the unit axis a from o).

    ``side`` = -1 (SIDE_INSIDE: particle on the axis side), +1 (outside) or 0 (both:
    whichever side the centre is on).  Closest point on the segment at parameter t:
    interior (0 < t < 1) -> signed lateral distance; clamped t -> rim circle (edge
    contact, true distance).
    """
    vx = px - ox
    vy = py - oy
    vz = pz - oz
    z = vx * ax + vy * ay + vz * az
    rx = vx - z * ax
    ry = vy - z * ay
    rz = vz - z * az
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    if rho > 1e-30:
        ex, ey, ez = rx / rho, ry / rho, rz / rho
    else:
        ex, ey, ez = any_perpendicular(ax, ay, az)
    dr = rb - ra
    dz = zb - za
    seg_len = math.sqrt(dr * dr + dz * dz)
    t = ((rho - ra) * dr + (z - za) * dz) / (seg_len * seg_len)
    if side == 0.0:
        # two-sided shell: the side of the generator line the centre lies on
        side = 1.0 if (rho - ra) * dz - (z - za) * dr >= 0.0 else -1.0
    if t > 0.0 and t < 1.0:
        # outward (away from the axis) unit normal of the generator in the (rho, z) plane
        n_rho = dz / seg_len * side
        n_z = -dr / seg_len * side
        d = (rho - ra) * n_rho + (z - za) * n_z
        q_rho = rho - d * n_rho
        q_z = z - d * n_z
    else:
        if t <= 0.0:
            q_rho, q_z = ra, za
        else:
            q_rho, q_z = rb, zb
        e_rho = rho - q_rho
        e_z = z - q_z
        d = math.sqrt(e_rho * e_rho + e_z * e_z)
        if d > 1e-30:
            n_rho = e_rho / d
            n_z = e_z / d
        else:
            n_rho = dz / seg_len * side
            n_z = -dr / seg_len * side
    nx = n_rho * ex + n_z * ax
    ny = n_rho * ey + n_z * ay
    nz = n_rho * ez + n_z * az
    cx = ox + q_z * ax + q_rho * ex
    cy = oy + q_z * ay + q_rho * ey
    cz = oz + q_z * az + q_rho * ez
    return radius - d, nx, ny, nz, cx, cy, cz


@physics
def cylinder_contact(wp, w, px, py, pz, radius):
    """Finite cylinder (tube): lateral surface for z_min < z < z_max, rim circles beyond."""
    return revolution_segment_contact(wp[w, 0], wp[w, 1], wp[w, 2], wp[w, 3], wp[w, 4], wp[w, 5],
                                      wp[w, 6], wp[w, 7], wp[w, 6], wp[w, 8], wp[w, 9],
                                      px, py, pz, radius)


@physics
def frustum_contact(wp, w, px, py, pz, radius):
    """Frustum / cone lateral surface: r_bottom at z = 0, r_top at z = height."""
    return revolution_segment_contact(wp[w, 0], wp[w, 1], wp[w, 2], wp[w, 3], wp[w, 4], wp[w, 5],
                                      wp[w, 6], 0.0, wp[w, 7], wp[w, 8], wp[w, 9],
                                      px, py, pz, radius)


@physics
def disk_contact(wp, w, px, py, pz, radius):
    """Two-sided flat annulus: face contact (normal ±n) when the projection of p lies in
    inner_radius <= s <= radius, else contact with the nearer rim circle (edge)."""
    nx = wp[w, 3]
    ny = wp[w, 4]
    nz = wp[w, 5]
    vx = px - wp[w, 0]
    vy = py - wp[w, 1]
    vz = pz - wp[w, 2]
    h = vx * nx + vy * ny + vz * nz
    ux = vx - h * nx
    uy = vy - h * ny
    uz = vz - h * nz
    s = math.sqrt(ux * ux + uy * uy + uz * uz)
    r_out = wp[w, 6]
    r_in = wp[w, 7]
    if s >= r_in and s <= r_out:
        sgn = 1.0 if h >= 0.0 else -1.0
        return radius - abs(h), sgn * nx, sgn * ny, sgn * nz, px - h * nx, py - h * ny, pz - h * nz
    if s > 1e-30:
        ex, ey, ez = ux / s, uy / s, uz / s
    else:
        ex, ey, ez = any_perpendicular(nx, ny, nz)
    s_c = r_out if s > r_out else r_in
    cx = wp[w, 0] + s_c * ex
    cy = wp[w, 1] + s_c * ey
    cz = wp[w, 2] + s_c * ez
    dx = px - cx
    dy = py - cy
    dz = pz - cz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)  # > 0 since s != s_c
    return radius - d, dx / d, dy / d, dz / d, cx, cy, cz


@physics
def box_face_contact(wp, w, face, px, py, pz, radius):
    """Face ``face`` (0: x=lo, 1: x=hi, 2: y=lo, 3: y=hi, 4: z=lo, 5: z=hi) of an inside
    box as a one-sided plane with inward normal (same as the planes of Box.to_planes)."""
    axis = face // 2
    upper = face % 2 == 1
    c = wp[w, 3 + axis] if upper else wp[w, axis]
    p_axis = px if axis == 0 else (py if axis == 1 else pz)
    d = c - p_axis if upper else p_axis - c
    sgn = -1.0 if upper else 1.0
    nx = sgn if axis == 0 else 0.0
    ny = sgn if axis == 1 else 0.0
    nz = sgn if axis == 2 else 0.0
    return radius - d, nx, ny, nz, px - d * nx, py - d * ny, pz - d * nz


@physics
def box_outside_contact(wp, w, px, py, pz, radius):
    """Solid box obstacle: closest point of the box (faces, edges, corners); a centre
    inside the box is pushed out through the nearest face (delta = r + depth)."""
    qx = min(max(px, wp[w, 0]), wp[w, 3])
    qy = min(max(py, wp[w, 1]), wp[w, 4])
    qz = min(max(pz, wp[w, 2]), wp[w, 5])
    dx = px - qx
    dy = py - qy
    dz = pz - qz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d > 0.0:
        return radius - d, dx / d, dy / d, dz / d, qx, qy, qz
    # centre inside: nearest face
    best = 1.0e300
    best_face = 0
    for face in range(6):
        axis = face // 2
        p_axis = px if axis == 0 else (py if axis == 1 else pz)
        depth = wp[w, 3 + axis] - p_axis if face % 2 == 1 else p_axis - wp[w, axis]
        if depth < best:
            best = depth
            best_face = face
    axis = best_face // 2
    sgn = 1.0 if best_face % 2 == 1 else -1.0
    nx = sgn if axis == 0 else 0.0
    ny = sgn if axis == 1 else 0.0
    nz = sgn if axis == 2 else 0.0
    return radius + best, nx, ny, nz, px + best * nx, py + best * ny, pz + best * nz


@physics
def wall_part_count(wtype, wp, w):
    """How many contact parts wall ``w`` has: 6 for an inside box (its faces), else 1."""
    if wtype == BOX and wp[w, 9] == SIDE_INSIDE:
        return 6
    return 1


@physics
def wall_contact_part(wtype, wp, w, part, px, py, pz, radius):
    """Contact with part ``part`` (< wall_part_count) of wall ``w`` (see module doc)."""
    if wtype == BOX and wp[w, 9] == SIDE_INSIDE:
        return box_face_contact(wp, w, part, px, py, pz, radius)
    return wall_contact(wtype, wp, w, px, py, pz, radius)


@physics
def wall_contact(wtype, wp, w, px, py, pz, radius):
    """Contact tuple (delta, nx, ny, nz, cx, cy, cz) of a sphere with wall row ``w``.

    ``wtype``: PLANE | CYLINDER | FRUSTUM | DISK | BOX (primitives.type_code).  For an
    *inside* box this returns only the deepest face; kernels that must see a particle in
    a corner touch three faces either pack the box with Box.to_planes() or loop
    ``part < wall_part_count(...)`` with :func:`wall_contact_part`.
    """
    if wtype == PLANE:
        return plane_contact(wp, w, px, py, pz, radius)
    if wtype == CYLINDER:
        return cylinder_contact(wp, w, px, py, pz, radius)
    if wtype == FRUSTUM:
        return frustum_contact(wp, w, px, py, pz, radius)
    if wtype == DISK:
        return disk_contact(wp, w, px, py, pz, radius)
    if wtype == BOX:
        if wp[w, 9] != SIDE_INSIDE:
            return box_outside_contact(wp, w, px, py, pz, radius)
        best = box_face_contact(wp, w, 0, px, py, pz, radius)
        for face in range(1, 6):
            c = box_face_contact(wp, w, face, px, py, pz, radius)
            if c[0] > best[0]:
                best = c
        return best
    return NO_CONTACT_DELTA, 0.0, 0.0, 1.0, px, py, pz


@physics
def closest_point_segment(px, py, pz, ax, ay, az, bx, by, bz):
    """Closest point of segment ab to p: (qx, qy, qz, t), t in [0, 1] along a -> b."""
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    l2 = abx * abx + aby * aby + abz * abz
    t = 0.0
    if l2 > 0.0:
        t = ((px - ax) * abx + (py - ay) * aby + (pz - az) * abz) / l2
        t = min(max(t, 0.0), 1.0)
    return ax + t * abx, ay + t * aby, az + t * abz, t


@physics
def _degenerate_triangle_closest(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of a zero-area triangle: the best of its three edges."""
    best_d2 = 1.0e300
    qx = ax
    qy = ay
    qz = az
    feature = TRI_VERTEX_A
    for e in range(3):
        if e == 0:
            ux, uy, uz, vx, vy, vz = ax, ay, az, bx, by, bz
        elif e == 1:
            ux, uy, uz, vx, vy, vz = bx, by, bz, cx, cy, cz
        else:
            ux, uy, uz, vx, vy, vz = cx, cy, cz, ax, ay, az
        sx, sy, sz, t = closest_point_segment(px, py, pz, ux, uy, uz, vx, vy, vz)
        d2 = (px - sx) ** 2 + (py - sy) ** 2 + (pz - sz) ** 2
        if d2 < best_d2:
            best_d2 = d2
            qx, qy, qz = sx, sy, sz
            if t <= 0.0:
                feature = TRI_VERTEX_A + e
            elif t >= 1.0:
                feature = TRI_VERTEX_A + (e + 1) % 3
            else:
                feature = TRI_EDGE_AB + e
    return qx, qy, qz, feature


@physics
def closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point q of triangle abc to p and its Voronoi feature.

    Returns (qx, qy, qz, feature): 0 face interior, 1 edge ab, 2 edge bc, 3 edge ca,
    4 vertex a, 5 vertex b, 6 vertex c.  Ericson (2005) sec. 5.1.5 region tests; zero-area
    triangles fall back to the closest of their edges.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    # |ab x ac|^2 tiny relative to |ab|^2 |ac|^2: degenerate (collinear) triangle
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    n2 = nx * nx + ny * ny + nz * nz
    ab2 = abx * abx + aby * aby + abz * abz
    ac2 = acx * acx + acy * acy + acz * acz
    if not n2 > 1e-24 * ab2 * ac2:
        return _degenerate_triangle_closest(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, TRI_VERTEX_A
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, TRI_VERTEX_B
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, TRI_EDGE_AB
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, TRI_VERTEX_C
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        wgt = d2 / (d2 - d6)
        return ax + wgt * acx, ay + wgt * acy, az + wgt * acz, TRI_EDGE_CA
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        wgt = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + wgt * (cx - bx), by + wgt * (cy - by), bz + wgt * (cz - bz), TRI_EDGE_BC
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    wgt = vc * denom
    return (ax + abx * v + acx * wgt, ay + aby * v + acy * wgt, az + abz * v + acz * wgt,
            TRI_FACE)


@physics
def triangle_contact(tri, t, px, py, pz, radius):
    """Contact of a sphere with triangle ``t`` of ``tri (T, 9)`` [m] (rows a, b, c).

    Returns (delta, nx, ny, nz, cx, cy, cz, feature); triangles are two-sided: in the
    face region the normal is the face normal (b-a)x(c-a)/|..| turned to the centre's side
    (+ when the centre lies in the plane), at edges and vertices it points from the closest
    point to the centre.  ``feature`` (0 face, 1-3 edges, 4-6 vertices) lets a kernel
    drop duplicate edge / vertex contacts shared by neighbouring triangles.
    """
    ax = tri[t, 0]
    ay = tri[t, 1]
    az = tri[t, 2]
    bx = tri[t, 3]
    by = tri[t, 4]
    bz = tri[t, 5]
    cx = tri[t, 6]
    cy = tri[t, 7]
    cz = tri[t, 8]
    qx, qy, qz, feature = closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
    fx = (by - ay) * (cz - az) - (bz - az) * (cy - ay)
    fy = (bz - az) * (cx - ax) - (bx - ax) * (cz - az)
    fz = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fn > 0.0:
        fx, fy, fz = fx / fn, fy / fn, fz / fn
    else:
        fx, fy, fz = 0.0, 0.0, 1.0
    if feature == TRI_FACE:
        # face region: exact plane distance and normal (no round-off direction from p - q)
        h = (px - ax) * fx + (py - ay) * fy + (pz - az) * fz
        sgn = 1.0 if h >= 0.0 else -1.0
        return (radius - abs(h), sgn * fx, sgn * fy, sgn * fz,
                px - h * fx, py - h * fy, pz - h * fz, feature)
    dx = px - qx
    dy = py - qy
    dz = pz - qz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d > 1e-30:
        nx, ny, nz = dx / d, dy / d, dz / d
    else:
        nx, ny, nz = fx, fy, fz
    return radius - d, nx, ny, nz, qx, qy, qz, feature
