"""Pure physics of spray droplets treated as discrete elements (004 §2.2.1, §2.3.1).

Seed 004 models the spray droplets as DEM particles: created at a rate ``N_d`` in a small
volume below the nozzle, carried by the nozzle gas, deposited on the particle or wall
they touch first ("every droplet particle that collides with the wall or with another
particle will be deposited on the surface or wall. After the collision event the droplet
particle is deleted"), deleted as overspray when they leave the domain.

Every function here is a scalar ``@physics`` function (CPU and CUDA from one source) of
SI quantities, except where noted.

Droplet motion (one-way coupled: the liquid mass loading of the gas is small, so the
droplets do not act on the gas)::

    m_d dv/dt = beta_d (u_g - v) + m_d g (1 - rho_g / rho_d)

with the isolated-sphere (Schiller-Naumann) drag ``beta_d = pi/8 mu_g d_d (C_D Re)``
(003 eq (8); :func:`granulab.coupling.drag.single_sphere.drag_schiller_naumann` at
``eps_g = 1``) and the buoyancy of a hydrostatic gas (the ``rho_d - rho_g`` of the
droplet Archimedes number, 004 eq (17)).  With ``beta_d`` and ``u_g`` frozen over a
(sub-)step of length h the equation is linear and is integrated *exactly*
(:func:`drag_relaxation_step`, an exponential integrator): unconditionally stable, exact
terminal velocity ``v_inf = u_g + tau g'`` (``tau = m_d / beta_d``), and first-order
accurate only in the lag of ``beta_d``.
"""
from __future__ import annotations

import math

from granulab.backend import physics
from granulab.coupling.drag.single_sphere import drag_schiller_naumann
from granulab.geometry.primitives import CYLINDER, DISK, FRUSTUM, SIDE_BOTH
from granulab.geometry.wall_distance import wall_contact

#: no intersection on the segment (segment tests return a parameter s in [0, 1] or this)
NO_HIT = -1.0
#: bisection steps locating a wall contact on a segment: 2^-40 of the segment length
WALL_BISECTION_STEPS = 40


@physics
def droplet_mass(d_d, rho_d):
    """``m_d = rho_d pi d_d^3 / 6`` [kg]; ``d_d`` [m], ``rho_d`` [kg/m^3]."""
    return rho_d * math.pi * d_d * d_d * d_d / 6.0


@physics
def droplet_reynolds(rho_g, slip, d_d, mu_g):
    """Droplet Reynolds number ``Re = rho_g |u_g - v| d_d / mu_g`` [-] (free stream,
    ``eps_g = 1``: droplets fly in the dilute spray jet and freeboard)."""
    return rho_g * slip * d_d / mu_g


@physics
def droplet_drag_beta(rho_g, mu_g, d_d, slip):
    """Schiller-Naumann drag coefficient of an isolated droplet, ``beta_d`` [kg/s]:
    ``F = beta_d (u_g - v)``, ``beta_d = pi/8 mu_g d_d (C_D Re)`` (003 eq (8)); Stokes
    limit ``3 pi mu_g d_d``.  ``slip = |u_g - v|`` [m/s], ``mu_g`` [Pa s]."""
    Re = droplet_reynolds(rho_g, slip, d_d, mu_g)
    return drag_schiller_naumann(1.0, Re, d_d, mu_g, 1.0)


@physics
def buoyancy_factor(rho_g, rho_d):
    """``1 - rho_g / rho_d`` [-]: gravity less the buoyancy of a hydrostatic gas
    (``Ar_d`` carries ``rho_d - rho_g``, 004 eq (17))."""
    return 1.0 - rho_g / rho_d


@physics
def drag_relaxation_step(v, v_inf, tau, h):
    """Exact solution of ``dv/dt = (v_inf - v) / tau`` over ``h`` [s], one component.

    Returns ``(v(h), displacement)``: ``v(h) = v_inf + (v - v_inf) e^{-h/tau}`` [m/s] and
    ``x(h) - x(0) = v_inf h + (v - v_inf) tau (1 - e^{-h/tau})`` [m]; ``tau`` [s] is the
    droplet relaxation time ``m_d / beta_d``.  Stable for any ``h / tau``.
    """
    one_minus_e = -math.expm1(-h / tau)
    return v_inf + (v - v_inf) * (1.0 - one_minus_e), v_inf * h + (v - v_inf) * tau * one_minus_e


