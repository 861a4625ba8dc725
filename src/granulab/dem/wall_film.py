"""Wall film cells: the liquid on the walls, held per wall surface grid cell (seed 001
section 2.2.2, Figure 1b, eqs (20)-(21)).

Every wall surface is divided into cells, each holding a liquid mass [kg]; all cells of
all walls form one flat array ``wall_film (K,)`` (device array, run state of the ``wet``
subsystem, checkpointed).  A cell's film thickness is h_wall = film / (rho_l A) (001:
"the liquid volume associated with the wetted wall grid cell divided by its surface
area"); a wall bridge takes the film under the particle's projection, film pi r_i^2 / A
(001 eq (20), :func:`.contact.liquid_bridge.wall_cell_share`), and gets back half the
bridge when it ruptures (001 below eq (23): "distributed evenly among the contact
partners").

Cell layout (:class:`WallFilmCells`, host side; the kernels read ``cell_grid (n_w,
CG_WIDTH)``), edge about ``[wet] wall_cell_size`` [m], each area exact (analytic):

=========  =================================================================  =======
wall       coordinates of the grid                                             grids
=========  =================================================================  =======
CYLINDER   theta (around the axis, from the frame vector e1) x z (axial)        1 / 2
FRUSTUM    theta x axial coordinate z in [0, height] (slant cells)              1 / 2
DISK       theta x r in [inner_radius, radius], one grid per face               2
PLANE      (u, v) along the frame vectors e1, e2, bounded by the projection     1
           of the domain box's corners onto the plane
BOX        (outside, a solid obstacle) one (u, v) grid per face                 6
mesh       one cell per triangle (its area)                                     -
=========  =================================================================  =======

A two-sided (``side = "both"``) cylinder or frustum, and every disk, keeps one grid per
side: the side is that of the contact normal (from the wall into the particle).  Points
outside a grid's bounds (a plane contact beyond the domain box's projection, a rim
contact) go to the nearest cell.

**Rotating walls** (the rotor plate, a spinning drum: ``wall_kin`` omega about the
wall's own axis, which leaves its shape unchanged) carry their cells along: the contact
point's angle theta is measured in the wall's body frame, theta - phi with phi =
(omega . axis) t the angle turned since t = 0 (:func:`wall_angle`).  Planes and boxes are
taken as not turning (their omega only moves their surface).  Translating walls carry
their grid with their reference point.

The **cell pass** (:func:`wall_cell_exchange_body`, one serial kernel of one index, so
race-free and identical on CPU and GPU) runs after the force kernel and before
:func:`.bridges.bridge_exchange_body`: it returns the wall share m_b of every wall and
mesh bridge that ruptured this step to its cell (the column ``LB_CELL`` of the bridge
block, set when the bridge formed), then takes the m_b of every bridge formed this step
from its cell, scaled down to the film the cell has when the requests on it exceed it.
It visits only the particles whose wall bridges formed or ruptured this step (the wet
tally ``WET_CELL_EV``).
"""
from __future__ import annotations

import math

import numpy as np

from ..backend import kernel, physics
from ..geometry.primitives import (BOX, CYLINDER, DISK, FRUSTUM, P_DIR, P_POINT, P_R0, P_R1,
                                   P_R2, P_SIDE, PLANE, SIDE_BOTH)
from .bridges import WET_CELL_EV, WET_WALL_IN, WET_WALL_OUT
from .contact.liquid_bridge import (LB_ACTIVE, LB_CELL, LB_MA, LB_MB, LB_NEW, LB_NONE,
                                    LB_RUPTURED, LB_STATE)
from .materials import P_LB_HWALL, P_LB_RHO
from .mesh_walls import MESH_TYPE

