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

Halo exchange (:class:`CellHalo`, a width of ``overlap`` cells plus the padding layer;
``overlap`` 0 is the 1-cell halo of the pressure solve): every layer of a slab array
that the gather does not take from it (:meth:`CellSlabs.kept_range`) is copied from the
rank whose array the gather takes it from, its owner (one message per pair of ranks
whose ranges meet, the layers of all the arrays of one call packed into it; posted as
non-blocking sends and receives, so no ordering of the ranks can deadlock; a slab widened
past its neighbour reaches the rank after it).  The domain's ghost layers belong to the
first and the last rank and stay as they are there.  Its reverse, :meth:`CellHalo.fold`,
adds every rank's non-owned interior layers into their owners' (the particles' deposits
into the overlap cells), then refreshes.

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

#: MPI tags of the halo refresh and of the fold (parallel/domain.py uses 11 and 12)
TAG_HALO = 21
TAG_FOLD = 22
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

    def kept_range(self, r: int, overlap: int = 0) -> tuple[int, int]:
        """[first, end) of the padded layers along the cut axis of slab ``r``'s array
        (widened by ``overlap``) that :meth:`gather` takes: its owned layers and, on the
        first / last slab, the domain's ghost layer.  Over the slabs they cover every
        layer of the global array once."""
        o = self.bounds[r] - self.extent(r, overlap)[0]
        first = 0 if r == 0 else 1
        end = self.count(r) + 2 if r == self.n_ranks - 1 else self.count(r) + 1
        return o + first, o + end

    def kept(self, a, r: int, overlap: int = 0):
        """View of the layers of slab array ``a`` that :meth:`gather` takes
        (:meth:`kept_range`; blocks of padded slab arrays: (k, ..layers.., ., .)): its
        share of a sum or a maximum over the whole padded array."""
        lo, hi = self.kept_range(r, overlap)
        return self._layers(a, lo, hi, self.subgrid(r, overlap).padded_shape)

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
        for r, part in enumerate(parts):
            first, end = self.kept_range(r, overlap)
            lo = self.extent(r, overlap)[0]
            src = self._layers(np.asarray(part), first, end, self.subgrid(r, overlap).padded_shape)
            self._layers(out, lo + first, lo + end, pshape)[...] = src
        return out


class CellHalo:
    """The halo exchange of rank ``rank``'s slab arrays widened by ``overlap`` cells
    (module docstring) over the mpi4py communicator ``comm`` (its ranks in slab order):
    :meth:`exchange` (refresh) and :meth:`fold`.  ``overlap`` 0: the 1-cell halo of the
    slab's padding.  ``backend``: device arrays go through host copies (no CUDA-aware MPI
    assumed)."""

    def __init__(self, slabs: CellSlabs, rank: int, comm, backend, overlap: int = 0):
        if comm.Get_size() != slabs.n_ranks:
            raise CFDInputError("slabs", slabs.n_ranks, f"one slab per rank ({comm.Get_size()})")
        self.slabs = slabs
        self.rank = int(rank)
        self.comm = comm
        self.backend = backend
        self.overlap = int(overlap)
        self.n = slabs.count(self.rank)
        self.shape = slabs.subgrid(self.rank, self.overlap).padded_shape
        n_global = slabs.grid.shape[slabs.axis]

        def held(r):   # global padded layers of slab r's array
            lo, hi = slabs.extent(r, self.overlap)
            return lo, hi + 2

        def kept(r):   # global padded layers the gather takes from slab r
            lo = slabs.extent(r, self.overlap)[0]
            a, b = slabs.kept_range(r, self.overlap)
            return lo + a, lo + b

        def meet(a, b, interior=False):
            lo, hi = max(a[0], b[0]), min(a[1], b[1])
            if interior:  # the domain's ghost layers are not folded
                lo, hi = max(lo, 1), min(hi, n_global + 1)
            return (lo, hi) if lo < hi else None

        mine = held(self.rank)[0]
        local = lambda g: None if g is None else (g[0] - mine, g[1] - mine)  # noqa: E731
        #: {peer: (first, end) local layers} this rank receives from / sends to the peer
        #: (the refresh), and the same restricted to the domain's interior (the fold)
        self.recv, self.send, self.fold_recv, self.fold_send = {}, {}, {}, {}
        for s in range(slabs.n_ranks):
            if s == self.rank:
                continue
            for table, a, b, interior in (
                    (self.recv, held(self.rank), kept(s), False),
                    (self.send, kept(self.rank), held(s), False),
                    (self.fold_send, held(self.rank), kept(s), True),
                    (self.fold_recv, kept(self.rank), held(s), True)):
                rng = local(meet(a, b, interior))
                if rng is not None:
                    table[s] = rng

    def _view(self, a, rng):
        return self.slabs._layers(a, rng[0], rng[1], self.shape)

    def _pack(self, arrays, rng) -> np.ndarray:
        parts = [np.asarray(self.backend.to_host(self._view(a, rng))).ravel() for a in arrays]
        return np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)

    def _size(self, arrays, rng) -> int:
        return sum(self._view(a, rng).size for a in arrays)

    def _unpack(self, arrays, rng, buf: np.ndarray, add: bool) -> None:
        off = 0
        for a in arrays:
            v = self._view(a, rng)
            vals = self.backend.asarray(buf[off:off + v.size].reshape(v.shape))
            off += v.size
            if add:
                v += vals
            else:
                v[...] = vals

    def _transfer(self, arrays, send: dict, recv: dict, tag: int, add: bool) -> None:
        from mpi4py import MPI

        bufs = {s: np.empty(self._size(arrays, rng)) for s, rng in recv.items()}
        reqs = [self.comm.Irecv(bufs[s], source=s, tag=tag) for s in sorted(recv)]
        out = {s: self._pack(arrays, rng) for s, rng in send.items()}
        reqs += [self.comm.Isend(out[s], dest=s, tag=tag) for s in sorted(send)]
        MPI.Request.Waitall(reqs)
        for s in sorted(recv):   # rank order: the fold adds the lower ranks' first
            self._unpack(arrays, recv[s], bufs[s], add)

    def exchange(self, *arrays) -> None:
        """Refresh, in place, every layer of the slab arrays ``arrays`` (padded cell
        fields (N,) or blocks of them, device or host; float64) that this rank does not
        own from its owner (the neighbours' layers of the padding and of the overlap);
        collective."""
        if arrays:
            self._transfer(arrays, self.send, self.recv, TAG_HALO, add=False)

    def fold(self, *arrays) -> None:
        """The reverse halo, then the refresh (collective): each interior layer a rank
        holds but does not own is added into its owner's layer, the owner's own value
        first, then the other ranks' in rank order (lower ranks before higher); every
        rank then holds the owners' sums in its overlap too."""
        if arrays:
            self._transfer(arrays, self.fold_send, self.fold_recv, TAG_FOLD, add=True)
            self.exchange(*arrays)
