"""Ray-casting spray model (003 section 3.4: "In the spray nozzle, which is assumed to be
a single point, many rays originate ... Each of the rays detects intersecting particles
... The spraying is done in every single DEM-timestep").

Rays.  ``n`` rays leave the nozzle tip, spread uniformly over the solid angle of the spray
cone (half-angle ``alpha``) by a deterministic spherical Fibonacci (sunflower) pattern:
ray k has ``cos(theta_k) = 1 - (1 - cos(alpha)) (k + 1/2) / n`` (equal solid angle per
ray, since ``dOmega = d(cos theta) dphi``) and azimuth ``phi_k = k * pi (3 - sqrt 5)``
(golden angle).  Each ray carries ``mass_flow / n`` and ends on the cone's flat base at
axial distance ``L`` (the zone length), i.e. at ``t_max = L / cos(theta_k)``.  A ray
deposits its mass on the *first* particle it intersects before ``t_max`` (shadowing); a
ray that hits nothing passes (overspray / to the wall).  With ``all_hits=True`` every
intersected particle counts a spray event (the "number of particles sprayed" of 003
section 4), the mass still going to the first.

Traversal.  One ray per kernel index walks a uniform cell grid over the cone's bounding
box with the 3-D DDA of Amanatides & Woo (1987, "A fast voxel traversal algorithm for ray
tracing", Eurographics).  Each particle near the cone is entered in every cell its padded
bounding box overlaps (cells >= one diameter: at most 2 x 2 x 2 = 8 cells), by sorting
cell keys.  A ray tests the spheres listed in each cell it visits and stops at the first
cell whose exit distance is beyond its best hit (every sphere it meets before that point
is listed in a cell already visited).  For ``all_hits`` a sphere is counted in the cell
whose parameter interval holds its entry distance, so once per ray; the list is built in
two passes (count, scan, fill).  The kernel writes per-ray outputs only; the per-particle
sums are a host-side ``bincount``, so no two threads write the same memory.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..backend import Backend, kernel, physics
from .liquid import (
    DEFAULT_FILM_THICKNESS,
    DEFAULT_LIQUID_DENSITY,
    Nozzle,
    SprayError,
    SprayStepLedger,
    book_deposit,
    check_positive,
    check_spray_arrays,
)
from .ranks import OneProcess

log = logging.getLogger(__name__)

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))  # rad
CELL_OVER_DIAMETER = 1.001  # grid cell >= 1.001 largest diameter: a padded box spans <= 2 cells
BOX_PAD = 1e-4              # particle boxes padded by 1e-4 cell (robust to DDA round-off)


@physics
def ray_sphere_entry(ox, oy, oz, dx, dy, dz, cx, cy, cz, r):
    """Distance t [m] along the ray ``o + t d`` (``d`` unit) at which it enters the sphere
    of centre ``c`` and radius ``r`` [m]: the smaller root of ``|o + t d - c|^2 = r^2``,
    ``t = b - sqrt(b^2 - (|c - o|^2 - r^2))`` with ``b = (c - o) . d``, evaluated as
    ``(|c - o|^2 - r^2) / (b + sqrt(...))`` (no cancellation).  0 when ``o`` is inside the
    sphere; ``inf`` when the ray misses it or it lies behind the origin.
    """
    lx = cx - ox
    ly = cy - oy
    lz = cz - oz
    b = lx * dx + ly * dy + lz * dz
    c = lx * lx + ly * ly + lz * lz - r * r
    if c <= 0.0:
        return 0.0
    disc = b * b - c
    if disc < 0.0 or b <= 0.0:
        return math.inf
    return c / (b + math.sqrt(disc))


@kernel
def aabb_cell_keys_body(k, near, x, radius, lo, inv_cell, dims, pad, m, keys):
    """keys[k, s] = cell * m + k for the (up to 8) cells overlapped by the box of
    particle ``near[k]`` padded by ``pad`` [m]; unused slots get ``n_cells * m + k``."""
    j = near[k]
    rp = radius[j] + pad
    ax = (x[j, 0] - lo[0]) * inv_cell
    ay = (x[j, 1] - lo[1]) * inv_cell
    az = (x[j, 2] - lo[2]) * inv_cell
    d = rp * inv_cell
    x0 = min(max(int(math.floor(ax - d)), 0), dims[0] - 1)
    y0 = min(max(int(math.floor(ay - d)), 0), dims[1] - 1)
    z0 = min(max(int(math.floor(az - d)), 0), dims[2] - 1)
    x1 = min(max(int(math.floor(ax + d)), 0), dims[0] - 1)
    y1 = min(max(int(math.floor(ay + d)), 0), dims[1] - 1)
    z1 = min(max(int(math.floor(az + d)), 0), dims[2] - 1)
    n_cells = dims[0] * dims[1] * dims[2]
    s = 0
    for c in range(2):
        for b in range(2):
            for a in range(2):
                if x0 + a <= x1 and y0 + b <= y1 and z0 + c <= z1:
                    keys[k, s] = (x0 + a + dims[0] * (y0 + b + dims[1] * (z0 + c))) * m + k
                else:
                    keys[k, s] = n_cells * m + k
                s += 1


@physics
def dda_axis(d, lo_a, i_a, cell, o_a):
    """One axis of the 3-D DDA (Amanatides & Woo 1987): for a ray component d from o_a in
    cell i_a of a grid starting at lo_a with edge ``cell`` [m], the step (-1, 0, 1), the
    ray parameter of the next cell boundary and the parameter per cell."""
    if d > 0.0:
        return 1, (lo_a + (i_a + 1) * cell - o_a) / d, cell / d
    if d < 0.0:
        return -1, (lo_a + i_a * cell - o_a) / d, -cell / d
    return 0, math.inf, math.inf


@kernel
def ray_walk_body(q, origin, dirs, t_max, lo, cell, dims, cell_start, cell_particles, x,
                  radius, mode, out_start, out_j, counts, hit, t_hit):
    """Walk ray q through the cell grid (Amanatides & Woo DDA, module doc).

    Writes ``hit[q]`` = first particle intersected before ``t_max[q]`` (-1: none) and
    ``t_hit[q]`` its entry distance [m] (inf: none).  ``mode`` 0: first hit only (stops
    early); 1: also ``counts[q]`` = particles intersected; 2: also their indices into
    ``out_j[out_start[q]:]``.
    """
    ox = origin[0]
    oy = origin[1]
    oz = origin[2]
    dx = dirs[q, 0]
    dy = dirs[q, 1]
    dz = dirs[q, 2]
    tm = t_max[q]
    inv = 1.0 / cell
    ix = min(max(int(math.floor((ox - lo[0]) * inv)), 0), dims[0] - 1)
    iy = min(max(int(math.floor((oy - lo[1]) * inv)), 0), dims[1] - 1)
    iz = min(max(int(math.floor((oz - lo[2]) * inv)), 0), dims[2] - 1)
    sx, nx, ddx = dda_axis(dx, lo[0], ix, cell, ox)
    sy, ny, ddy = dda_axis(dy, lo[1], iy, cell, oy)
    sz, nz, ddz = dda_axis(dz, lo[2], iz, cell, oz)
    best_t = math.inf
    best_j = -1
    c = 0
    w = 0
    if mode == 2:
        w = out_start[q]
    t_enter = 0.0
    walking = True
    while walking:
        t_exit = min(min(nx, ny), min(nz, tm))
        last = t_exit >= tm
        cid = ix + dims[0] * (iy + dims[1] * iz)
        for s in range(cell_start[cid], cell_start[cid + 1]):
            j = cell_particles[s]
            t = ray_sphere_entry(ox, oy, oz, dx, dy, dz, x[j, 0], x[j, 1], x[j, 2], radius[j])
            if t <= tm:
                if t < best_t or (t == best_t and j < best_j):
                    best_t = t
                    best_j = j
                if mode >= 1 and t >= t_enter and (t < t_exit or last):
                    if mode == 2:
                        out_j[w] = j
                        w += 1
                    c += 1
        if last or (mode == 0 and best_t <= t_exit):
            walking = False
        else:
            if nx <= ny and nx <= nz:
                ix += sx
                nx += ddx
            elif ny <= nz:
                iy += sy
                ny += ddy
            else:
                iz += sz
                nz += ddz
            if ix < 0 or iy < 0 or iz < 0 or ix >= dims[0] or iy >= dims[1] or iz >= dims[2]:
                walking = False
            t_enter = t_exit
    hit[q] = best_j
    t_hit[q] = best_t
    counts[q] = c


def cone_rays(nozzle: Nozzle) -> tuple[np.ndarray, np.ndarray]:
    """Ray directions (R, 3) [-] and lengths t_max (R,) [m] of the spherical Fibonacci
    pattern on the cone's cap (module doc), R = ``nozzle.rays``."""
    n = nozzle.rays
    k = np.arange(n, dtype=np.float64)
    cos_t = 1.0 - (1.0 - math.cos(nozzle.half_angle)) * (k + 0.5) / n
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    phi = k * GOLDEN_ANGLE
    e1, e2 = nozzle.basis()
    dirs = (cos_t[:, None] * nozzle.direction[None, :]
            + (sin_t * np.cos(phi))[:, None] * e1[None, :]
            + (sin_t * np.sin(phi))[:, None] * e2[None, :])
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    return dirs, nozzle.length / cos_t


