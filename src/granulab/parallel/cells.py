"""Gas cells over MPI ranks (issue 17, first piece): the slab layout of a
:class:`~granulab.cfd.StaggeredGrid`'s cells along one axis, the sub-grid of a slab,
scatter / gather of padded fields between the global layout and the slabs, and the
1-cell halo exchange of a padded slab field.

Layout.  Rank r owns the cells ``bounds[r] .. bounds[r+1] - 1`` along the cut axis (all
cells across it).  Its slab array is the global padded array's layers
``bounds[r] .. bounds[r+1] + 1`` along the axis, so its padding layers along the cut
axis sit where the global array has the neighbours' boundary cells (or the domain's
ghosts at the two ends) and the slab is an ordinary padded layout of the sub-grid
(cfd/grid.py): a face block's layer 0 along the axis is the slab's lower face, layer
n_r its upper one.  Scattering a global array is slicing those layers (the padding then
holds the neighbours' values, as after a halo exchange); gathering takes every rank's
owned layers ``1 .. n_r`` (and the domain's ghost layers from the first and last rank),
so a face on a cut belongs to the rank below it, where it is the +face of its last cell.

Halo exchange (width 1): each rank sends its first owned layer to the rank below and its
last one to the rank above (:class:`CellHalo`, two tagged Sendrecv on contiguous
copies: every rank sends up and receives from below, then sends down and receives from
above, so no ordering of the ranks can deadlock; the end ranks' missing neighbours are
MPI.PROC_NULL and their domain ghosts stay as they are).

Overlap: a slab widened by ``overlap`` cells on each cut side (:meth:`CellSlabs.extent`)
is a sub-grid whose interior includes the neighbours' first cells; a face kernel run on
it computes the slab's own faces as on the whole grid as long as their stencil stays
inside (the momentum predictor: 2 cells, tests/test_parallel_pressure.py); the
widened faces near its edges are wrong and not kept (:meth:`CellSlabs.gather`).

A periodic cut axis is refused for more than one rank (its wrap-around neighbours and
the duplicate face 0 of cfd/stencil.py are not handled yet).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cfd.errors import CFDInputError
from ..cfd.grid import AXES, StaggeredGrid

#: MPI tags of the two halo phases (parallel/domain.py uses 11 and 12)
TAG_UP = 21
TAG_DOWN = 22
#: fewest cells a slab may have along the cut axis
MIN_CELLS = 2


def even_bounds(n: int, n_ranks: int) -> tuple[int, ...]:
    """(n_ranks + 1,) cell bounds of near-equal slabs of ``n`` cells (sizes differ by at
    most one cell, the larger ones last: bounds[r] = floor(r n / n_ranks))."""
    return tuple((r * n) // n_ranks for r in range(n_ranks + 1))


def bounds_from_cuts(grid: StaggeredGrid, axis: int, cuts) -> tuple[int, ...]:
    """Cell bounds from slab cut positions ``cuts`` (n_ranks + 1,) [m] along ``axis``
    (the particle cuts of parallel/decomposition.py: ends -inf, +inf): each interior
    cut moved to the nearest cell edge (the domain's ends for the outer two)."""
    c = np.asarray(cuts, dtype=np.float64)
    n = grid.shape[axis]
    inner = np.rint((c[1:-1] - grid.origin[axis]) / grid.spacing[axis])
    inner = np.clip(np.nan_to_num(inner, posinf=n, neginf=0), 0, n).astype(np.int64)
    return (0, *(int(v) for v in inner), n)


@dataclass(frozen=True)
class CellSlabs:
    """Slabs of ``grid``'s cells along ``axis`` (0, 1, 2): rank r owns the cells
    ``bounds[r] .. bounds[r+1] - 1`` along it (module docstring).  Each slab has at
    least :data:`MIN_CELLS` cells; a periodic cut axis needs a single slab."""

    grid: StaggeredGrid
    axis: int
    bounds: tuple[int, ...]

    def __post_init__(self):
        axis = int(self.axis)
        if axis not in (0, 1, 2):
            raise CFDInputError("parallel.axis", self.axis, "x, y, z (0, 1, 2)")
        n = self.grid.shape[axis]
        b = tuple(int(v) for v in self.bounds)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "bounds", b)
        key = f"gas.cells.{AXES[axis]}"
        if len(b) < 2 or b[0] != 0 or b[-1] != n:
            raise CFDInputError("slab bounds", b, f"0 = bounds[0] < ... < bounds[-1] = {n} "
                                f"(the cells along {AXES[axis]})")
        counts = np.diff(b)
        if np.any(counts < MIN_CELLS):
            raise CFDInputError(key, n, f">= {MIN_CELLS} cells per rank along the cut axis",
                                f"{len(counts)} slabs of {counts.tolist()} cells")
        if self.grid.periodic[axis] and len(counts) > 1:
            raise CFDInputError("parallel.axis", AXES[axis], "a non-periodic gas axis when "
                                "the gas cells are split (a periodic cut axis is not "
                                "supported yet)")

    # -- construction ---------------------------------------------------------------
    @classmethod
    def even(cls, grid: StaggeredGrid, axis: int, n_ranks: int) -> "CellSlabs":
        """Near-equal slabs (:func:`even_bounds`) for ``n_ranks`` ranks."""
        if n_ranks < 1:
            raise CFDInputError("ranks", n_ranks, ">= 1")
        return cls(grid, axis, even_bounds(grid.shape[int(axis)], int(n_ranks)))

    @classmethod
    def from_counts(cls, grid: StaggeredGrid, axis: int, counts) -> "CellSlabs":
        """Slabs of ``counts`` (n_ranks,) cells each, in rank order."""
        return cls(grid, axis, (0, *np.cumsum(np.asarray(counts, dtype=np.int64)).tolist()))

    @classmethod
    def from_cuts(cls, grid: StaggeredGrid, axis: int, cuts) -> "CellSlabs":
        """Slabs at the cell edges nearest to the cut positions ``cuts`` [m]
        (:func:`bounds_from_cuts`)."""
        return cls(grid, axis, bounds_from_cuts(grid, int(axis), cuts))

    # -- sizes ---------------------------------------------------------------------
    @property
    def n_ranks(self) -> int:
        return len(self.bounds) - 1

    def count(self, r: int) -> int:
        """Cells of slab ``r`` along the cut axis."""
        return self.bounds[r + 1] - self.bounds[r]

    def extent(self, r: int, overlap: int = 0) -> tuple[int, int]:
        """(first cell, end) along the cut axis of slab ``r`` widened by ``overlap`` cells
        on each cut side (not past the domain's ends)."""
        n = self.grid.shape[self.axis]
        return max(0, self.bounds[r] - overlap), min(n, self.bounds[r + 1] + overlap)

    def subgrid(self, r: int, overlap: int = 0) -> StaggeredGrid:
        """The grid of slab ``r`` (widened by ``overlap`` cells, :meth:`extent`): its lower
        corner, its shape, the same spacing; the cut axis is not periodic (unless there
        is one slab)."""
        g, a = self.grid, self.axis
        lo, hi = self.extent(r, overlap)
        shape, origin, periodic = list(g.shape), list(g.origin), list(g.periodic)
        shape[a] = hi - lo
        origin[a] = g.origin[a] + lo * g.spacing[a]
        if self.n_ranks > 1:
            periodic[a] = False
        return StaggeredGrid(tuple(shape), g.spacing, tuple(origin), tuple(periodic))

    # -- layers ----------------------------------------------------------------------
    def _layers(self, a, lo: int, hi: int, shape):
        """View of the padded layers lo .. hi - 1 along the cut axis of ``a`` (blocks of
        padded arrays of ``shape``, flat: (k N,) -> (k, ..layers.., ., .))."""
        v = a.reshape((-1, *shape))
        sl = [slice(None)] * 4
        sl[1 + self.axis] = slice(lo, hi)
        return v[tuple(sl)]

    def owned(self, a, r: int, overlap: int = 0):
        """View of slab ``r``'s owned layers (1 .. n_r without overlap) of a slab array
        ``a`` (blocks of padded slab arrays: (k, ..n_r.., ., .)), e.g. for its share of a
        dot product."""
        o = self.bounds[r] - self.extent(r, overlap)[0]
        return self._layers(a, o + 1, o + self.count(r) + 1, self.subgrid(r, overlap).padded_shape)

    def layer(self, a, r: int, index: int):
        """View of padded layer ``index`` (0 .. n_r + 1) along the cut axis of slab ``r``'s
        array ``a`` (blocks of padded slab arrays)."""
        return self._layers(a, index, index + 1, self.subgrid(r).padded_shape)

    # -- scatter / gather --------------------------------------------------------------
    def scatter(self, a, r: int, overlap: int = 0) -> np.ndarray:
        """Slab ``r``'s array (a contiguous copy; widened by ``overlap`` cells) of the
        global array ``a``: padded cell fields (N,), face fields (3 N,) or any blocks of
        padded arrays (k N,).  Its padding along the cut axis holds the neighbours'
        layers."""
        lo, hi = self.extent(r, overlap)
        return np.ascontiguousarray(self._layers(a, lo, hi + 2, self.grid.padded_shape)).ravel()

    def scatter_arguments(self, args: dict, r: int, overlap: int = 0) -> dict:
        """A kernel's keyword arguments for slab ``r`` (widened by ``overlap``): every
        host array made of whole padded blocks scattered (:meth:`scatter`), ``dims``
        (cfd/stencil.py ``face_context``) the slab grid's; the rest as they are."""
        N, out = self.grid.n_padded, {}
        for key, v in args.items():
            if isinstance(v, np.ndarray) and v.ndim == 1 and v.size >= N and v.size % N == 0:
                v = self.scatter(v, r, overlap)
            out[key] = v
        if "dims" in out:
            out["dims"] = self.subgrid(r, overlap).dims
        return out

    def gather(self, parts, overlap: int = 0) -> np.ndarray:
        """The global array of the slabs' arrays ``parts`` (rank order; widened by
        ``overlap``): every rank's owned layers, the domain's ghost layers from the first
        and the last slab."""
        pshape = self.grid.padded_shape
        k = np.asarray(parts[0]).size // self.subgrid(0, overlap).n_padded
        out = np.zeros(k * self.grid.n_padded, dtype=np.asarray(parts[0]).dtype)
        last = self.n_ranks - 1
        for r, part in enumerate(parts):
            lo, n = self.bounds[r], self.count(r)
            o = lo - self.extent(r, overlap)[0]
            first = 0 if r == 0 else 1
            end = n + 2 if r == last else n + 1
            src = self._layers(np.asarray(part), o + first, o + end,
                               self.subgrid(r, overlap).padded_shape)
            self._layers(out, lo + first, lo + end, pshape)[...] = src
        return out


