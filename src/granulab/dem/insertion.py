"""Particle insertion and removal: random packing, lattice beds, pouring, outlets.

Host-side (NumPy) set-up code, run before or between DEM steps; the arrays it takes
and returns are NumPy arrays (copy device arrays to the host first).

Regions are duck-typed: any object with

* ``region.contains(points)`` — points (m, 3) [m] -> bool (m,), and
* ``region.bounds()`` — ``(lo, hi)``, each (3,) [m], an axis-aligned box enclosing it;

optionally ``region.volume()`` [m^3] (used only for error messages; estimated by Monte
Carlo otherwise).  ``granulab.geometry.regions`` provides such regions.

Sphere-in-region test
---------------------
A sphere (centre c, radius r) is accepted when ``contains`` is true for its centre and
for the 48 vertices of a polytope circumscribed about it (:data:`SPHERE_CHECK_OFFSETS`
times r): the polytope whose faces are tangent to the sphere at the 26 directions
(±1, 0, 0), (±1, ±1, 0)/√2, (±1, ±1, ±1)/√3 and their permutations.  Because the
polytope contains the sphere, for a **convex** region the whole sphere is guaranteed
to be inside (the region contains the convex hull of the checked points).  The test is
exact (no gap) for walls whose normal is one of the 26 directions (axis-aligned boxes,
45° walls) and conservative otherwise: the sphere may be rejected when it stands within
0.082 r of a wall parallel to a coordinate axis (cylinders along x, y or z) and within
0.128 r of a wall of any orientation (cones).  For a non-convex region, a concave part
of the boundary with radius of curvature R (e.g. a draft tube inside an annulus) can
reach into the sphere by O(r^2/R) between the checked points.

Overlap search
--------------
Candidates are checked against placed spheres with a hash grid (cells of the largest
diameter, spheres sorted by linear cell id, neighbour cells found by ``searchsorted``),
all vectorised in NumPy.
"""
from __future__ import annotations

import itertools
import logging
import math
from typing import Any, Protocol

import numpy as np

from .distributions import SizeDistribution, as_generator, make_distribution

__all__ = [
    "InsertionError", "OutletRemoval", "PourInserter", "Region", "SPHERE_CHECK_OFFSETS",
    "lattice_fill", "random_pack", "region_volume", "sphere_inside",
]

log = logging.getLogger(__name__)

#: densest possible packing of equal spheres (Kepler), pi / (3 sqrt 2)
_MAX_SOLID_FRACTION = math.pi / (3.0 * math.sqrt(2.0))
#: largest number of candidate centres tested in one vectorised batch
_MAX_BATCH_CANDIDATES = 1 << 16
#: relative radius spread of the spheres placed together in one batch
_BATCH_RADIUS_SPREAD = 0.02


class Region(Protocol):
    """What insertion needs from a region (see module docstring)."""

    def contains(self, points: np.ndarray) -> np.ndarray: ...

    def bounds(self) -> tuple[np.ndarray, np.ndarray]: ...


class InsertionError(ValueError):
    """The region cannot take the requested particles.

    Attributes: ``achieved`` and ``requested`` particle counts and
    ``solid_fraction_requested`` (total sphere volume / region volume).
    """

    def __init__(self, message: str, achieved: int, requested: int,
                 solid_fraction_requested: float):
        super().__init__(message)
        self.achieved = achieved
        self.requested = requested
        self.solid_fraction_requested = solid_fraction_requested


def _circumscribed_polytope_vertices() -> np.ndarray:
    """Vertices (48, 3) of the polytope tangent to the unit sphere at the 26 directions."""
    normals = np.array([v for v in itertools.product((-1, 0, 1), repeat=3) if any(v)], float)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    triples = np.array(list(itertools.combinations(range(len(normals)), 3)))
    mats = normals[triples]
    good = np.abs(np.linalg.det(mats)) > 1e-9
    verts = np.linalg.solve(mats[good], np.ones((int(good.sum()), 3, 1)))[..., 0]
    feasible = np.all(verts @ normals.T <= 1.0 + 1e-9, axis=1)
    return np.unique(np.round(verts[feasible], 12), axis=0)


#: Offsets (48, 3) of the sphere check points for a unit radius (see module docstring).
SPHERE_CHECK_OFFSETS: np.ndarray = _circumscribed_polytope_vertices()


