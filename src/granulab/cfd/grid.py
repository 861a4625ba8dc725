"""Uniform Cartesian staggered (MAC) grid (DESIGN.md §3, CFD).

Storage layout (every solver array is a flat, C-ordered, 1-D device array):

* cell arrays have the *padded* shape ``(nx+2, ny+2, nz+2)``: interior cell (i, j, k)
  (0-based) sits at padded index (i+1, j+1, k+1); the outer layer holds ghost cells
  whose flag tells the boundary type (wall, inlet, outlet);
* face arrays hold three padded blocks, one per velocity component ``c``; entry
  ``(c, I, J, K)`` is the face on the **+c side** of padded cell (I, J, K).  So the
  domain faces normal to x are ``I = 0 .. nx`` (``I = 0``: the x- boundary face,
  ``I = nx``: the x+ boundary face).

Periodic directions wrap indices into ``1 .. n`` and never read ghosts.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .errors import CFDInputError, GridResolutionError

log = logging.getLogger(__name__)

AXES = "xyz"


def _triple(value, key: str, kind=float) -> tuple:
    try:
        vals = tuple(kind(v) for v in value)
    except TypeError:
        vals = (kind(value),) * 3
    if len(vals) != 3:
        raise CFDInputError(key, value, "three values (x, y, z)")
    return vals


@dataclass(frozen=True)
class StaggeredGrid:
    """Uniform MAC grid.

    Parameters
    ----------
    shape : (nx, ny, nz) number of cells, each >= 1
    spacing : (dx, dy, dz) cell size [m], each > 0 (a scalar means cubic cells)
    origin : lower corner of the domain [m]
    periodic : per axis, whether the two faces normal to it are periodic
    """

    shape: tuple[int, int, int]
    spacing: tuple[float, float, float]
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    periodic: tuple[bool, bool, bool] = (False, False, False)
    _dims: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        shape = _triple(self.shape, "grid.shape", int)
        spacing = _triple(self.spacing, "grid.spacing", float)
        origin = _triple(self.origin, "grid.origin", float)
        periodic = _triple(self.periodic, "grid.periodic", bool)
        for a, n in zip(AXES, shape):
            if n < 1 or n > 4096:
                raise CFDInputError(f"grid.shape.{a}", n, "1 .. 4096 cells")
        for a, h in zip(AXES, spacing):
            if not (np.isfinite(h) and 0.0 < h < 1e3):
                raise CFDInputError(f"grid.spacing.{a}", h, "0 < spacing < 1000 m")
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "spacing", spacing)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "periodic", periodic)
        object.__setattr__(self, "_dims", np.array(
            [*shape, *(int(p) for p in periodic)], dtype=np.int64))

    # -- construction helpers -------------------------------------------------
    @classmethod
    def from_bounds(cls, lower: Sequence[float], upper: Sequence[float],
                    shape: Sequence[int], periodic=(False, False, False)) -> "StaggeredGrid":
        """Grid spanning the box ``lower .. upper`` [m] with ``shape`` cells."""
        lo = np.asarray(lower, float)
        hi = np.asarray(upper, float)
        n = np.asarray(_triple(shape, "grid.shape", int))
        if np.any(hi <= lo):
            raise CFDInputError("grid.upper", tuple(hi), f"every component > lower {tuple(lo)}")
        return cls(tuple(int(v) for v in n), tuple((hi - lo) / n), tuple(lo), periodic)

    # -- sizes ----------------------------------------------------------------
    @property
    def padded_shape(self) -> tuple[int, int, int]:
        return tuple(n + 2 for n in self.shape)

    @property
    def n_padded(self) -> int:
        """Length of a padded cell array."""
        nx, ny, nz = self.padded_shape
        return nx * ny * nz

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def n_face_threads(self) -> int:
        """Size of the face index space (see ``stencil.decode_face``)."""
        nx, ny, nz = self.shape
        return (nx + 1) * ny * nz + nx * (ny + 1) * nz + nx * ny * (nz + 1)

    @property
    def cell_volume(self) -> float:
        dx, dy, dz = self.spacing
        return dx * dy * dz

    @property
    def upper(self) -> tuple[float, float, float]:
        return tuple(o + n * h for o, n, h in zip(self.origin, self.shape, self.spacing))

    def face_area(self, axis: int) -> float:
        """Area of a face normal to ``axis`` [m²]."""
        h = self.spacing
        return h[(axis + 1) % 3] * h[(axis + 2) % 3]

    @property
    def dims(self) -> np.ndarray:
        """int64 [nx, ny, nz, periodic_x, periodic_y, periodic_z] (host array)."""
        return self._dims.copy()

    @property
    def spacing_array(self) -> np.ndarray:
        return np.array(self.spacing, dtype=np.float64)

    # -- coordinates ------------------------------------------------------------
    def edges(self, axis: int) -> np.ndarray:
        """Cell-edge coordinates along ``axis`` (n+1 values) [m]."""
        return self.origin[axis] + self.spacing[axis] * np.arange(self.shape[axis] + 1)

    def centres(self, axis: int) -> np.ndarray:
        """Cell-centre coordinates along ``axis`` (n values) [m]."""
        return self.origin[axis] + self.spacing[axis] * (np.arange(self.shape[axis]) + 0.5)

    def cell_centres(self) -> np.ndarray:
        """(nx, ny, nz, 3) cell-centre coordinates [m]."""
        x, y, z = (self.centres(a) for a in range(3))
        return np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1)

    def face_centres(self, c: int) -> np.ndarray:
        """(n_c+1, ., ., 3) centres of the faces normal to axis ``c`` (order of
        :meth:`face_values`) [m]."""
        axes = [self.centres(a) for a in range(3)]
        axes[c] = self.edges(c)
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def locate(self, point: Sequence[float], key: str = "position") -> tuple[int, int, int]:
        """0-based interior index of the cell containing ``point``; error if outside."""
        p = np.asarray(point, float)
        lo, hi = np.asarray(self.origin), np.asarray(self.upper)
        if p.shape != (3,) or np.any(p < lo) or np.any(p > hi):
            raise CFDInputError(key, tuple(np.atleast_1d(p)),
                                f"a point inside the domain {tuple(lo)} .. {tuple(hi)} m")
        idx = np.floor((p - lo) / np.asarray(self.spacing)).astype(int)
        idx = np.minimum(idx, np.asarray(self.shape) - 1)
        return tuple(int(v) for v in idx)

    # -- index helpers (host side) ---------------------------------------------
    def padded_index(self, i, j, k):
        """Flat padded index of 0-based interior cell (i, j, k) (arrays allowed)."""
        _, py, pz = self.padded_shape
        return ((np.asarray(i) + 1) * py + (np.asarray(j) + 1)) * pz + (np.asarray(k) + 1)

    def interior(self, a):
        """(nx, ny, nz) view of the interior of a padded cell array."""
        return a.reshape(self.padded_shape)[1:-1, 1:-1, 1:-1]

    def padded(self, a):
        """(nx+2, ny+2, nz+2) view of a padded cell array."""
        return a.reshape(self.padded_shape)

    def face_block(self, a, c: int):
        """(nx+2, ny+2, nz+2) view of component ``c`` of a face array."""
        n = self.n_padded
        return a[c * n:(c + 1) * n].reshape(self.padded_shape)

    def face_values(self, a, c: int):
        """The (n_c+1, ...) block of real faces of component ``c`` (interior transverse)."""
        b = self.face_block(a, c)
        sl = [slice(1, -1)] * 3
        sl[c] = slice(0, self.shape[c] + 1)
        return b[tuple(sl)]


def cell_centred_velocity(grid: StaggeredGrid, vel, xp=np):
    """(nx, ny, nz, 3) cell-centred velocity [m/s]: the mean of the two face values of
    each component of the face array ``vel`` (NumPy or CuPy, per ``xp``)."""
    out = xp.empty(grid.shape + (3,))
    for c in range(3):
        b = grid.face_block(vel, c)
        lo = [slice(1, -1)] * 3
        hi = [slice(1, -1)] * 3
        lo[c] = slice(0, grid.shape[c])
        hi[c] = slice(1, grid.shape[c] + 1)
        out[..., c] = 0.5 * (b[tuple(lo)] + b[tuple(hi)])
    return out


def fluid_fraction_from(grid: StaggeredGrid,
                        geometry: np.ndarray | Callable[[np.ndarray], np.ndarray] | None,
                        samples: int = 4) -> np.ndarray:
    """Per-cell open-volume fraction (nx, ny, nz) in [0, 1] from an array or a callable.

    ``geometry`` is either that array (``granulab.geometry.voxelize.fluid_fraction``
    output) or ``contains(points (n, 3)) -> bool (n,)`` telling which points are gas.
    A callable is voxelised by ``granulab.geometry.voxelize.fluid_fraction`` when that
    module exists, else by ``samples``³ sample points per cell.
    """
    if geometry is None:
        return np.ones(grid.shape)
    if callable(geometry):
        edges = [grid.edges(a) for a in range(3)]
        try:
            from granulab.geometry.voxelize import fluid_fraction  # type: ignore
        except ImportError:
            fluid_fraction = None
        if fluid_fraction is not None:
            frac = np.asarray(fluid_fraction(geometry, *edges), dtype=float)
        else:
            frac = sampled_fluid_fraction(grid, geometry, samples)
    else:
        frac = np.asarray(geometry, dtype=float)
    if frac.shape != grid.shape:
        raise CFDInputError("geometry.fluid_fraction.shape", frac.shape,
                            f"the grid shape {grid.shape}")
    if not np.all(np.isfinite(frac)) or frac.min() < 0.0 or frac.max() > 1.0:
        raise CFDInputError("geometry.fluid_fraction", (float(np.nanmin(frac)),
                            float(np.nanmax(frac))), "values in [0, 1]")
    return frac


def sampled_fluid_fraction(grid: StaggeredGrid, contains, samples: int = 4) -> np.ndarray:
    """Fraction of ``samples``³ regularly placed points per cell for which contains() holds."""
    offs = (np.arange(samples) + 0.5) / samples
    frac = np.zeros(grid.shape)
    x0 = grid.edges(0)[:-1]
    y0 = grid.edges(1)[:-1]
    z0 = grid.edges(2)[:-1]
    dx, dy, dz = grid.spacing
    X, Y, Z = np.meshgrid(x0, y0, z0, indexing="ij")
    for a in offs:
        for b in offs:
            for c in offs:
                pts = np.stack([(X + a * dx).ravel(), (Y + b * dy).ravel(),
                                (Z + c * dz).ravel()], axis=1)
                frac += np.asarray(contains(pts), dtype=float).reshape(grid.shape)
    return frac / samples**3


def check_geometry_resolution(grid: StaggeredGrid, frac: np.ndarray,
                              min_open_cells: int = 8) -> None:
    """Refuse a grid on which the gas region has fewer than ``min_open_cells`` open cells."""
    n_open = int(np.count_nonzero(frac > 0.99))
    if n_open < min_open_cells:
        raise GridResolutionError(
            "grid.spacing", grid.spacing,
            f"fine enough that the gas region holds >= {min_open_cells} fully open cells",
            f"it holds {n_open}; the grid is too coarse for the geometry")