class CellHalo:
    """The 1-cell halo exchange of rank ``rank``'s slab arrays (module docstring) over
    the mpi4py communicator ``comm`` (its ranks in slab order).  ``backend``: device
    arrays go through host copies (no CUDA-aware MPI assumed)."""

    def __init__(self, slabs: CellSlabs, rank: int, comm, backend):
        from mpi4py import MPI

        if comm.Get_size() != slabs.n_ranks:
            raise CFDInputError("slabs", slabs.n_ranks, f"one slab per rank ({comm.Get_size()})")
        self.slabs = slabs
        self.rank = int(rank)
        self.comm = comm
        self.backend = backend
        self.n = slabs.count(self.rank)
        self.below = self.rank - 1 if self.rank > 0 else MPI.PROC_NULL
        self.above = self.rank + 1 if self.rank < slabs.n_ranks - 1 else MPI.PROC_NULL
        self._null = MPI.PROC_NULL
        self._buffers: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _buffer(self, a) -> tuple[np.ndarray, np.ndarray]:
        """(send, receive) contiguous host buffers of one layer of ``a``'s blocks."""
        view = self.slabs.layer(a, self.rank, 0)
        key = view.size
        if key not in self._buffers:
            self._buffers[key] = (np.empty(view.shape), np.empty(view.shape))
        return self._buffers[key]

    def _phase(self, a, send_index: int, dest, recv_index: int, source, tag: int) -> None:
        s, rank = self.slabs, self.rank
        send, recv = self._buffer(a)
        if dest != self._null:
            send[...] = self.backend.to_host(s.layer(a, rank, send_index))
        self.comm.Sendrecv(send, dest=dest, sendtag=tag, recvbuf=recv, source=source,
                           recvtag=tag)
        if source != self._null:
            s.layer(a, rank, recv_index)[...] = self.backend.asarray(recv)

    def exchange(self, a) -> None:
        """Fill the cut-axis padding of slab array ``a`` (padded cell field (N,) or blocks
        of them, device or host) with the neighbours' boundary layers, in place."""
        n = self.n
        self._phase(a, n, self.above, 0, self.below, TAG_UP)
        self._phase(a, 1, self.below, n + 1, self.above, TAG_DOWN)