@physics
def segment_sphere_entry(ax, ay, az, bx, by, bz, cx, cy, cz, R):
    """First parameter ``s`` in [0, 1] where the point ``a + s (b - a)`` is within ``R``
    of ``c`` (swept sphere test), or :data:`NO_HIT`.

    ``|a + s d - c|^2 = R^2`` with ``d = b - a``: ``s^2 (d.d) + 2 s (d.f) + f.f - R^2 = 0``,
    ``f = a - c``; the entry root in the cancellation-free form ``s = C / (-B + sqrt(B^2
    - A C))``.  A start inside the sphere gives ``s = 0``.  [m] throughout.
    """
    fx = ax - cx
    fy = ay - cy
    fz = az - cz
    C = fx * fx + fy * fy + fz * fz - R * R
    if C <= 0.0:
        return 0.0
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    B = dx * fx + dy * fy + dz * fz
    if B >= 0.0:  # moving away from (or tangent to) the centre
        return NO_HIT
    A = dx * dx + dy * dy + dz * dz
    disc = B * B - A * C
    if disc < 0.0:
        return NO_HIT
    s = C / (-B + math.sqrt(disc))
    if s > 1.0:
        return NO_HIT
    return s


@physics
def segment_box_exit(ax, ay, az, bx, by, bz, lo, hi):
    """Parameter ``s`` in [0, 1] where the segment a -> b leaves the box [lo, hi]
    (lo, hi (3,) [m]), or :data:`NO_HIT` when b is inside the box.  A start outside
    the box gives 0."""
    if (bx >= lo[0] and bx <= hi[0] and by >= lo[1] and by <= hi[1]
            and bz >= lo[2] and bz <= hi[2]):
        return NO_HIT
    s = 1.0
    for axis in range(3):
        a = ax if axis == 0 else (ay if axis == 1 else az)
        b = bx if axis == 0 else (by if axis == 1 else bz)
        d = b - a
        if b > hi[axis] and d > 0.0:
            s = min(s, (hi[axis] - a) / d)
        elif b < lo[axis] and d < 0.0:
            s = min(s, (lo[axis] - a) / d)
    return max(s, 0.0)


@physics
def trilinear_cell_centred(u, lo, h, px, py, pz):
    """Trilinear interpolation of a cell-centred vector field at p.

    ``u (nx, ny, nz, 3)``: value at the cell centre ``lo + (i + 1/2) h``; ``lo, h (3,)``
    [m].  Beyond the outermost centres the nearest centre value is held (weights clamped
    to [0, 1]).  Returns ``(ux, uy, uz)`` in the units of u.
    """
    fx = (px - lo[0]) / h[0] - 0.5
    fy = (py - lo[1]) / h[1] - 0.5
    fz = (pz - lo[2]) / h[2] - 0.5
    nx = u.shape[0]
    ny = u.shape[1]
    nz = u.shape[2]
    i0 = min(max(int(math.floor(fx)), 0), max(nx - 2, 0))
    j0 = min(max(int(math.floor(fy)), 0), max(ny - 2, 0))
    k0 = min(max(int(math.floor(fz)), 0), max(nz - 2, 0))
    i1 = min(i0 + 1, nx - 1)
    j1 = min(j0 + 1, ny - 1)
    k1 = min(k0 + 1, nz - 1)
    tx = min(max(fx - i0, 0.0), 1.0)
    ty = min(max(fy - j0, 0.0), 1.0)
    tz = min(max(fz - k0, 0.0), 1.0)
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    for corner in range(8):
        ci = i1 if corner & 1 else i0
        cj = j1 if corner & 2 else j0
        ck = k1 if corner & 4 else k0
        w = (tx if corner & 1 else 1.0 - tx) * (ty if corner & 2 else 1.0 - ty) \
            * (tz if corner & 4 else 1.0 - tz)
        out0 += w * u[ci, cj, ck, 0]
        out1 += w * u[ci, cj, ck, 1]
        out2 += w * u[ci, cj, ck, 2]
    return out0, out1, out2


