"""Overlapping blocks of the distributed pressure preconditioner (issue 17;
parallel/pressure.py): symmetric additive Schwarz over the slabs of :mod:`.cells`.

Block Jacobi applies, on each rank, one multigrid V-cycle to the slab's principal block of
A.  Here the block is the slab widened by ``overlap`` cells on each cut side
(:meth:`~.cells.CellSlabs.extent`; not past the domain's ends): the principal block A_i
of A on the widened cells -- the conductances of all their faces kept, the faces past
the overlap Dirichlet faces with ghost value 0 (the V-cycle's padding stays 0) -- and

    B = Σ_i R_iᵀ V_i R_i,

R_i the restriction of a global vector to the widened cells of slab i, V_i one V-cycle
for A_i (symmetric, PressureSolver's).  Each term is symmetric and positive
semi-definite, their sum positive definite (every cell is in a block), so B is a valid
PCG preconditioner: the symmetric additive Schwarz method (Smith, Bjørstad & Gropp 1996,
Domain Decomposition, ch. 1.3 and 5; Saad 2003, Iterative Methods for Sparse Linear
Systems, 2nd ed., §14.3).  The restricted form (RAS: each rank keeps only its own cells
of V_i R_i) saves the second exchange but is not symmetric, so PCG is not valid for it;
it is not offered.

Per application on rank i: R_i r is the slab's r with the neighbours' first ``overlap``
(+1) layers next to the cuts (:meth:`SchwarzBlock.widen`, one tagged ``Sendrecv`` each way
as in :class:`~.cells.CellHalo`), the V-cycle runs on the widened sub-grid, and R_iᵀ
adds the widened layers the neighbours own into their cells (:meth:`SchwarzBlock.fold`,
one more exchange each way; each cell of the result is its own block's value, then the
lower neighbour's, then the upper one's: a fixed order).  The widened conductances and
unknowns are the neighbours' layers too, exchanged at :meth:`SchwarzBlock.update` and at
construction.  ``overlap`` may not exceed the fewest cells of a slab (the widened cells
must be the neighbours' own).
"""
from __future__ import annotations

import numpy as np

from ..cfd.errors import CFDInputError
from ..cfd.pressure import PressureSettings, PressureSolver
from .cells import CellSlabs

#: MPI tags of the two exchange phases (cells.py uses 21 and 22, domain.py 11 and 12)
TAG_UP = 31
TAG_DOWN = 32


def check_overlap(slabs: CellSlabs, overlap: int) -> int:
    """``overlap`` as an int, after checking 0 <= overlap <= the fewest cells of a slab
    along the cut axis (every rank sees the same slabs, so every rank raises alike)."""
    o = int(overlap)
    fewest = min(slabs.count(r) for r in range(slabs.n_ranks))
    if o < 0 or (slabs.n_ranks > 1 and o > fewest):
        raise CFDInputError("pressure.overlap", overlap,
                            f"0 .. {fewest} (the fewest cells of a slab along the cut axis; "
                            "0: block Jacobi without overlap)")
    return o