def cone_box(nozzle: Nozzle, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (lo, hi) [m] of the spray cone (tip and base disc), grown by margin."""
    base = nozzle.position + nozzle.length * nozzle.direction
    ext = nozzle.radius_at(nozzle.length) * np.sqrt(np.maximum(1.0 - nozzle.direction ** 2, 0.0))
    lo = np.minimum(nozzle.position, base - ext) - margin
    hi = np.maximum(nozzle.position, base + ext) + margin
    return lo, hi


@dataclass
class RayHits:
    """Per-ray result of one cast: ``hit`` (R,) int64 first particle or -1, ``t_hit`` (R,)
    entry distance [m] (inf: none); with all_hits, ``start`` (R+1,) and ``j`` (M,): the
    particles intersected by ray q are ``j[start[q]:start[q+1]]`` (else None)."""

    hit: object
    t_hit: object
    start: object = None
    j: object = None


class RaycastSpray:
    """Ray-casting spray model (module doc); registry name ``"raycast"``.

    Parameters
    ----------
    nozzles : the nozzles (each casts ``nozzle.rays`` rays, independently)
    backend : array namespace and kernel target
    liquid_density : [kg/m^3], for the film footprint of the wetted-fraction update
    film_thickness : [m], film footprint ``a = m / (rho_l h_f)`` (see :mod:`.liquid`)
    all_hits : every intersected particle counts a spray event (mass to the first only)
    """

    name = "raycast"

    def __init__(self, nozzles: list[Nozzle], backend: Backend,
                 liquid_density: float = DEFAULT_LIQUID_DENSITY,
                 film_thickness: float = DEFAULT_FILM_THICKNESS, all_hits: bool = False):
        self.nozzles = list(nozzles)
        if not self.nozzles:
            raise SprayError("RaycastSpray needs at least one nozzle")
        self.be = backend
        self.liquid_density = check_positive("liquid_density", liquid_density, "kg/m^3")
        self.film_thickness = check_positive("film_thickness", film_thickness, "m")
        self.all_hits = bool(all_hits)
        xp = backend.xp
        self._rays = []
        for nz in self.nozzles:
            dirs, t_max = cone_rays(nz)
            self._rays.append((xp.asarray(nz.position), xp.asarray(dirs), xp.asarray(t_max)))
        #: where the particles are (:mod:`.ranks`): a ray's first particle over all ranks
        self.ranks = OneProcess()

    def _near_cone(self, nozzle: Nozzle, x, radius):
        """Boolean (N,): the sphere may intersect the cone (conservative: the distance of
        the centre to the cone's side line is at most r; module doc)."""
        xp = self.be.xp
        rel = x - xp.asarray(nozzle.position)[None, :]
        z = rel @ xp.asarray(nozzle.direction)
        rho = xp.sqrt(xp.maximum(xp.einsum("ij,ij->i", rel, rel) - z * z, 0.0))
        reach = radius / math.cos(nozzle.half_angle)
        return ((z >= -radius) & (z <= nozzle.length + radius)
                & (rho <= xp.maximum(z, 0.0) * nozzle.tan_half_angle + reach))

    def cast(self, k: int, x, radius) -> RayHits:
        """Cast nozzle k's rays into the particles (x (N,3) [m], radius (N,) [m])."""
        be, xp, nz = self.be, self.be.xp, self.nozzles[k]
        origin, dirs, t_max = self._rays[k]
        n_rays = nz.rays
        hit = xp.full(n_rays, -1, dtype=np.int64)
        t_hit = xp.full(n_rays, math.inf)
        near = xp.nonzero(self._near_cone(nz, x, radius))[0].astype(np.int64)
        m = int(near.shape[0])
        if m == 0:
            if self.all_hits:
                return RayHits(hit, t_hit, xp.zeros(n_rays + 1, dtype=np.int64), xp.zeros(0, dtype=np.int64))
            return RayHits(hit, t_hit)
        r_max = float(radius[near].max())
        lo, hi = cone_box(nz, r_max)
        span = hi - lo
        cell = CELL_OVER_DIAMETER * 2.0 * r_max
        dims = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
        while dims.prod() > max(8 * m, 64):  # dilute: coarser cells, same result
            cell *= 1.26
            dims = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
        n_cells = int(dims.prod())
        lo_d, dims_d = xp.asarray(lo), xp.asarray(dims)
        keys = xp.empty((m, 8), dtype=np.int64)
        aabb_cell_keys_body(be, m, near=near, x=x, radius=radius, lo=lo_d, inv_cell=1.0 / cell,
            dims=dims_d, pad=BOX_PAD * cell, m=m, keys=keys)
        keys = xp.sort(keys.ravel())
        cell_particles = near[keys % m]
        cell_start = xp.searchsorted(keys // m, xp.arange(n_cells + 1, dtype=np.int64))
        counts = xp.zeros(n_rays, dtype=np.int64)
        args = dict(origin=origin, dirs=dirs, t_max=t_max, lo=lo_d, cell=float(cell), dims=dims_d,
                    cell_start=cell_start, cell_particles=cell_particles, x=x, radius=radius,
                    counts=counts, hit=hit, t_hit=t_hit)
        if not self.all_hits:
            ray_walk_body(be, n_rays, **args, mode=0, out_start=counts, out_j=counts)
            return RayHits(hit, t_hit)
        ray_walk_body(be, n_rays, **args, mode=1, out_start=counts, out_j=counts)
        start = xp.zeros(n_rays + 1, dtype=np.int64)
        start[1:] = xp.cumsum(counts)
        out_j = xp.zeros(int(start[-1]), dtype=np.int64)
        ray_walk_body(be, n_rays, **args, mode=2, out_start=start, out_j=out_j)
        return RayHits(hit, t_hit, start, out_j)

    def deposit(self, x, radius, dt: float, liquid, spray, pid=None) -> SprayStepLedger:
        """One spray step of length dt [s]: each ray's ``mass_flow dt / rays`` to its first
        particle; +1 spray event per particle hit (any ray; with ``all_hits`` any
        intersection); wetted fraction update; returns the step's mass balance.

        ``pid`` (N,) int64: the particles' ids, for the ranks' choice of a ray's first
        particle under MPI (:mod:`.ranks`; the nearest entry, equal distances to the
        lower id); unused on one process."""
        xp = self.be.xp
        n = check_spray_arrays(x, radius, liquid, spray)
        sprayed = sum(nz.mass_flow for nz in self.nozzles) * float(dt)
        received = xp.zeros(n)
        flagged = xp.zeros(n, dtype=bool)
        passed = 0.0
        for k, nz in enumerate(self.nozzles):
            m_ray = nz.mass_flow * float(dt) / nz.rays
            res = self.cast(k, x, radius)
            first, missed = self.ranks.first_hits(res.hit, res.t_hit, pid)
            per = xp.bincount(first + 1, minlength=n + 1)  # [0]: rays that hit nothing here
            received += per[1:] * m_ray
            passed += (int(per[0]) if missed is None else missed) * m_ray
            if self.all_hits:
                flagged |= xp.bincount(res.j, minlength=n)[:n] > 0
            else:
                flagged |= per[1:] > 0
        hit = flagged.astype(np.int8)
        hits = book_deposit(self.be, received, hit, radius, liquid, spray,
                            self.liquid_density, self.film_thickness)
        deposited = float(self.ranks.sum(received.sum().reshape(1))[0])
        return SprayStepLedger(sprayed, deposited, float(passed), hits)