@physics
def thin_wall_side(wtype, wp, w, px, py, pz):
    """Signed side of p for a two-sided thin wall, 0.0 for a sided or solid wall.

    Disk: ``(p - centre) . n``; cylinder / frustum with side 'both': which side of the
    generating line in the meridional plane (the same test as
    :func:`granulab.geometry.wall_distance.revolution_segment_contact`).  A sign change
    between two points means the segment between them crossed the wall's plane or
    surface of revolution (inside its extent or not: the caller checks contact there).
    """
    vx = px - wp[w, 0]
    vy = py - wp[w, 1]
    vz = pz - wp[w, 2]
    ax = wp[w, 3]
    ay = wp[w, 4]
    az = wp[w, 5]
    z = vx * ax + vy * ay + vz * az
    if wtype == DISK:
        return z
    if (wtype == CYLINDER or wtype == FRUSTUM) and wp[w, 9] == SIDE_BOTH:
        rx = vx - z * ax
        ry = vy - z * ay
        rz = vz - z * az
        rho = math.sqrt(rx * rx + ry * ry + rz * rz)
        if wtype == CYLINDER:
            ra = wp[w, 6]
            za = wp[w, 7]
            rb = wp[w, 6]
            zb = wp[w, 8]
        else:
            ra = wp[w, 6]
            za = 0.0
            rb = wp[w, 7]
            zb = wp[w, 8]
        side = (rho - ra) * (zb - za) - (z - za) * (rb - ra)
        if side == 0.0:
            return 1e-300  # on the surface: a side, not "not thin"
        return side
    return 0.0


@physics
def wall_delta_on_segment(wtype, wp, w, ax, ay, az, bx, by, bz, s, r_d):
    """Contact depth ``delta`` [m] (wall_contact: > 0 touching) of a droplet of radius
    ``r_d`` at the point ``a + s (b - a)``."""
    c = wall_contact(wtype, wp, w, ax + s * (bx - ax), ay + s * (by - ay), az + s * (bz - az), r_d)
    return c[0]


@physics
def wall_entry_bisect(wtype, wp, w, ax, ay, az, bx, by, bz, s_out, s_in, r_d):
    """Refine a contact parameter between ``s_out`` (no contact) and ``s_in`` (contact)
    by bisection; returns the contact side of the final bracket."""
    for _ in range(WALL_BISECTION_STEPS):
        s_mid = 0.5 * (s_out + s_in)
        if wall_delta_on_segment(wtype, wp, w, ax, ay, az, bx, by, bz, s_mid, r_d) > 0.0:
            s_in = s_mid
        else:
            s_out = s_mid
    return s_in


@physics
def wall_segment_entry(wtype, wp, w, ax, ay, az, bx, by, bz, r_d):
    """Parameter ``s`` in [0, 1] where a droplet (radius ``r_d`` [m]) moving a -> b
    first touches wall row ``w`` of ``wp``, or :data:`NO_HIT`.

    Reuses the DEM's particle-wall contact (:func:`wall_contact`, ``delta > 0`` =
    touching).  Sided walls (planes, box faces, inside / outside cylinders and frusta,
    solid boxes) use a signed distance, so a droplet that crossed such a wall within the
    segment is caught at the end point b, whatever the step.  Two-sided thin walls
    (disks, 'both' shells) are caught by a sign change of :func:`thin_wall_side` with
    contact at the crossing.  The contact parameter is then located by bisection on
    the contact depth.  Not caught: a segment whose both ends lie outside a solid
    obstacle while it cuts a corner of it (the driver's sub-step length bounds that).
    """
    if wall_delta_on_segment(wtype, wp, w, ax, ay, az, bx, by, bz, 0.0, r_d) > 0.0:
        return 0.0
    if wall_delta_on_segment(wtype, wp, w, ax, ay, az, bx, by, bz, 1.0, r_d) > 0.0:
        return wall_entry_bisect(wtype, wp, w, ax, ay, az, bx, by, bz, 0.0, 1.0, r_d)
    f0 = thin_wall_side(wtype, wp, w, ax, ay, az)
    f1 = thin_wall_side(wtype, wp, w, bx, by, bz)
    if f0 == 0.0 or f1 == 0.0 or (f0 > 0.0) == (f1 > 0.0):
        return NO_HIT
    # crossing of the wall's surface: bisect the side function
    s_a = 0.0
    s_b = 1.0
    for _ in range(WALL_BISECTION_STEPS):
        s_mid = 0.5 * (s_a + s_b)
        f = thin_wall_side(wtype, wp, w, ax + s_mid * (bx - ax), ay + s_mid * (by - ay),
                           az + s_mid * (bz - az))
        if (f > 0.0) == (f0 > 0.0):
            s_a = s_mid
        else:
            s_b = s_mid
    if wall_delta_on_segment(wtype, wp, w, ax, ay, az, bx, by, bz, s_b, r_d) <= 0.0:
        return NO_HIT  # crossed the plane / surface outside the wall's extent
    return wall_entry_bisect(wtype, wp, w, ax, ay, az, bx, by, bz, 0.0, s_b, r_d)