class SchwarzBlock:
    """The overlapping block of rank ``comm.Get_rank()`` (module docstring): a
    :class:`PressureSolver` on the slab widened by ``overlap`` cells, with the widened
    conductances and unknowns.  ``own``: the slab's padded int8 unknowns
    (:func:`~.pressure.owned_active`); ``conductance``: the slab's face array G (3 N_slab,
    device), which :meth:`update` widens."""

    def __init__(self, slabs: CellSlabs, comm, own: np.ndarray, backend,
                 settings: PressureSettings, conductance, overlap: int):
        from mpi4py import MPI

        self.slabs, self.comm, self.backend = slabs, comm, backend
        self.rank = rank = comm.Get_rank()
        self.overlap = o = check_overlap(slabs, overlap)
        lo, hi = slabs.extent(rank, o)
        #: widened layers below and above the slab's own cells (0 at the domain's ends)
        self.n_below, self.n_above = slabs.bounds[rank] - lo, hi - slabs.bounds[rank + 1]
        self.n = slabs.count(rank)
        self.grid = slabs.subgrid(rank, o)
        self._shape = slabs.subgrid(rank).padded_shape
        self._null = MPI.PROC_NULL
        xp = backend.xp
        self.below = rank - 1 if self.n_below else MPI.PROC_NULL
        self.above = rank + 1 if self.n_above else MPI.PROC_NULL
        self.conductance = conductance
        wide = xp.zeros(self.grid.n_padded)
        self.widen(backend.asarray(np.asarray(own, dtype=np.float64)), wide)
        wide = np.asarray(backend.to_host(wide)).astype(np.int8)
        last = self.grid.shape[slabs.axis] + 1
        for index in (0, last):   # the widened padding: Dirichlet ghosts, no unknowns
            self._layers(wide, index, index + 1, self.grid.padded_shape)[...] = 0
        self.G = xp.zeros(3 * self.grid.n_padded)
        #: the V-cycle of the widened principal block A_i (its own CG vectors unused)
        self.solver = PressureSolver(self.grid, wide, backend, settings, self.G, False)

    def _layers(self, a, lo: int, hi: int, shape):
        return self.slabs._layers(a, lo, hi, shape)

    def _sendrecv(self, send, dest, recv_shape, source, tag: int):
        """Host copy of ``send`` (a view, or None) to ``dest``; a host array of
        ``recv_shape`` from ``source`` (None from MPI.PROC_NULL)."""
        buf = (np.ascontiguousarray(self.backend.to_host(send)) if dest != self._null
               else np.zeros(0))
        recv = np.empty(recv_shape) if source != self._null else np.zeros(0)
        self.comm.Sendrecv(buf, dest=dest, sendtag=tag, recvbuf=recv, source=source,
                           recvtag=tag)
        return recv if source != self._null else None

    def _shape_of(self, a, layers: int) -> tuple[int, ...]:
        """Shape of ``layers`` cut-axis layers of the slab array ``a``'s blocks."""
        return self._layers(a, 0, layers, self._shape).shape

    def widen(self, src, dst) -> None:
        """dst (the widened layout) = the slab array ``src`` (blocks of padded slab
        arrays) with the neighbours' ``overlap`` + 1 layers next to each cut: the
        neighbours' cells of the widened block and the face below / above them (collective
        over the neighbours)."""
        o, n, b = self.overlap, self.n, self.n_below
        wshape = self.grid.padded_shape
        self._layers(dst, b, b + n + 2, wshape)[...] = self._layers(src, 0, n + 2, self._shape)
        shape = self._shape_of(src, o + 1)
        up = self._layers(src, n - o, n + 1, self._shape) if self.above != self._null else None
        got = self._sendrecv(up, self.above, shape, self.below, TAG_UP)
        if got is not None:
            self._layers(dst, 0, o + 1, wshape)[...] = self.backend.asarray(got)
        down = self._layers(src, 1, o + 2, self._shape) if self.below != self._null else None
        got = self._sendrecv(down, self.below, shape, self.above, TAG_DOWN)
        if got is not None:
            self._layers(dst, b + n + 1, b + n + o + 2, wshape)[...] = self.backend.asarray(got)

    def fold(self, wide, out) -> None:
        """out (a padded slab cell field) = R_iᵀ-sum of the widened blocks' values on the
        slab's own cells: this block's ``wide``, then the lower neighbour's upper overlap,
        then the upper neighbour's lower overlap (collective over the neighbours); the
        padding 0."""
        o, n, b = self.overlap, self.n, self.n_below
        wshape = self.grid.padded_shape
        out.fill(0.0)
        self._layers(out, 1, n + 1, self._shape)[...] = self._layers(wide, b + 1, b + n + 1,
                                                                      wshape)
        shape = self._shape_of(out, o)
        up = self._layers(wide, b + n + 1, b + n + o + 1, wshape) \
            if self.above != self._null else None
        got = self._sendrecv(up, self.above, shape, self.below, TAG_UP)
        if got is not None:
            self._layers(out, 1, o + 1, self._shape)[...] += self.backend.asarray(got)
        down = self._layers(wide, 1, o + 1, wshape) if self.below != self._null else None
        got = self._sendrecv(down, self.below, shape, self.above, TAG_DOWN)
        if got is not None:
            self._layers(out, n - o + 1, n + 1, self._shape)[...] += self.backend.asarray(got)

    def update(self) -> None:
        """The widened conductances from the slab's (and the neighbours') G, then the
        V-cycle's coarse conductances (collective over the neighbours)."""
        self.widen(self.conductance, self.G)
        self.solver.update_coefficients()

    def apply(self, v, out) -> None:
        """out = B v = Σ_i R_iᵀ V_i R_i v on the slab's own cells (``v``, ``out`` padded
        slab cell fields; collective over the neighbours)."""
        s = self.solver
        self.widen(v, s.r)
        s._precondition()
        self.fold(s.z, out)