# cell_grid row layout: first cell, cells along the two grid coordinates (n1, n2; a box:
# cells along x, y, z), their widths (d1, d2; box: dx, dy, dz), the lower bounds of the
# coordinates (lo1, lo2; a box: its lo corner), the number of grids (sides), the frame
# vectors e1, e2 (3 each) of the surface coordinates
CG_OFF, CG_N1, CG_N2, CG_N3, CG_D1, CG_D2, CG_D3, CG_LO1, CG_LO2, CG_LO3, CG_SIDES = range(11)
CG_E1, CG_E2 = 11, 14
CG_WIDTH = 17
TWO_PI = 2.0 * math.pi


def axis_frame(axis) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors e1, e2 completing the unit ``axis`` to a right-handed frame
    (e1 x e2 = axis); e1 is perpendicular to axis and to the coordinate axis least
    aligned with it."""
    a = np.asarray(axis, dtype=np.float64)
    ref = np.zeros(3)
    ref[int(np.argmin(np.abs(a)))] = 1.0
    e1 = np.cross(a, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return e1, e2


@physics
def _clamp_index(q, d, n):
    """Cell index of coordinate q [m or rad] above the grid's lower bound (width d, n
    cells), clamped to 0 .. n - 1."""
    k = int(math.floor(q / d))
    if k < 0:
        return 0
    if k > n - 1:
        return n - 1
    return k


@physics
def wall_angle(kin, wp, w, time):
    """Angle phi [rad] the wall row ``w`` has turned about its own axis by ``time`` [s]:
    phi = (omega . a) t, omega = kin[w, 3:6] [rad/s] (wall_kin layout of :mod:`.forces`),
    a = wp[w, 3:6] the row's unit axis (cylinder, frustum, disk; the cells turn with the
    wall only about that axis, the one rotation that leaves its shape unchanged)."""
    return time * (kin[w, 3] * wp[w, P_DIR] + kin[w, 4] * wp[w, P_DIR + 1]
                   + kin[w, 5] * wp[w, P_DIR + 2])


@physics
def wall_cell_index(wtype, wp, grid, w, px, py, pz, nx, ny, nz, angle):
    """Film cell (index into ``wall_film``) of analytic wall row ``w`` at surface point
    p [m], contact normal n (from the wall into the particle), the wall turned by
    ``angle`` [rad] about its axis (:func:`wall_angle`; cylinder, frustum, disk).

    wtype the type code; wp (n_w, WALL_PARAM_LEN) the packed rows; grid (n_w, CG_WIDTH)
    the cell layout (:class:`WallFilmCells`).  Returns -1 for a type without cells."""
    off = int(grid[w, CG_OFF])
    n1 = int(grid[w, CG_N1])
    n2 = int(grid[w, CG_N2])
    if wtype == BOX:
        n3 = int(grid[w, CG_N3])
        ax = 0
        an = abs(nx)
        if abs(ny) > an:
            ax = 1
            an = abs(ny)
        if abs(nz) > an:
            ax = 2
        pos = 0
        if (ax == 0 and nx > 0.0) or (ax == 1 and ny > 0.0) or (ax == 2 and nz > 0.0):
            pos = 1
        # face f = 2 ax + pos spans the two other axes (b < c); faces before it
        nxy = n1 * n2
        nxz = n1 * n3
        nyz = n2 * n3
        if ax == 0:
            base = pos * nyz
            ib = _clamp_index(py - grid[w, CG_LO2], grid[w, CG_D2], n2)
            ic = _clamp_index(pz - grid[w, CG_LO3], grid[w, CG_D3], n3)
            return off + base + ic * n2 + ib
        if ax == 1:
            base = 2 * nyz + pos * nxz
            ib = _clamp_index(px - grid[w, CG_LO1], grid[w, CG_D1], n1)
            ic = _clamp_index(pz - grid[w, CG_LO3], grid[w, CG_D3], n3)
            return off + base + ic * n1 + ib
        base = 2 * nyz + 2 * nxz + pos * nxy
        ib = _clamp_index(px - grid[w, CG_LO1], grid[w, CG_D1], n1)
        ic = _clamp_index(py - grid[w, CG_LO2], grid[w, CG_D2], n2)
        return off + base + ic * n1 + ib
    rx = px - wp[w, P_POINT]
    ry = py - wp[w, P_POINT + 1]
    rz = pz - wp[w, P_POINT + 2]
    e1x = grid[w, CG_E1]
    e1y = grid[w, CG_E1 + 1]
    e1z = grid[w, CG_E1 + 2]
    e2x = grid[w, CG_E2]
    e2y = grid[w, CG_E2 + 1]
    e2z = grid[w, CG_E2 + 2]
    if wtype == PLANE:
        u = rx * e1x + ry * e1y + rz * e1z
        v = rx * e2x + ry * e2y + rz * e2z
        i1 = _clamp_index(u - grid[w, CG_LO1], grid[w, CG_D1], n1)
        i2 = _clamp_index(v - grid[w, CG_LO2], grid[w, CG_D2], n2)
        return off + i2 * n1 + i1
    if wtype != CYLINDER and wtype != FRUSTUM and wtype != DISK:
        return -1
    axx = wp[w, P_DIR]
    axy = wp[w, P_DIR + 1]
    axz = wp[w, P_DIR + 2]
    z = rx * axx + ry * axy + rz * axz
    qx = rx - z * axx  # radial vector
    qy = ry - z * axy
    qz = rz - z * axz
    theta = math.atan2(qx * e2x + qy * e2y + qz * e2z, qx * e1x + qy * e1y + qz * e1z) - angle
    theta = theta - TWO_PI * math.floor(theta / TWO_PI)
    i1 = _clamp_index(theta, grid[w, CG_D1], n1)
    side = 0
    if wtype == DISK:
        r = math.sqrt(qx * qx + qy * qy + qz * qz)
        i2 = _clamp_index(r - grid[w, CG_LO2], grid[w, CG_D2], n2)
        if nx * axx + ny * axy + nz * axz > 0.0:
            side = 1
    else:
        i2 = _clamp_index(z - grid[w, CG_LO2], grid[w, CG_D2], n2)
        if int(grid[w, CG_SIDES]) == 2 and nx * qx + ny * qy + nz * qz > 0.0:
            side = 1
    return off + side * n1 * n2 + i2 * n1 + i1


@physics(inline=True)
def slot_wall_cell(state, wtype, wp, grid, kin, w, px, py, pz, nx, ny, nz, time):
    """The film cell a wall slot's bridge may form on: :func:`wall_cell_index` at the
    contact point while the slot holds no bridge (``state`` LB_NONE or LB_RUPTURED: it
    may form this step), else -1 (an intact bridge keeps the cell it formed on)."""
    if state != LB_RUPTURED and state != LB_NONE:
        return -1
    return wall_cell_index(wtype, wp, grid, w, px, py, pz, nx, ny, nz, wall_angle(kin, wp, w, time))


@kernel
def wall_cell_exchange_body(i, n, wall_film, req, wet, hist_w, hist_m, c):
    """The cell pass (module doc), launched with one index (i = 0): particles 0 .. n-1,
    their wall slots hist_w and mesh slots hist_m (N, S, H), bridge block at column c;
    wall_film (K,) [kg] the cells' liquid, req (K,) scratch, wet (N, WET_WIDTH) the wet
    tallies (WET_CELL_EV: this step's wall events; WET_WALL_IN / OUT: cumulative liquid
    taken from / given to the cells [kg], statistics).  Serial: deterministic, race-free
    and identical on every device."""
    ns_w = hist_w.shape[1]
    ns_m = hist_m.shape[1]
    # returns first (ruptured bridges give their wall half back), and zero the requests
    for p in range(n):
        if wet[p, WET_CELL_EV] == 0.0:
            continue
        for q in range(ns_w + ns_m):
            if q < ns_w:
                hb = hist_w[p, q]
            else:
                hb = hist_m[p, q - ns_w]
            st = hb[c + LB_STATE]
            if st == LB_RUPTURED:
                k = int(hb[c + LB_CELL])
                wall_film[k] += hb[c + LB_MB]
                wet[p, WET_WALL_OUT] += hb[c + LB_MB]
                hb[c + LB_MB] = 0.0
            elif st == LB_NEW:
                req[int(hb[c + LB_CELL])] = 0.0
    # the requests of the bridges formed this step, per cell
    for p in range(n):
        if wet[p, WET_CELL_EV] == 0.0:
            continue
        for q in range(ns_w + ns_m):
            if q < ns_w:
                hb = hist_w[p, q]
            else:
                hb = hist_m[p, q - ns_w]
            if hb[c + LB_STATE] == LB_NEW:
                req[int(hb[c + LB_CELL])] += hb[c + LB_MB]
    # take them, scaled to the cell's film where they exceed it (scale stored as
    # -1 - s in req once computed); never more than the cell still has
    for p in range(n):
        if wet[p, WET_CELL_EV] == 0.0:
            continue
        for q in range(ns_w + ns_m):
            if q < ns_w:
                hb = hist_w[p, q]
            else:
                hb = hist_m[p, q - ns_w]
            if hb[c + LB_STATE] != LB_NEW:
                continue
            k = int(hb[c + LB_CELL])
            r = req[k]
            if r >= 0.0:
                s = 1.0
                if r > wall_film[k]:
                    s = max(wall_film[k], 0.0) / r
                req[k] = -1.0 - s
            s = -1.0 - req[k]
            m = hb[c + LB_MB]
            if s < 1.0:
                m = m * s
            if m > wall_film[k]:
                m = max(wall_film[k], 0.0)
            hb[c + LB_MB] = m
            wall_film[k] -= m
            wet[p, WET_WALL_IN] += m


class WallFilmCells:
    """The film cells of all walls (module doc): ``grid (n_w, CG_WIDTH)`` for the
    kernels, and per cell its ``area (K,)`` [m^2], ``centre (K, 3)`` [m] (at t = 0) and
    ``wall (K,)`` int32 (the wall row).

    walls : :class:`.walls.WallSet`; meshes : :class:`.mesh_walls.MeshSet` or None;
    domain_lo, domain_hi (3,) [m] bound the planes; cell_size [m] the cells' edge.
    """

    def __init__(self, walls, meshes, domain_lo, domain_hi, cell_size: float):
        if not cell_size > 0.0:
            raise ValueError(f"wall_cell_size = {cell_size!r} must be > 0 [m]")
        self.cell_size = float(cell_size)
        n_w = len(walls)
        self.grid = np.zeros((n_w, CG_WIDTH))
        areas, centres, owner = [], [], []
        lo = np.asarray(domain_lo, dtype=np.float64)
        hi = np.asarray(domain_hi, dtype=np.float64)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        off = 0
        tri_off = -1
        for w in range(n_w):
            t = int(walls.type[w])
            row = walls.params[w]
            if t == MESH_TYPE:
                continue
            a, cen = self._layout(w, t, row, corners)
            self.grid[w, CG_OFF] = off
            areas.append(a)
            centres.append(cen)
            owner.append(np.full(len(a), w, dtype=np.int32))
            off += len(a)
        if meshes is not None and len(meshes):
            tri = meshes.tri.reshape(-1, 3, 3)
            a = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            tri_off = off
            areas.append(a)
            centres.append(tri.mean(axis=1))
            owner.append(np.asarray(meshes.tri_wall, dtype=np.int32))
            off += len(a)
        for w in range(n_w):  # a mesh wall's cell of triangle t: CG_OFF + t
            if int(walls.type[w]) == MESH_TYPE:
                self.grid[w, CG_OFF] = tri_off
        self.area = np.concatenate(areas) if areas else np.zeros(0)
        self.centre = np.concatenate(centres) if centres else np.zeros((0, 3))
        self.wall = np.concatenate(owner) if owner else np.zeros(0, dtype=np.int32)
        self.n = int(self.area.shape[0])
        if np.any(self.area <= 0.0):
            k = int(np.argmin(self.area))
            raise ValueError(f"wall film cell {k} of wall {walls.names[self.wall[k]]!r} has "
                             f"area {self.area[k]!r} m^2 (degenerate triangle?); cells need > 0")

    def _count(self, length: float) -> int:
        return max(1, int(round(length / self.cell_size)))

    def _layout(self, w, t, row, corners):
        """Fill grid row w, return (areas, centres) of its cells in index order."""
        g = self.grid[w]
        pt = row[P_POINT:P_POINT + 3]
        if t == BOX:
            return self._box(g, row)
        ax = row[P_DIR:P_DIR + 3]
        e1, e2 = axis_frame(ax)
        g[CG_E1:CG_E1 + 3] = e1
        g[CG_E2:CG_E2 + 3] = e2
        if t == PLANE:
            rel = corners - pt
            u, v = rel @ e1, rel @ e2
            n1, n2 = self._count(u.max() - u.min()), self._count(v.max() - v.min())
            d1, d2 = (u.max() - u.min()) / n1, (v.max() - v.min()) / n2
            g[[CG_N1, CG_N2, CG_D1, CG_D2, CG_LO1, CG_LO2, CG_SIDES]] = (
                n1, n2, d1, d2, u.min(), v.min(), 1)
            uu = u.min() + (np.arange(n1) + 0.5) * d1
            vv = v.min() + (np.arange(n2) + 0.5) * d2
            U, V = np.meshgrid(uu, vv)  # (n2, n1): index i2 n1 + i1
            cen = pt + U.reshape(-1, 1) * e1 + V.reshape(-1, 1) * e2
            return np.full(n1 * n2, d1 * d2), cen
        if t == CYLINDER:
            R, z0, z1 = row[P_R0], row[P_R1], row[P_R2]
            n1, n2 = self._count(TWO_PI * R), self._count(z1 - z0)
            d1, d2 = TWO_PI / n1, (z1 - z0) / n2
            sides = 2 if row[P_SIDE] == SIDE_BOTH else 1
            g[[CG_N1, CG_N2, CG_D1, CG_D2, CG_LO2, CG_SIDES]] = (n1, n2, d1, d2, z0, sides)
            a = np.full(n1 * n2, R * d1 * d2)
            th = (np.arange(n1) + 0.5) * d1
            zz = z0 + (np.arange(n2) + 0.5) * d2
            TH, Z = np.meshgrid(th, zz)
            rr = np.full_like(TH, R)
        elif t == FRUSTUM:
            rb, rt, H = row[P_R0], row[P_R1], row[P_R2]
            slant = math.hypot(rt - rb, H)
            n1, n2 = self._count(TWO_PI * max(rb, rt)), self._count(slant)
            d1, d2 = TWO_PI / n1, H / n2
            sides = 2 if row[P_SIDE] == SIDE_BOTH else 1
            g[[CG_N1, CG_N2, CG_D1, CG_D2, CG_LO2, CG_SIDES]] = (n1, n2, d1, d2, 0.0, sides)
            za = np.arange(n2) * d2
            zb = np.append(za[1:], H)
            ra, rbnd = rb + (rt - rb) * za / H, rb + (rt - rb) * zb / H
            # a band of the lateral surface: dtheta * (slant / H) * (r_a + r_b) / 2 * dz
            band = d1 * (slant / H) * 0.5 * (ra + rbnd) * (zb - za)
            a = np.repeat(band, n1)
            th = (np.arange(n1) + 0.5) * d1
            TH, Z = np.meshgrid(th, 0.5 * (za + zb))
            rr = rb + (rt - rb) * Z / H
        elif t == DISK:
            R, r0 = row[P_R0], row[P_R1]
            n1, n2 = self._count(TWO_PI * R), self._count(R - r0)
            d1, d2 = TWO_PI / n1, (R - r0) / n2
            g[[CG_N1, CG_N2, CG_D1, CG_D2, CG_LO2, CG_SIDES]] = (n1, n2, d1, d2, r0, 2)
            ra = r0 + np.arange(n2) * d2
            rbnd = np.append(ra[1:], R)
            a = np.repeat(0.5 * d1 * (rbnd * rbnd - ra * ra), n1)
            sides = 2
            th = (np.arange(n1) + 0.5) * d1
            TH, rr = np.meshgrid(th, 0.5 * (ra + rbnd))
            Z = np.zeros_like(TH)
        else:
            raise ValueError(f"wall row {w}: type {t} has no film cells")
        radial = np.cos(TH).reshape(-1, 1) * e1 + np.sin(TH).reshape(-1, 1) * e2
        cen = pt + rr.reshape(-1, 1) * radial + Z.reshape(-1, 1) * ax
        return np.tile(a, sides), np.tile(cen, (sides, 1))

    def _box(self, g, row):
        """An outside box: faces x-lo, x-hi, y-lo, y-hi, z-lo, z-hi, each a grid over its
        two other axes (index ic n_b + ib, b < c)."""
        lo, hi = row[0:3], row[3:6]
        L = hi - lo
        n = [self._count(x) for x in L]
        d = L / n
        g[[CG_N1, CG_N2, CG_N3]] = n
        g[[CG_D1, CG_D2, CG_D3]] = d
        g[[CG_LO1, CG_LO2, CG_LO3]] = lo
        g[CG_SIDES] = 6
        areas, cens = [], []
        for ax in range(3):
            b, c = [k for k in range(3) if k != ax]
            for pos in range(2):
                cb = lo[b] + (np.arange(n[b]) + 0.5) * d[b]
                cc = lo[c] + (np.arange(n[c]) + 0.5) * d[c]
                CB, CC = np.meshgrid(cb, cc)  # (n_c, n_b): index ic n_b + ib
                cen = np.zeros((CB.size, 3))
                cen[:, ax] = hi[ax] if pos else lo[ax]
                cen[:, b] = CB.reshape(-1)
                cen[:, c] = CC.reshape(-1)
                areas.append(np.full(CB.size, d[b] * d[c]))
                cens.append(cen)
        return np.concatenate(areas), np.concatenate(cens)

    def initial_film(self, pp: np.ndarray, wall_material: np.ndarray) -> np.ndarray:
        """The cells' liquid at the start [kg] (K,): rho_l h_0 A, h_0 the largest pair key
        ``wall_film_thickness`` of the wall material's pairs (pp (n_mat, n_mat,
        PAIR_WIDTH)), rho_l that pair's liquid density; 0 = dry walls (001's start)."""
        n_w = len(wall_material)
        h0, rho = np.zeros(n_w), np.zeros(n_w)
        for w, mw in enumerate(wall_material):
            k = int(np.argmax(pp[:, mw, P_LB_HWALL]))
            h0[w], rho[w] = pp[k, mw, P_LB_HWALL], pp[k, mw, P_LB_RHO]
        return rho[self.wall] * h0[self.wall] * self.area

    def wall_totals(self, film: np.ndarray, n_walls: int) -> tuple[np.ndarray, np.ndarray]:
        """Per wall row: the film mass [kg] and the wetted area (cells with film > 0)
        [m^2] of host ``film (K,)``."""
        m = np.bincount(self.wall, weights=film, minlength=n_walls)
        a = np.bincount(self.wall, weights=np.where(film > 0.0, self.area, 0.0), minlength=n_walls)
        return m, a


def deposit_on_cells(cells: "WallFilmCells", walls, wall_film, xp, wall: np.ndarray,
                     x: np.ndarray, mass: float, time: float) -> np.ndarray:
    """Put ``mass`` [kg] at each point x (n, 3) [m] that reached analytic wall row
    ``wall`` (n,) into the film cell under it (the closest surface point, the wall turned
    to ``time`` [s]): droplets landing on a wall wet it there (001 Fig. 1b).  Host side
    (few points per step); ``wall_film`` (K,) device array, updated in place.  Returns
    (n,) bool: the points that found a cell (a wall type without cells: False)."""
    from ..geometry.wall_distance import wall_contact

    n = int(wall.shape[0])
    idx = np.full(n, -1, dtype=np.int64)
    wp, kin = walls.params, walls.kin
    for k in range(n):
        w = int(wall[k])
        t = int(walls.type[w])
        if t == MESH_TYPE:
            continue
        _d, nx, ny, nz, px, py, pz = wall_contact(t, wp, w, float(x[k, 0]), float(x[k, 1]),
                                                  float(x[k, 2]), 0.0)
        idx[k] = wall_cell_index(t, wp, cells.grid, w, px, py, pz, nx, ny, nz,
                                 wall_angle(kin, wp, w, float(time)))
    ok = idx >= 0
    if np.any(ok):
        add = np.bincount(idx[ok], minlength=cells.n).astype(np.float64) * float(mass)
        wall_film += xp.asarray(add)
    return ok


def release_removed_bridges(state, mask: np.ndarray, wall_film, owned: int | None = None) -> float:
    """Before an outlet removes the particles ``mask`` (N,) bool: every intact bridge of
    a removed particle ruptures (host side; removal is rare).  A kept pair partner gets
    its own share back into its film ``liquid`` (and out of its ``bridge_liquid``), a
    wall or mesh bridge gives its wall share back to its film cell (``wall_film`` (K,)
    [kg], device array, updated in place); the removed particle's own shares are
    returned [kg] (it leaves with its film plus them).  The slots are emptied.

    ``owned``: only the rows 0 .. owned-1 are this process's (the MPI decomposition,
    :mod:`granulab.parallel.wet`; default all): a removed row beyond them is a copy of a
    particle another process owns and releases, so its shares are not returned here and
    its wall and mesh bridges are left to that process (its kept partners here still
    get their shares back).

    Called after a DEM step (the exchange pass done): intact bridges are NEW (pairs
    only) or ACTIVE; RUPTURED pair slots hold no liquid any more."""
    be = state.be
    nl = state.contacts
    c = nl.lb_col
    if c < 0 or not np.any(mask):
        return 0.0
    held = (LB_NEW, LB_ACTIVE)
    n_own = state.n if owned is None else int(owned)
    liquid = be.to_host(state.liquid).copy()
    blq = be.to_host(state.bridge_liquid).copy()
    out = 0.0
    if nl.j.shape[0] and nl.start.shape[0] == state.n + 1:
        start = be.to_host(nl.start)
        j = be.to_host(nl.j)
        hist = be.to_host(nl.hist).copy()
        owner = np.repeat(np.arange(state.n), np.diff(start))
        st = hist[:, c + LB_STATE]
        k = np.nonzero(np.isin(st, held) & (mask[owner] | mask[j]))[0]
        for kk in k:  # few: the bridges of the particles leaving now
            i_, j_ = owner[kk], j[kk]
            m_a, m_b = hist[kk, c + LB_MA], hist[kk, c + LB_MB]
            for p, m in ((i_, m_a), (j_, m_b)):
                if mask[p]:
                    if p < n_own:
                        out += m
                else:
                    liquid[p] += m
                    blq[p] -= m
            hist[kk, c:] = 0.0
        if k.size:
            nl.hist[...] = be.xp.asarray(hist)
    film = be.to_host(wall_film).copy()
    rows = np.nonzero(mask[:n_own])[0]
    for name in ("hist_w", "hist_m"):
        h = be.to_host(getattr(state, name)).copy()
        if h.shape[1] == 0:
            continue
        changed = False
        for p in rows:
            for q in range(h.shape[1]):
                if h[p, q, c + LB_STATE] in held:
                    film[int(h[p, q, c + LB_CELL])] += h[p, q, c + LB_MB]
                    out += h[p, q, c + LB_MA]
                    h[p, q, c:] = 0.0
                    changed = True
        if changed:
            getattr(state, name)[...] = be.xp.asarray(h)
    wall_film[...] = be.xp.asarray(film)
    state.liquid[...] = be.xp.asarray(liquid)
    state.bridge_liquid[...] = be.xp.asarray(blq)
    return float(out)