def _bounds(region: Any) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = region.bounds()
    lo = np.asarray(lo, dtype=float).reshape(3)
    hi = np.asarray(hi, dtype=float).reshape(3)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ValueError(f"region.bounds() must return finite (lo, hi) with hi > lo; got {lo}, {hi}")
    return lo, hi


def _contains(region: Any, points: np.ndarray) -> np.ndarray:
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    inside = np.asarray(region.contains(points), dtype=bool).reshape(-1)
    if inside.shape[0] != points.shape[0]:
        raise ValueError(f"region.contains must return shape ({points.shape[0]},); got {inside.shape}")
    return inside


#: spheres whose check points are tested in one call of the region's test
SPHERE_BLOCK = 2048


def sphere_inside(region: Any, centres: np.ndarray, radii: np.ndarray | float) -> np.ndarray:
    """Whether each sphere lies inside ``region`` (test described in the module docstring).

    centres (m, 3) [m], radii scalar or (m,) [m] -> bool (m,).  The centre is tested
    first; the 48 surface check points only for centres inside.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.broadcast_to(np.asarray(radii, dtype=float), (len(centres),))
    ok = _contains(region, centres)
    idx = np.flatnonzero(ok)
    # the check points in blocks of SPHERE_BLOCK spheres: the region's temporaries stay in
    # the cache (a seed-size fill tests ~10^7 points; one block each was ~1 GB of arrays)
    for b in range(0, idx.size, SPHERE_BLOCK):
        i = idx[b:b + SPHERE_BLOCK]
        pts = centres[i, None, :] + radii[i, None, None] * SPHERE_CHECK_OFFSETS[None, :, :]
        ok[i] = _contains(region, pts.reshape(-1, 3)).reshape(i.size, -1).all(axis=1)
    return ok


def region_volume(region: Any, samples: int = 200_000) -> float:
    """``region.volume()`` if it has one, else a Monte Carlo estimate [m^3]
    (relative standard error ~ sqrt((1-f)/(f samples)), f = filled fraction of the bounds)."""
    vol = getattr(region, "volume", None)
    if callable(vol):
        return float(vol())
    lo, hi = _bounds(region)
    pts = lo + (hi - lo) * np.random.default_rng(12345).random((samples, 3))
    return float(np.prod(hi - lo) * _contains(region, pts).mean())


class _HashGrid:
    """Spheres binned into cubic cells of size ``h`` (>= largest contact distance
    r_query + r_stored), sorted by linear cell id with a dense cell-start table.

    Queries visit the 27 neighbouring cells one offset at a time (own cell, faces,
    edges, corners) and, for overlap tests, drop a query point as soon as it hits.
    The cell size is raised above ``h`` when needed to keep at most ``max_cells`` cells.
    """

    _OFFSETS = sorted(itertools.product((-1, 0, 1), repeat=3), key=lambda o: sum(map(abs, o)))

    def __init__(self, origin: np.ndarray, extent: np.ndarray, h: float, max_cells: int):
        h = max(h, float(np.prod(extent) / max_cells) ** (1.0 / 3.0), 1e-300)
        self.dims = np.maximum(np.ceil(extent / h).astype(np.int64), 1)
        while int(np.prod(self.dims + 2)) > max(max_cells, 27):
            h *= 1.1
            self.dims = np.maximum(np.ceil(extent / h).astype(np.int64), 1)
        self.origin, self.h = origin, h
        self.build(np.zeros((0, 3)), np.zeros(0))

    def _cell_ids(self, points: np.ndarray) -> np.ndarray:
        """Linear ids of the cells holding ``points`` in the grid padded by one empty
        layer of cells (points outside the grid go to its boundary cells)."""
        c = np.floor((points - self.origin) / self.h).astype(np.int64)
        c = np.clip(c, 0, self.dims - 1) + 1
        return (c[:, 0] * self._padded[1] + c[:, 1]) * self._padded[2] + c[:, 2]

    def build(self, pos: np.ndarray, rad: np.ndarray) -> None:
        """Store spheres pos (k, 3), rad (k,); ``order`` maps sorted -> given index."""
        self._padded = self.dims + 2
        self._deltas = [(o[0] * self._padded[1] + o[1]) * self._padded[2] + o[2] for o in self._OFFSETS]
        ids = self._cell_ids(pos)
        self.order = np.argsort(ids, kind="stable")
        self.pos, self.rad = pos[self.order], rad[self.order]
        counts = np.bincount(ids, minlength=int(np.prod(self._padded)))
        self.cell_start = np.concatenate(([0], np.cumsum(counts)))
        self.max_per_cell = int(counts.max()) if counts.size else 0

    def _scan(self, points: np.ndarray, radius: float, first_hit_only: bool):
        m = len(points)
        hit = np.zeros(m, dtype=bool)
        pairs_q, pairs_p = [], []
        if m == 0 or len(self.pos) == 0:
            return hit, pairs_q, pairs_p
        own = self._cell_ids(points)
        alive = np.arange(m)
        for delta in self._deltas:
            cid = own[alive] + delta
            start = self.cell_start[cid]
            count = self.cell_start[cid + 1] - start
            occupied = count > 0
            sel, start, count = alive[occupied], start[occupied], count[occupied]
            for k in range(self.max_per_cell):
                if k:
                    more = count > k
                    sel, start, count = sel[more], start[more], count[more]
                if sel.size == 0:
                    break
                p = start + k
                d = points[sel] - self.pos[p]
                ov = np.einsum("ij,ij->i", d, d) < (radius + self.rad[p]) ** 2
                hit[sel[ov]] = True
                if not first_hit_only:
                    pairs_q.append(sel[ov])
                    pairs_p.append(p[ov])
            if first_hit_only:
                alive = alive[~hit[alive]]
                if alive.size == 0:
                    break
        return hit, pairs_q, pairs_p

    def overlap_pairs(self, points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Pairs (query index, stored sorted index) with |x_q - x_p| < radius + r_p."""
        _, q, p = self._scan(points, radius, first_hit_only=False)
        if not q:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(q), np.concatenate(p)

    def overlaps(self, points: np.ndarray, radius: float) -> np.ndarray:
        """bool (m,): does a sphere of ``radius`` at each point overlap a stored sphere."""
        return self._scan(points, radius, first_hit_only=True)[0]


