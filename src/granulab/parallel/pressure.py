"""The pressure (projection) equation with the gas cells split over MPI ranks (issue 17):
preconditioned CG for the operator of :class:`~granulab.cfd.pressure.PressureSolver`,
its vectors on the slabs of :mod:`.cells`.

* Operator: exchange the 1-cell halo of the direction p (:class:`~.cells.CellHalo`),
  then the slab's own ``mg_residual`` (cfd/pressure.py): a cut face carries its
  conductance on both ranks, so with the neighbour's values in the padding the slab
  computes the rows of the global A x it owns, cell for cell the same arithmetic.
* Dot products: each rank's share over its owned cells, added in rank order on every
  rank (:func:`~.gas.rank_ordered_sum`), so every rank has the same bits of every CG
  scalar and takes the same iterations and the same stop.
* Preconditioner: block Jacobi, M = blockdiag(M_rr), M_rr one multigrid V-cycle
  (PressureSolver's) for the slab's principal block A_rr of A: the slab sub-grid with the
  cut faces' conductance kept and ghost value 0 (the V-cycle's padding stays 0), i.e. the
  rows and columns of the slab's cells of A.  A_rr is symmetric positive definite even
  where A is singular (a cut face acts as a Dirichlet face), each V-cycle is symmetric,
  so M is, and PCG stays valid (Saad 2003, Iterative Methods for Sparse Linear Systems,
  2nd ed., §12.2 block Jacobi, §9.2 preconditioned CG).  More ranks: smaller blocks, a
  weaker preconditioner, more iterations (tests/test_parallel_pressure.py measures them).
* Singular (all-Neumann) systems: the right-hand side and each preconditioned residual
  are projected onto zero mean over all ranks' active cells (the sum in rank order).

The CG loop, the stop rule and the returns are PressureSolver.solve's own (this class is
one, on the slab sub-grid, whose dot products and operator are the ranks'); a caller
raises :class:`~granulab.cfd.errors.PressureSolveError` on a residual above the
tolerance as GasSolver.step does.
"""
from __future__ import annotations

import numpy as np

from ..cfd.pressure import PressureSettings, PressureSolver
from .cells import CellHalo, CellSlabs
from .gas import rank_ordered_sum


def owned_active(slabs: CellSlabs, rank: int, active) -> np.ndarray:
    """int8 copy of slab ``rank``'s padded ``active`` array with its cut-axis padding
    cleared: the unknowns of the slab's principal block (the padding's cells are the
    neighbours')."""
    own = np.array(np.asarray(active).astype(np.int8).reshape(-1))
    for index in (0, slabs.count(rank) + 1):
        slabs.layer(own, rank, index)[...] = 0
    return own


class DistributedPressureSolver(PressureSolver):
    """PCG over the ranks of ``comm`` (slab ``comm.Get_rank()`` of ``slabs``), block
    Jacobi preconditioned (module docstring).

    ``active`` (host, the slab's padded layout, int8/bool) marks the unknowns of the
    slab (its cut-axis padding is ignored, :func:`owned_active`: those cells are the
    neighbours'); ``conductance`` is the slab's face array G (3 N_slab, device), the cut
    faces' conductances included (:meth:`~.cells.CellSlabs.scatter` of the global G gives
    them); ``singular``: the global system has no Dirichlet face.  Vectors passed to
    :meth:`solve` and :meth:`apply_operator` are slab arrays; the solution's padding
    along the cut axis is filled with the neighbours' values on return.
    """

    def __init__(self, slabs: CellSlabs, comm, active: np.ndarray, backend,
                 settings: PressureSettings, conductance, singular: bool):
        rank = comm.Get_rank()
        super().__init__(slabs.subgrid(rank), owned_active(slabs, rank, active), backend,
                         settings, conductance, singular)
        self.slabs = slabs
        self.comm = comm
        self.rank = rank
        self.halo = CellHalo(slabs, rank, comm, backend)
        #: active cells of all ranks (the singular projection's mean)
        self.n_active = int(sum(comm.allgather(self.n_active)))

    def _dot(self, a, b) -> float:
        """a·b over all ranks' owned cells, added in rank order (the same bits on every
        rank)."""
        s = self.slabs
        xp = self.backend.xp
        part = float(xp.einsum("ijkl,ijkl->", s.owned(a, self.rank), s.owned(b, self.rank)))
        return float(rank_ordered_sum(self.comm, np.array([part]))[0])

    def _dot_into(self, a, b, out, index) -> None:
        out[index] = self._dot(a, b)

    def apply_operator(self, x, out) -> None:
        """out = A x on the slab's cells; fills x's halo first."""
        self.halo.exchange(x)
        super().apply_operator(x, out)

    def solve(self, b, x) -> tuple[int, float]:
        """PressureSolver.solve over the ranks (``b``, ``x`` slab arrays; ``b`` zero
        outside the active cells, its padding ignored); x's halo filled on return."""
        out = super().solve(b, x)
        self.halo.exchange(x)
        return out
