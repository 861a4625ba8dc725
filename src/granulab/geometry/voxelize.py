"""Open-volume (gas) fraction of CFD cells from the geometry (CFD cell masks).

:func:`fluid_fraction` evaluates ``contains`` at the grid corners; a cell whose 8
corners agree is taken as fully open (1) or fully solid (0), and each cut cell (corners
disagree) is refined with ``samples_per_axis``³ low-discrepancy sample points
(:func:`sub_cell_points`).  A 24-cell-wide cylinder, cone or frustum with 8³ samples is
within ~2e-4 of its analytic volume (tests/test_geometry_voxelize.py).  Features thinner than a
cell that touch no corner are missed unless ``refine_neighbours`` or ``refine_all``.

:class:`Vessel` combines regions into the gas volume of an apparatus: the intersection
(or union) of its fluid regions, minus its solid regions.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .regions import Region, combine_tests
from .validation import GeometryError

COMBINE = ("intersection", "union")


def _contains_fn(geometry) -> Callable[[np.ndarray], np.ndarray]:
    if hasattr(geometry, "contains"):
        return geometry.contains
    if callable(geometry):
        return geometry
    raise GeometryError(f"fluid_fraction: geometry must be a region or contains(points) callable, "
                        f"got {type(geometry).__name__}")


def _edges(e, name: str) -> np.ndarray:
    a = np.asarray(e, dtype=np.float64).reshape(-1)
    if a.size < 2 or not np.all(np.isfinite(a)) or not np.all(np.diff(a) > 0):
        raise GeometryError(f"fluid_fraction: {name} must be >= 2 finite, strictly increasing "
                            f"cell edges [m], got {a.size} values")
    return a


def sub_cell_points(n: int) -> np.ndarray:
    """``n`` low-discrepancy points (n, 3) in the unit cube: the R3 Kronecker sequence
    x_k = frac(1/2 + k (1/g, 1/g^2, 1/g^3)), g^4 = g + 1 (Roberts 2018).

    Unlike a regular s x s x s lattice, every 1-D projection has n distinct values, so a
    cut by a grid-aligned plane (a distributor plate, a column cap) is resolved to ~1/n of
    the cell instead of 1/(2s), and the per-cell errors do not line up along the plane.
    """
    g = 1.2207440846057596
    alpha = np.array([1.0 / g, 1.0 / g ** 2, 1.0 / g ** 3])
    return (0.5 + np.arange(1, n + 1)[:, None] * alpha[None, :]) % 1.0


def fluid_fraction(contains_fn, x_edges, y_edges, z_edges, samples_per_axis: int = 8, *,
                   refine_neighbours: bool = False, refine_all: bool = False,
                   chunk_points: int = 2_000_000) -> np.ndarray:
    """Per-cell open-volume fraction (nx, ny, nz) in [0, 1].

    ``contains_fn``: ``contains(points (n, 3)) -> bool (n,)`` (True = gas) or a region;
    ``x_edges`` (nx+1,), ``y_edges`` (ny+1,), ``z_edges`` (nz+1,) [m] strictly increasing
    (non-uniform allowed); ``samples_per_axis`` in [1, 64] sub-cell points per axis in
    cut cells; ``refine_neighbours`` also refines the 26 neighbours of every cut cell,
    ``refine_all`` every cell.
    """
    contains = _contains_fn(contains_fn)
    ex, ey, ez = _edges(x_edges, "x_edges"), _edges(y_edges, "y_edges"), _edges(z_edges, "z_edges")
    s = int(samples_per_axis)
    if not 1 <= s <= 64:
        raise GeometryError(f"fluid_fraction: samples_per_axis = {samples_per_axis!r} outside [1, 64]")
    nx, ny, nz = ex.size - 1, ey.size - 1, ez.size - 1
    X, Y, Z = np.meshgrid(ex, ey, ez, indexing="ij")
    corner = np.asarray(contains(np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)), dtype=bool)
    corner = corner.reshape(nx + 1, ny + 1, nz + 1)
    n_in = np.zeros((nx, ny, nz), dtype=np.int8)
    for di in (0, 1):
        for dj in (0, 1):
            for dk in (0, 1):
                n_in += corner[di:di + nx, dj:dj + ny, dk:dk + nz]
    frac = (n_in == 8).astype(np.float64)
    cut = (n_in > 0) & (n_in < 8)
    if refine_all:
        cut[:] = True
    elif refine_neighbours and cut.any():
        pad = np.pad(cut, 1)
        grown = np.zeros_like(cut)
        for di in range(3):
            for dj in range(3):
                for dk in range(3):
                    grown |= pad[di:di + nx, dj:dj + ny, dk:dk + nz]
        cut = grown
    cells = np.argwhere(cut)
    if cells.size == 0:
        return frac
    per_cell = s ** 3
    ox, oy, oz = sub_cell_points(per_cell).T
    step = max(1, chunk_points // per_cell)
    for start in range(0, cells.shape[0], step):
        c = cells[start:start + step]
        i, j, k = c[:, 0], c[:, 1], c[:, 2]
        px = ex[i, None] + (ex[i + 1] - ex[i])[:, None] * ox[None, :]
        py = ey[j, None] + (ey[j + 1] - ey[j])[:, None] * oy[None, :]
        pz = ez[k, None] + (ez[k + 1] - ez[k])[:, None] * oz[None, :]
        pts = np.stack([px.ravel(), py.ravel(), pz.ravel()], axis=1)
        inside = np.asarray(contains(pts), dtype=bool).reshape(c.shape[0], per_cell)
        frac[i, j, k] = inside.mean(axis=1)
    return frac


class Vessel(Region):
    """Gas volume of an apparatus: ``combine`` ('intersection' | 'union') of the ``fluid``
    regions, minus every region in ``solids`` (inserts, nozzle bodies).

    Example: ``Vessel([CylinderRegion(o, z, R, 0, H), HalfSpaceRegion(plate, z)])``
    = inside the column and above the distributor plate.
    """

    def __init__(self, fluid: Region | Sequence[Region], combine: str = "intersection",
                 solids: Sequence[Region] = (), name: str = "vessel"):
        self.fluid = [fluid] if hasattr(fluid, "contains") else list(fluid)
        if not self.fluid:
            raise GeometryError("Vessel.fluid needs at least one region")
        if combine not in COMBINE:
            raise GeometryError(f"Vessel.combine = {combine!r}; allowed: {', '.join(COMBINE)}")
        self.combine = combine
        self.solids = list(solids)
        self.name = name

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        inside = np.asarray(self.fluid[0].contains(p), dtype=bool).copy()
        for r in self.fluid[1:]:
            combine_tests(p, inside, r, "and" if self.combine == "intersection" else "or")
        for r in self.solids:
            combine_tests(p, inside, r, "and not")
        return inside

    def bounds(self):
        b = [r.bounds() for r in self.fluid]
        if self.combine == "intersection":
            return np.max([x[0] for x in b], axis=0), np.min([x[1] for x in b], axis=0)
        return np.min([x[0] for x in b], axis=0), np.max([x[1] for x in b], axis=0)

    def fluid_fraction(self, x_edges, y_edges, z_edges, samples_per_axis: int = 8, **kw) -> np.ndarray:
        """:func:`fluid_fraction` of this vessel on the given cell edges."""
        return fluid_fraction(self.contains, x_edges, y_edges, z_edges, samples_per_axis, **kw)