def _first_without_earlier_conflict(points: np.ndarray, radius: float) -> np.ndarray:
    """bool (m,): candidate i does not overlap any candidate j < i (all of ``radius``).

    Keeping these is a valid sequential acceptance: no two kept candidates overlap."""
    if len(points) < 2:
        return np.ones(len(points), dtype=bool)
    lo = points.min(axis=0)
    grid = _HashGrid(lo, points.max(axis=0) - lo + 2.0 * radius, 2.0 * radius,
                     max_cells=8 * len(points))
    grid.build(points, np.full(len(points), radius))
    q, p = grid.overlap_pairs(points, radius)
    earlier = grid.order[p] < q
    keep = np.ones(len(points), dtype=bool)
    keep[q[earlier]] = False
    return keep


def _check_existing(existing_positions, existing_radii) -> tuple[np.ndarray, np.ndarray]:
    if existing_positions is None:
        if existing_radii is not None:
            raise ValueError("existing_radii given without existing_positions")
        return np.zeros((0, 3)), np.zeros(0)
    pos = np.asarray(existing_positions, dtype=float).reshape(-1, 3)
    rad = np.asarray(existing_radii, dtype=float).reshape(-1)
    if rad.shape[0] != pos.shape[0]:
        raise ValueError(
            f"existing_radii must have shape ({pos.shape[0]},) like existing_positions; got {rad.shape}")
    return pos, rad


