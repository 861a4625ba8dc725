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
* Preconditioner (``overlap`` 0): block Jacobi, M = blockdiag(M_rr), M_rr one multigrid V-cycle
  (PressureSolver's) for the slab's principal block A_rr of A: the slab sub-grid with the
  cut faces' conductance kept and ghost value 0 (the V-cycle's padding stays 0), i.e. the
  rows and columns of the slab's cells of A.  A_rr is symmetric positive definite even
  where A is singular (a cut face acts as a Dirichlet face), each V-cycle is symmetric,
  so M is, and PCG stays valid (Saad 2003, Iterative Methods for Sparse Linear Systems,
  2nd ed., §12.2 block Jacobi, §9.2 preconditioned CG).  More ranks: smaller blocks, a
  weaker preconditioner, more iterations (tests/test_parallel_pressure.py measures them).
* Coarse correction (``coarse_cells`` > 0, the default; :mod:`.coarse`): block Jacobi
  B couples the slabs only through CG, so its iterations grow with the ranks.  A global
  coarse space (aggregates of the global multigrid hierarchy, at most ``coarse_cells``
  of them, the Galerkin A_c = Pᵀ A P solved densely, the same bits on every rank, Q =
  P A_c⁻¹ Pᵀ) is combined with B in the balancing form (Mandel 1993, Balancing domain
  decomposition, Commun. Numer. Meth. Engng 9, 233; Tang, Nabben, Vuik & Erlangga 2009,
  J. Sci. Comput. 39, 340, "BNN"):

      M⁻¹ = Q + (I - Q A) B (I - A Q),

  applied as coarse, smooth, coarse (z₁ = Q r; z₂ = z₁ + B (r - A z₁); z = z₂ + Q (r - A
  z₂); (I - Q A) Q = 0 makes it the form above).  Symmetric, and positive definite
  where B is (on the range of A for a singular A), for any starting guess, so PCG stays
  valid as it is; it takes the coarse space's error out of every iteration, the
  additive B + Q only adds it.  Cost per iteration over block Jacobi: two operator
  applications (halo exchanges) and two coarse solves (an allgather of n_c floats and
  a dense n_c² product each); A_c is probed once per :meth:`update_coefficients` (27
  operator applications).  The deflated A-DEF2 form would save one operator
  application but is not symmetric for every starting guess.
