"""The coarse space of the distributed pressure solve (issue 17; parallel/pressure.py):
aggregates of the global grid's cells, the Galerkin coarse operator A_c = Pᵀ A P and the
coarse solve Q v = P A_c⁻¹ Pᵀ v over the ranks, every rank with the same bits.

* Aggregates: the cells of one cell of a coarse level of the global multigrid hierarchy
  (cfd/pressure.py :func:`~granulab.cfd.pressure.coarser_level`: blocks of 2^l cells per
  axis, ceil), the first level of at most ``max_cells`` cells (at least one coarsening):
  they depend on the global grid only, not on the cuts, and may straddle them.  An
  aggregate without an active cell is dropped.  P is piecewise constant on the active
  cells (the multigrid's prolongation), Pᵀ the sum over an aggregate's active cells.
* Coarse operator: probed with the distributed operator itself -- A applied to the
  indicator of all aggregates of one colour (colour: the aggregate's index mod 3 per
  axis, so each aggregate has at most one face neighbour or itself of a colour; 27
  applications), each rank's sums over its own cells added in rank order -- the exact
  Galerkin product for any boundaries, solid cells or periodic axes the operator has.
  Symmetrised, factorised (Cholesky, scipy) into a dense inverse on rank 0 and
  broadcast.  A singular (all-Neumann) A has A_c 1 = 0: the inverse of A_c + α 1 1ᵀ
  (α = tr A_c / n_c², the constant's eigenvalue the mean diagonal) less 1 1ᵀ / (α n_c²)
  is then the pseudo-inverse A_c⁺.
* Coarse solve: each rank's Pᵀ v over its own cells (bincount, fixed order), the sum in
  rank order (:func:`~.gas.rank_ordered_sum`), the same dense product on every rank,
  each rank prolonging to its own cells.  Cost per application: one allgather of n_c
  floats and n_c² flops.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from ..cfd.errors import CFDInputError
from ..cfd.grid import StaggeredGrid
from ..cfd.pressure import coarser_level
from .cells import CellSlabs
from .gas import rank_ordered_sum

#: default bound on the coarse cells (aggregates) of the distributed solve
COARSE_CELLS = 512
#: smallest Cholesky pivot² accepted, relative to the largest diagonal entry: every
#: pivot² is at least λ_min, so this refuses a coarse operator with κ above ~1e12 (the
#: bed of tests/test_parallel_pressure.py: κ(A) 6.6e3)
PIVOT_FLOOR = 1e-12


def coarse_blocks(grid: StaggeredGrid, max_cells: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """((3,) cells per aggregate along x, y, z; (3,) aggregates along x, y, z): the first
    level below ``grid`` of its multigrid hierarchy with at most ``max_cells`` cells (the
    coarsest if none is that small; ``grid`` itself if it cannot be coarsened)."""
    if int(max_cells) < 1:
        raise CFDInputError("pressure.coarse_cells", max_cells, ">= 1 (0: no coarse correction)")
    shape, per, blocks = tuple(grid.shape), tuple(grid.periodic), np.ones(3, np.int64)
    while True:
        step = coarser_level(shape, per)
        if step is None:
            break
        f, shape = step
        blocks *= f
        if shape[0] * shape[1] * shape[2] <= max_cells:
            break
    return tuple(int(v) for v in blocks), tuple(int(v) for v in shape)


def colour_moduli(shape, periodic) -> tuple[int, ...]:
    """Per axis the modulus of the aggregates' colours: 3 (or the count, if smaller),
    the count on a periodic axis whose count 3 does not divide (its wrap-around
    neighbours would share a colour)."""
    return tuple(n if (n < 3 or (p and n % 3)) else 3 for n, p in zip(shape, periodic))


def slab_aggregates(slabs: CellSlabs, rank: int, own: np.ndarray, blocks, shape):
    """(flat indices (m,) of slab ``rank``'s unknowns in its padded layout, (m, 3)
    global aggregate coordinates of each): ``own`` the slab's padded int8 unknowns
    (:func:`~.pressure.owned_active`)."""
    cells = np.flatnonzero(own)
    coords = np.stack(np.unravel_index(cells, slabs.subgrid(rank).padded_shape), axis=1) - 1
    coords[:, slabs.axis] += slabs.bounds[rank]
    return cells, coords // np.asarray(blocks, np.int64)


def coarse_inverse(Ac: np.ndarray, singular: bool) -> np.ndarray | None:
    """The dense (pseudo-)inverse of the symmetric coarse operator ``Ac`` (n_c, n_c)
    (module docstring), exactly symmetric; None where the Cholesky factorisation fails
    or leaves a pivot² below :data:`PIVOT_FLOOR` times the largest diagonal entry
    (``Ac`` not positive definite, less its constant null space if ``singular``)."""
    n = Ac.shape[0]
    A = 0.5 * (Ac + Ac.T)
    shift = float(np.trace(A)) / (n * n) if singular else 0.0
    try:
        factor = scipy.linalg.cho_factor(A + shift)
    except np.linalg.LinAlgError:
        return None
    # a singular A can pass the factorisation on round-off: a pivot² at round-off level
    if float(np.min(np.abs(np.diag(factor[0])))) ** 2 <= PIVOT_FLOOR * float(np.max(np.diag(A))):
        return None
    inv = scipy.linalg.cho_solve(factor, np.eye(n))
    if singular:
        inv -= 1.0 / (shift * n * n)
    return 0.5 * (inv + inv.T)


class CoarseSpace:
    """Aggregates, coarse operator and coarse solve of rank ``comm.Get_rank()``'s slab
    (module docstring).  ``own``: the slab's padded int8 unknowns; ``apply_operator(x,
    out)``: the distributed A (collective); ``backend``: where the slab arrays live."""

    def __init__(self, slabs: CellSlabs, comm, own: np.ndarray, backend, max_cells: int,
                 singular: bool):
        rank = comm.Get_rank()
        self.comm, self.backend, self.singular = comm, backend, bool(singular)
        self.blocks, self.shape = coarse_blocks(slabs.grid, max_cells)
        cells, coords = slab_aggregates(slabs, rank, own, self.blocks, self.shape)
        n_full = int(np.prod(self.shape))
        full = np.ravel_multi_index(tuple(coords.T), self.shape) if cells.size else cells
        counts = rank_ordered_sum(comm, np.bincount(full, minlength=n_full).astype(np.float64))
        #: the kept aggregates (with an active cell), in their global order
        self.kept = np.flatnonzero(counts > 0)
        index = np.full(n_full, -1, np.int64)
        index[self.kept] = np.arange(self.kept.size)
        self.n = int(self.kept.size)
        self._cells = cells
        self._agg = index[full]
        self._cells_dev = backend.asarray(cells)
        self._agg_dev = backend.asarray(self._agg)
        m = colour_moduli(self.shape, slabs.grid.periodic)
        self._moduli = m
        colour = np.zeros(len(cells), np.int64)
        for a in range(3):
            colour = colour * m[a] + coords[:, a] % m[a]
        self._colour = colour
        self._periodic = tuple(bool(p) for p in slabs.grid.periodic)
        self.matrix = np.zeros((self.n, self.n))
        self.inverse = np.zeros((self.n, self.n))

    def _restrict(self, v) -> np.ndarray:
        """Pᵀ v over the ranks (n_c,), the same bits on every rank."""
        local = np.bincount(self._agg, weights=self.backend.to_host(v)[self._cells],
                            minlength=self.n) if self._cells.size else np.zeros(self.n)
        return rank_ordered_sum(self.comm, local)

    def _neighbours(self):
        """[(I, J)] pairs of kept aggregate indices (n_c,) for J = I and I's six face
        neighbours (where they exist and are kept), with J's colour (n_c,)."""
        coords = np.stack(np.unravel_index(self.kept, self.shape), axis=1)
        full_index = np.full(int(np.prod(self.shape)), -1, np.int64)
        full_index[self.kept] = np.arange(self.n)
        out = []
        offsets = [np.zeros(3, np.int64)] + [s * np.eye(3, dtype=np.int64)[a]
                                             for a in range(3) for s in (-1, 1)]
        for o in offsets:
            nb = coords + o
            ok = np.ones(self.n, bool)
            for a in range(3):
                if self._periodic[a]:
                    nb[:, a] %= self.shape[a]
                else:
                    ok &= (nb[:, a] >= 0) & (nb[:, a] < self.shape[a])
            nb = np.where(ok[:, None], nb, 0)
            J = np.where(ok, full_index[np.ravel_multi_index(tuple(nb.T), self.shape)], -1)
            colour = np.zeros(self.n, np.int64)
            for a in range(3):
                colour = colour * self._moduli[a] + nb[:, a] % self._moduli[a]
            keep = J >= 0
            out.append((np.flatnonzero(keep), J[keep], colour[keep]))
        return out

    def assemble(self, apply_operator, n_padded: int) -> None:
        """A_c = Pᵀ A P by probing (module docstring; collective) and its inverse (rank
        0's, broadcast).  ``apply_operator(x, out)`` the distributed A on slab arrays of
        ``n_padded`` cells."""
        xp = self.backend.xp
        n_colours = int(np.prod(self._moduli))
        probe, out = xp.zeros(n_padded), xp.zeros(n_padded)
        Y = np.zeros((n_colours, self.n))
        for c in range(n_colours):
            probe.fill(0.0)
            probe[self.backend.asarray(self._cells[self._colour == c])] = 1.0
            apply_operator(probe, out)
            Y[c] = self._restrict(out)
        A = np.zeros((self.n, self.n))
        for I, J, colour in self._neighbours():
            A[I, J] = Y[colour, I]
        self.matrix = A
        inv = coarse_inverse(A, self.singular) if self.comm.Get_rank() == 0 else None
        if not self.comm.bcast(inv is not None, root=0):
            raise CFDInputError(
                "gas boundaries", "singular" if self.singular else "an outlet",
                "a pressure operator positive definite on its range",
                "the coarse operator of the distributed pressure solve is not: a group of "
                "active cells cut off from the outlets (or, all-Neumann, from the rest)")
        if inv is None:
            inv = np.empty_like(A)
        self.comm.Bcast(inv, root=0)
        self.inverse = inv

    def add_solve(self, v, out) -> None:
        """out += Q v = P A_c⁻¹ Pᵀ v on this slab's unknowns (collective)."""
        u = np.einsum("ij,j->i", self.inverse, self._restrict(v))
        if self._cells.size:
            out[self._cells_dev] += self.backend.asarray(u)[self._agg_dev]