def _pack_sorted(region: Any, radii: np.ndarray, rng: np.random.Generator,
                 obstacles_pos: np.ndarray, obstacles_rad: np.ndarray,
                 max_attempts: int, wall_gap: float) -> np.ndarray:
    """Random sequential addition of spheres with radii sorted largest first.

    Returns the centres (k, 3) of the first k <= n spheres that could be placed.
    Each vectorised batch draws candidate centres uniformly in the bounds shrunk by the
    radius, keeps those inside the region, free of placed spheres and free of earlier
    candidates of the batch, and gives them to the next spheres in order; all spheres of
    a batch are tested with the batch's largest radius (within 2 %), so the result never
    overlaps.  Stops when the measured insertion probability falls below 1/max_attempts.
    """
    n = len(radii)
    lo, hi = _bounds(region)
    extent = hi - lo
    r_all_max = max(float(radii[0]) if n else 0.0,
                    float(obstacles_rad.max()) if len(obstacles_rad) else 0.0)
    grid = _HashGrid(lo, extent, 2.0 * r_all_max,
                     max_cells=min(1 << 21, 8 * (n + len(obstacles_rad)) + 4096))
    near = np.all((obstacles_pos > lo - 2 * r_all_max) & (obstacles_pos < hi + 2 * r_all_max), axis=1)
    obstacles_pos, obstacles_rad = obstacles_pos[near], obstacles_rad[near]
    grid.build(obstacles_pos, obstacles_rad)
    placed = np.empty((n, 3))
    n_placed = 0
    p_accept = 1.0
    misses = 0
    target_batch = int(np.clip(n // 16, 16, 2048))
    while n_placed < n:
        r = float(radii[n_placed])
        r_wall = r + wall_gap
        span = extent - 2.0 * r_wall
        if np.any(span < 0.0):
            break
        same_size = int(np.searchsorted(-radii, -r * (1.0 - _BATCH_RADIUS_SPREAD), side="right"))
        batch = min(same_size - n_placed, target_batch)
        m = int(np.clip(math.ceil(1.3 * batch / p_accept), 64, _MAX_BATCH_CANDIDATES))
        cand = lo + r_wall + span * rng.random((m, 3))
        cand = cand[_contains(region, cand)]
        cand = cand[~grid.overlaps(cand, r)]
        cand = cand[sphere_inside(region, cand, r_wall)]
        if batch == 1 and n_placed + 1 == n:
            # the last sphere: the first candidate has no earlier conflict, and the count
            # of the others no longer matters (the loop ends), so the batch filter -- a
            # hash grid over all candidates -- is skipped (same result, far cheaper for
            # the one-particle groups of large case files)
            cand = cand[:1]
        else:
            cand = cand[_first_without_earlier_conflict(cand, r)]
        n_ok = len(cand)
        take = cand[:batch]
        placed[n_placed:n_placed + len(take)] = take
        n_placed += len(take)
        if n_ok == 0:
            misses += m
            p_accept = max(p_accept / 4.0, 1.0 / _MAX_BATCH_CANDIDATES)
            if misses >= max_attempts:
                break
            continue
        misses = 0
        if m / n_ok > max_attempts:
            break
        p_accept = n_ok / m
        if n_placed == n:
            break
        grid.build(np.concatenate((obstacles_pos, placed[:n_placed])),
                   np.concatenate((obstacles_rad, radii[:n_placed])))
    return placed[:n_placed]


def random_pack(region: Any, diameters: np.ndarray, rng: Any = None, max_attempts: int = 10_000,
                wall_gap: float = 0.0, existing_positions: np.ndarray | None = None,
                existing_radii: np.ndarray | None = None) -> np.ndarray:
    """Random sequential placement of non-overlapping spheres inside ``region``.

    Parameters
    ----------
    region : object with ``contains`` and ``bounds`` (module docstring).
    diameters : (n,) [m], > 0.  Placed largest first.
    rng : numpy Generator, int seed or None.  A fixed seed gives a reproducible result.
    max_attempts : give up when the measured probability that a random candidate centre
        is accepted falls below 1/max_attempts (>= 1).
    wall_gap : extra clearance [m] between each sphere surface and the region boundary.
    existing_positions, existing_radii : (k, 3), (k,) [m] spheres to avoid (optional).

    Returns
    -------
    positions : (n, 3) [m], in the order of ``diameters``.

    Raises
    ------
    InsertionError
        when fewer than n spheres fit; carries the achieved and requested counts and the
        requested solid fraction.  Random sequential addition of equal spheres jams at a
        solid fraction of about 0.38; expect slow filling above ~0.3.
    """
    d = np.asarray(diameters, dtype=float).reshape(-1)
    if d.size and not (np.all(np.isfinite(d)) and np.all(d > 0.0)):
        bad = d[~(np.isfinite(d) & (d > 0.0))][0]
        raise ValueError(f"diameters must be finite and > 0 m; got {bad!r}")
    if isinstance(max_attempts, bool) or not isinstance(max_attempts, (int, np.integer)) or max_attempts < 1:
        raise ValueError(f"max_attempts must be an integer >= 1; got {max_attempts!r}")
    wall_gap = float(wall_gap)
    if not (math.isfinite(wall_gap) and wall_gap >= 0.0):
        raise ValueError(f"wall_gap must be finite and >= 0 m; got {wall_gap!r}")
    rng = as_generator(rng)
    obst_pos, obst_rad = _check_existing(existing_positions, existing_radii)
    n = d.size
    if n == 0:
        return np.zeros((0, 3))
    order = np.argsort(-d, kind="stable")
    radii = 0.5 * d[order]
    volume = region_volume(region)
    phi = float(np.sum(math.pi / 6.0 * d ** 3)) / volume if volume > 0 else math.inf
    if phi > _MAX_SOLID_FRACTION:
        raise InsertionError(
            f"cannot pack {n} spheres in the region: their solid fraction would be {phi:.3f}, "
            f"above the densest packing {_MAX_SOLID_FRACTION:.3f}", 0, n, phi)
    got = _pack_sorted(region, radii, rng, obst_pos, obst_rad, int(max_attempts), wall_gap)
    if len(got) < n:
        raise InsertionError(
            f"random_pack placed {len(got)} of {n} requested spheres (requested solid fraction "
            f"{phi:.3f} of region volume {volume:.4g} m^3; random sequential addition jams near 0.38): "
            f"enlarge the region, insert fewer particles, raise max_attempts (now {max_attempts}) "
            f"or use lattice_fill", len(got), n, phi)
    positions = np.empty((n, 3))
    positions[order] = got
    return positions


_LATTICES = ("sc", "hcp")


def _lattice_points(lo: np.ndarray, hi: np.ndarray, a: float, lattice: str) -> np.ndarray:
    """Lattice sites in the box [lo, hi], first site at lo, nearest-neighbour distance a,
    sorted bottom (z) first."""
    ext = hi - lo
    tol = 1e-9 * a
    if lattice == "sc":
        axes = [np.arange(int(math.floor((e + tol) / a)) + 1) * a for e in ext]
        x, y, z = np.meshgrid(*axes, indexing="ij")
        pts = np.stack((x.ravel(), y.ravel(), z.ravel()), axis=1)
    else:
        # hexagonal close packing, ABAB along z: rows a*sqrt(3)/2 apart, odd rows shifted
        # by a/2; layer B shifted by (a/2, a sqrt(3)/6); layers a sqrt(2/3) apart
        dy, dz = a * math.sqrt(3.0) / 2.0, a * math.sqrt(2.0 / 3.0)
        layers = []
        for k in range(int(math.floor((ext[2] + tol) / dz)) + 1):
            sx, sy = (0.0, 0.0) if k % 2 == 0 else (0.5 * a, a * math.sqrt(3.0) / 6.0)
            for j in range(int(math.floor((ext[1] - sy + tol) / dy)) + 1):
                x0 = math.fmod(sx + (0.5 * a if j % 2 else 0.0), a)
                if x0 > a - tol:
                    x0 = 0.0
                xs = x0 + a * np.arange(int(math.floor((ext[0] - x0 + tol) / a)) + 1)
                row = np.empty((xs.size, 3))
                row[:, 0], row[:, 1], row[:, 2] = xs, sy + j * dy, k * dz
                layers.append(row)
        pts = np.concatenate(layers) if layers else np.zeros((0, 3))
    pts = pts + lo
    order = np.lexsort((pts[:, 0], pts[:, 1], pts[:, 2]))
    return pts[order]


def lattice_fill(region: Any, diameter: float, spacing_factor: float = 1.0, jitter: float = 0.0,
                 rng: Any = None, max_particles: int | None = None, lattice: str = "sc",
                 wall_gap: float = 0.0) -> np.ndarray:
    """Fill ``region`` with equal spheres on a lattice (dense initial beds).

    Parameters
    ----------
    diameter : sphere diameter d [m].
    spacing_factor : nearest-neighbour centre distance a = spacing_factor * d, >= 1.
    jitter : in [0, 1]; each centre moves by a uniform random offset of up to
        ``jitter (a - d) / (2 sqrt 3)`` per coordinate, so jittered spheres never overlap.
    lattice : ``'sc'`` (simple cubic, solid fraction pi/6 / spacing_factor^3) or ``'hcp'``
        (hexagonal close packed, ABAB along z, pi/(3 sqrt 2) / spacing_factor^3).
    max_particles : keep only the lowest (in z) ``max_particles`` sites.
    wall_gap : extra clearance [m] between sphere surfaces and the region boundary.

    The lattice starts at ``bounds()[0] + d/2 + wall_gap (+ jitter clearance)``; sites
    whose sphere (plus the jitter clearance) is inside the region are kept.

    Returns positions (k, 3) [m], sorted bottom layer first.
    """
    d = float(diameter)
    if not (math.isfinite(d) and d > 0.0):
        raise ValueError(f"diameter must be finite and > 0 m; got {diameter!r}")
    sf = float(spacing_factor)
    if not (math.isfinite(sf) and sf >= 1.0):
        raise ValueError(f"spacing_factor must be >= 1 (spheres would overlap below); got {spacing_factor!r}")
    jitter = float(jitter)
    if not (0.0 <= jitter <= 1.0):
        raise ValueError(f"jitter must be in [0, 1]; got {jitter!r}")
    if lattice not in _LATTICES:
        raise ValueError(f"unknown lattice {lattice!r}; valid lattices: {', '.join(_LATTICES)}")
    wall_gap = float(wall_gap)
    if not (math.isfinite(wall_gap) and wall_gap >= 0.0):
        raise ValueError(f"wall_gap must be finite and >= 0 m; got {wall_gap!r}")
    if max_particles is not None and (isinstance(max_particles, bool) or int(max_particles) != max_particles
                                      or max_particles < 0):
        raise ValueError(f"max_particles must be an integer >= 0 or None; got {max_particles!r}")
    a = sf * d
    half_jitter = jitter * (a - d) / (2.0 * math.sqrt(3.0))
    r_clear = 0.5 * d + wall_gap + half_jitter * math.sqrt(3.0)
    lo, hi = _bounds(region)
    if np.any(hi - lo < 2.0 * r_clear):
        return np.zeros((0, 3))
    pts = _lattice_points(lo + r_clear, hi - r_clear, a, lattice)
    if max_particles is None:
        pts = pts[sphere_inside(region, pts, r_clear)]
    else:
        pts = _first_inside(region, pts, r_clear, int(max_particles))
    if half_jitter > 0.0:
        pts = pts + as_generator(rng).uniform(-half_jitter, half_jitter, pts.shape)
    return pts


def _first_inside(region: Any, pts: np.ndarray, radius: float, k: int,
                  batch: int = 4096) -> np.ndarray:
    """The first ``k`` of ``pts`` (m, 3) [m] whose sphere of ``radius`` [m] lies inside
    ``region``, in their order: the same sites as testing every point and keeping the
    first ``k``, tested in batches (the first of ``max(4 k, batch)`` points, each next one
    twice as long) that stop once ``k`` are found (a few hundred particles in a seed-size
    vessel: a few thousand site tests, not millions)."""
    kept, found, start, batch = [], 0, 0, max(4 * k, batch)
    while start < len(pts) and found < k:
        chunk = pts[start:start + batch]
        chunk = chunk[sphere_inside(region, chunk, radius)]
        kept.append(chunk)
        found += len(chunk)
        start += batch
        batch *= 2
    return np.concatenate(kept)[:k] if kept else pts[:0]


class PourInserter:
    """Insert particles into ``region`` at a steady rate during ``[start, stop]`` [s].

    Give either ``rate`` [particles/s] or ``mass_rate`` [kg/s] with the solid
    ``density`` [kg/m^3]; a mass rate becomes the particle rate
    ``rate = mass_rate / (density pi/6 E[d^3])`` (the mass rate holds on average).

    Bookkeeping is exact in integers: the number due by time t is
    ``N(t) = floor(rate * (clip(t, start, stop) - start))`` and ``due(t_prev, t_now)``
    returns ``N(t_now) - N(t_prev)`` (+ the backlog), so the fractional remainder carries
    over between calls and any partition of a window gives the same total.  Particles
    that :meth:`generate` could not place (region full) go to ``backlog`` and are due
    again at the next call.

    New particles get the diameters from ``distribution`` (a SizeDistribution or a
    config dict for :func:`make_distribution`) and the velocity ``velocity`` (3,) [m/s].
    """

    def __init__(self, region: Any, distribution: SizeDistribution | dict, rate: float | None = None,
                 mass_rate: float | None = None, density: float | None = None,
                 velocity=(0.0, 0.0, 0.0), start: float = 0.0, stop: float = math.inf,
                 rng: Any = None, max_attempts: int = 2_000, wall_gap: float = 0.0):
        self.region = region
        self.distribution = make_distribution(distribution)
        if (rate is None) == (mass_rate is None):
            raise ValueError(f"give exactly one of rate [1/s] or mass_rate [kg/s]; got rate={rate!r}, "
                             f"mass_rate={mass_rate!r}")
        if rate is not None:
            rate = float(rate)
            if not (math.isfinite(rate) and rate >= 0.0):
                raise ValueError(f"rate must be finite and >= 0 particles/s; got {rate!r}")
        else:
            mass_rate = float(mass_rate)
            if not (math.isfinite(mass_rate) and mass_rate >= 0.0):
                raise ValueError(f"mass_rate must be finite and >= 0 kg/s; got {mass_rate!r}")
            if density is None:
                raise ValueError("mass_rate needs the particle density [kg/m^3]")
            rate = mass_rate / self.distribution.mean_mass(density)
        self.rate = rate
        self.mass_rate = mass_rate
        self.density = None if density is None else float(density)
        self.velocity = np.asarray(velocity, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.velocity)):
            raise ValueError(f"velocity must be finite (3,) m/s; got {velocity!r}")
        self.start, self.stop = float(start), float(stop)
        if not (math.isfinite(self.start) and self.stop >= self.start):
            raise ValueError(f"need finite start <= stop [s]; got start={start!r}, stop={stop!r}")
        self.rng = as_generator(rng)
        self.max_attempts = int(max_attempts)
        self.wall_gap = float(wall_gap)
        self.backlog = 0
        self.n_inserted = 0

    def scheduled(self, t: float) -> int:
        """Number of particles due by time ``t`` [s] from the start, excluding backlog."""
        tau = min(max(float(t), self.start), self.stop) - self.start
        x = self.rate * tau
        # a relative 1e-12 guard so that e.g. 1000/s * 0.001 s gives 1, not 0.999... -> 0
        return int(math.floor(x + 1e-12 * max(1.0, x)))

    def due(self, t_prev: float, t_now: float) -> int:
        """Particles to insert for the time step (t_prev, t_now] [s] (+ backlog, then cleared)."""
        if t_now < t_prev:
            raise ValueError(f"need t_now >= t_prev; got t_prev={t_prev!r}, t_now={t_now!r}")
        count = self.scheduled(t_now) - self.scheduled(t_prev) + self.backlog
        self.backlog = 0
        return count

    def generate(self, count: int, existing_positions: np.ndarray | None = None,
                 existing_radii: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample ``count`` diameters and place them in the region without overlapping each
        other or the existing particles (NumPy arrays (k, 3), (k,) [m]).

        Returns ``(positions (m, 3) [m], radii (m,) [m], velocities (m, 3) [m/s])`` with
        m <= count; the m < count shortfall is added to ``backlog`` (and logged).
        """
        count = int(count)
        if count < 0:
            raise ValueError(f"count must be >= 0; got {count}")
        obst_pos, obst_rad = _check_existing(existing_positions, existing_radii)
        if count == 0:
            return np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3))
        radii = np.sort(0.5 * self.distribution.sample(count, self.rng))[::-1].copy()
        pos = _pack_sorted(self.region, radii, self.rng, obst_pos, obst_rad,
                           self.max_attempts, self.wall_gap)
        placed = len(pos)
        if placed < count:
            self.backlog += count - placed
            log.warning("PourInserter placed %d of %d particles (insertion region full); "
                        "%d carried to the next step", placed, count, count - placed)
        self.n_inserted += placed
        radii = radii[:placed]
        velocities = np.broadcast_to(self.velocity, (placed, 3)).copy()
        return pos, radii, velocities


class OutletRemoval:
    """Remove particles whose centre enters ``region`` (an outlet); counts them."""

    def __init__(self, region: Any):
        self.region = region
        self.n_removed = 0

    def select(self, positions: np.ndarray) -> np.ndarray:
        """bool (n,): particles at ``positions`` (n, 3) [m] inside the outlet; adds their
        number to ``n_removed``."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 3)
        mask = _contains(self.region, positions)
        self.n_removed += int(mask.sum())
        return mask