* Overlap (``overlap`` > 0; :data:`OVERLAP` the default; :mod:`.schwarz`): each rank's
  block widened by ``overlap`` cells on its cut sides (the principal block of A on the
  widened cells, the faces past them Dirichlet with ghost 0), B = Σ_i R_iᵀ V_i R_i the
  symmetric additive Schwarz preconditioner (the neighbours' contributions in the
  overlap added into the owner's cells): symmetric positive definite, so PCG and the
  balancing form above stay valid.  Cost per application over block Jacobi: two
  exchanges of ``overlap`` (+1) layers and the V-cycle on 2 ``overlap`` more layers.
  Measured (benchmarks/README.md, "Overlapping blocks of the distributed pressure
  solve"): on borner_top_spray's 65 892 cells cut along z, tolerance 1e-6, the
  coarse-corrected solve takes 21 / 28 / 26 iterations on 2 / 3 / 4 ranks without
  overlap, 17 / 21 / 20 with 1 cell, 15 / 19 / 18 with 2 (one process 9); so 2 is the
  default (for the iterations: the wall times per solve, under load on 2 cores, tied
  with 1's).  ``overlap`` 0 is block Jacobi, the arithmetic of the solver before the
  overlap, to the bit.
* Singular (all-Neumann) systems: the right-hand side and each preconditioned residual
  are projected onto zero mean over all ranks' active cells (the sum in rank order);
  the coarse solve uses A_c's pseudo-inverse (:func:`.coarse.coarse_inverse`).

The CG loop, the stop rule and the returns are PressureSolver.solve's own (this class is
one, on the slab sub-grid, whose dot products and operator are the ranks'); a caller
raises :class:`~granulab.cfd.errors.PressureSolveError` on a residual above the
tolerance as GasSolver.step does.
"""
from __future__ import annotations

import numpy as np

from ..cfd.errors import CFDInputError
from ..cfd.pressure import PressureSettings, PressureSolver, axpby_mask
from .cells import CellHalo, CellSlabs
from .coarse import COARSE_CELLS, CoarseSpace
from .gas import rank_ordered_sum
from .schwarz import SchwarzBlock, check_overlap

#: default overlap of the preconditioner's blocks [cells] (module docstring;
#: benchmarks/README.md, "Overlapping blocks of the distributed pressure solve"); at
#: most MIN_CELLS (parallel/cells.py), so any slabs take it
OVERLAP = 2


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
    preconditioned (overlapping blocks: additive Schwarz) with a global coarse
    correction (module docstring).

    ``active`` (host, the slab's padded layout, int8/bool) marks the unknowns of the
    slab (its cut-axis padding is ignored, :func:`owned_active`: those cells are the
    neighbours'); ``conductance`` is the slab's face array G (3 N_slab, device), the cut
    faces' conductances included (:meth:`~.cells.CellSlabs.scatter` of the global G gives
    them); ``singular``: the global system has no Dirichlet face.  Vectors passed to
    :meth:`solve` and :meth:`apply_operator` are slab arrays; the solution's padding
    along the cut axis is filled with the neighbours' values on return.
    ``coarse_cells``: the most aggregates of the coarse correction (:mod:`.coarse`);
    0: block Jacobi alone.  ``overlap``: the cells by which each rank's block is widened
    on its cut sides (symmetric additive Schwarz, :mod:`.schwarz`); 0: the slab's own
    block (block Jacobi); no effect on one rank.
    """

    def __init__(self, slabs: CellSlabs, comm, active: np.ndarray, backend,
                 settings: PressureSettings, conductance, singular: bool,
                 coarse_cells: int = COARSE_CELLS, overlap: int = OVERLAP):
        rank = comm.Get_rank()
        overlap = check_overlap(slabs, overlap)
        if slabs.n_ranks == 1:
            overlap = 0   # one slab: no cut, nothing to overlap
        own = owned_active(slabs, rank, active)
        super().__init__(slabs.subgrid(rank), own, backend, settings, conductance, singular)
        self.slabs = slabs
        self.comm = comm
        self.rank = rank
        self.halo = CellHalo(slabs, rank, comm, backend)
        #: active cells of all ranks (the singular projection's mean)
        self.n_active = int(sum(comm.allgather(self.n_active)))
        if int(coarse_cells) < 0:
            raise CFDInputError("pressure.coarse_cells", coarse_cells,
                                ">= 0 (0: block Jacobi without a coarse correction)")
        #: the coarse space (None: block Jacobi alone)
        self.coarse = (CoarseSpace(slabs, comm, own, backend, int(coarse_cells), singular)
                       if int(coarse_cells) > 0 else None)
        #: the overlapping block (None: the slab's own block, its V-cycle this solver's)
        self.schwarz = (SchwarzBlock(slabs, comm, own, backend, settings, conductance, overlap)
                        if overlap > 0 else None)
        xp = backend.xp
        self._w = xp.zeros(self.grid.n_padded) if self.coarse else None
        self._t = xp.zeros(self.grid.n_padded) if self.coarse else None

    def update_coefficients(self) -> None:
        """The V-cycles' coarse conductances (the overlapping block's: its widened G
        first) and the coarse operator (collective)."""
        if self.schwarz is None:
            super().update_coefficients()
        elif self.settings.preconditioner == "multigrid":
            self.schwarz.update()
        if self.coarse is not None:
            self.coarse.assemble(self.apply_operator, self.grid.n_padded)

    def _residual_of(self, x, out) -> None:
        """out = r - A x (r the CG residual; fills x's halo)."""
        self.apply_operator(x, out)
        axpby_mask(self.backend, out.size, y=out, a=1.0, x=self.r, b=-1.0, mask=self.mask,
                   c=0.0)

    def _block(self, v) -> None:
        """z = B v: the blocks' V-cycles (the overlapping ones where there are)."""
        if self.settings.preconditioner == "none":
            self.backend.xp.copyto(self.z, v)
        elif self.schwarz is not None:
            self.schwarz.apply(v, self.z)
        else:
            fine = self.levels[0]
            fine.b = v
            self.z.fill(0.0)
            self._vcycle(0)
            fine.b = self.r

    def _precondition(self) -> None:
        """z = M⁻¹ r: the block preconditioner B, with the coarse correction the
        balancing form (module docstring) as coarse, smooth, coarse."""
        if self.coarse is None:
            if self.schwarz is None:
                super()._precondition()
            else:
                self._block(self.r)
            return
        w, t, z = self._w, self._t, self.z
        w.fill(0.0)
        self.coarse.add_solve(self.r, w)               # w = Q r
        self._residual_of(w, t)                        # t = r - A w
        self._block(t)                                 # z = B t
        axpby_mask(self.backend, z.size, y=z, a=1.0, x=w, b=1.0, mask=self.mask, c=0.0)
        self._residual_of(z, t)                        # t = r - A z
        self.coarse.add_solve(t, z)                    # z += Q t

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
