"""The gas step with the gas cells split over MPI ranks (issue 17, second piece): a
:class:`~granulab.cfd.GasSolver` whose state lives on one rank's slab of cells
(:mod:`.cells`), widened by an overlap, stepping the same gas as the one-process solver.

Layout.  Every state array (velocity, pressure, ε, β, the sources, ν_eff, the scalars, the
AB2 history, the flags and boundary arrays) is in the padded layout of the widened slab
``slabs.subgrid(rank, overlap)``: the global arrays' layers ``lo .. hi + 1`` along the cut
axis (:meth:`~.cells.CellSlabs.scatter`).  A rank *owns* the layers the gather takes from
it (:meth:`~.cells.CellSlabs.kept_range`: its cells, the +faces of its cells along the
cut axis, the domain's ghost layer at the two ends); the other layers (the overlap and
the padding) are copies of their owners' values, refreshed after every stage that writes
them (:class:`~.cells.CellHalo` with ``overlap`` cells plus the padding layer).

The step (:meth:`GasSolver.step`, the hooks of cfd/solver.py), stage by stage:

* coupling input: the caller writes the owned cells of ε, β, the momentum and scalar
  sources; the step refreshes their overlap first (one exchange);
* Smagorinsky ν_t (reach 1), the momentum predictor (reach 2: the TVD upwind-upwind
  value, the cross fluxes), the continuity balance (reach 1), the velocity correction
  (reach 1) and the scalars (TVD, reach 2) run on the widened slab: with an overlap of 2
  every owned face and cell sees the same values as on the whole grid, so it gets the
  same arithmetic; the wrong values at the widened slab's edges are overwritten by the
  refresh that follows the stage (ν_eff; u*, G, history; u, p; T, humidity);
* ``semi_implicit``: the GMRES momentum solve (cfd/krylov.py) with the product after a
  refresh of its vector's overlap and every dot product / norm the rank-ordered sum
  (:func:`~.gas.rank_ordered_sum`) of the owned faces' shares (the same bits, the same
  iterations on every rank);
* pressure: :class:`~.pressure.DistributedPressureSolver` on the (not widened) slab, its
  own G, b and φ arrays: G and b copied in from the widened arrays' slab layers, φ (with
  its 1-cell halo) copied out.  Copies, not views: a slab's layers are a strided block of
  the widened array for a cut along y or z, and the pressure kernels take contiguous
  flat arrays; the copies are 5 N_slab values a step against the solve's tens of
  passes over N_slab;
* diagnostics, ``stable_dt`` and the semi-implicit scalar sub-steps: maxima over the
  owned layers and over the ranks (MPI MAX: exact in any order, so equal to the one-process
  maxima of the same values); the scalar boundary flows (``track_scalar_flows``) as
  rank-ordered sums.

The output methods (``fields``, ``cell_velocity``, ``pressure_drop``,
``boundary_mass_flows``) and ``state_dict`` gather the arrays to the global layout on
every rank (collective; an allgather of the widened arrays, rank 0's copy kept for
checkpoints) and compute what the one-process solver does; ``load_state_dict`` takes a
global dict (a one-process checkpoint as well) and scatters it.
"""
from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from ..backend import Backend, get_backend
from ..cfd.errors import CFDInputError
from ..cfd.model import GasModel
from ..cfd.solver import GasSolver
from ..cfd.stencil import FLUID, OUTLET
from .cells import CellHalo, CellSlabs
from .coarse import COARSE_CELLS
from .gas import rank_ordered_sum
from .pressure import DistributedPressureSolver

#: the widest stencil of the gas step (predictor, TVD scalars) [cells]
REACH = 2


def slab_faces(slabs: CellSlabs, r: int, overlap: int, faces, weight, kept: bool):
    """(faces, weights) of a zone / outlet on slab ``r``'s widened array: the global flat
    face indices ``faces`` (3 N layout) that lie in it, renumbered to its layout; ``kept``:
    only the faces the rank owns (:meth:`~.cells.CellSlabs.kept_range`), so that sums over
    the ranks count each face once."""
    g, a = slabs.grid, slabs.axis
    faces = np.asarray(faces, dtype=np.int64)
    c, idx = faces // g.n_padded, list(np.unravel_index(faces % g.n_padded, g.padded_shape))
    sub = slabs.subgrid(r, overlap)
    idx[a] = idx[a] - slabs.extent(r, overlap)[0]
    first, end = slabs.kept_range(r, overlap) if kept else (0, sub.padded_shape[a])
    keep = (idx[a] >= first) & (idx[a] < end)
    local = np.ravel_multi_index(tuple(i[keep] for i in idx), sub.padded_shape)
    w = np.asarray(weight)
    return (c[keep] * sub.n_padded + local).astype(np.int64), (w[keep] if w.ndim else w)


def slab_model(model: GasModel, slabs: CellSlabs, r: int, overlap: int):
    """(the GasModel of slab ``r`` widened by ``overlap``, {zone: (faces, weights)} of
    every inlet zone face in it): ``model`` with the widened sub-grid and the boundary
    arrays scattered to it (zones and outlets the rank's own faces, :func:`slab_faces`)."""
    arr, N = model.arrays, slabs.grid.n_padded
    values = {}
    for f in dataclasses.fields(arr):
        v = getattr(arr, f.name)
        if isinstance(v, np.ndarray) and v.ndim == 1 and v.size % N == 0:
            v = slabs.scatter(v, r, overlap)
        values[f.name] = v
    values["zones"] = {n: slab_faces(slabs, r, overlap, *fw, kept=True)
                       for n, fw in arr.zones.items()}
    values["outlets"] = {n: slab_faces(slabs, r, overlap, *fw, kept=True)
                         for n, fw in arr.outlets.items()}
    out = copy.copy(model)
    out.grid = slabs.subgrid(r, overlap)
    out.arrays = dataclasses.replace(arr, **values)
    lo, hi = slabs.extent(r, overlap)
    out.open_fraction = np.take(model.open_fraction, np.arange(lo, hi), axis=slabs.axis)
    zones = {n: slab_faces(slabs, r, overlap, *fw, kept=False) for n, fw in arr.zones.items()}
    return out, zones


class SlabGasSolver(GasSolver):
    """The gas of ``model`` (the global GasModel) on slab ``comm.Get_rank()`` of
    ``slabs`` widened by ``overlap`` (>= 2) cells (module docstring); collective
    construction.  ``coarse_cells``: the pressure solve's coarse space
    (:class:`~.pressure.DistributedPressureSolver`).

    Coupling access as GasSolver's (``beta``, ``momentum_source``, ``heat_source``,
    ``vapour_source``, ``eps_g``: views of the widened interior; ``set_gas_fraction``,
    ``initialize_gas_fraction`` with arrays of its shape): the caller sets the *owned*
    cells, the step refreshes the overlap from the owners before using it.
    ``step``, ``stable_dt``, ``state_dict``, ``load_state_dict``, the output methods,
    :meth:`fold`, :meth:`refresh`, :meth:`gather` and :meth:`scatter` are collective."""

    def __init__(self, model: GasModel, backend: Backend | None, comm, slabs: CellSlabs,
                 overlap: int = REACH, coarse_cells: int = COARSE_CELLS):
        if int(overlap) < REACH:
            raise CFDInputError("gas.overlap", overlap, f">= {REACH} cells (the reach of the "
                                "momentum predictor and of the TVD scalars)")
        g = model.grid
        if (slabs.grid.shape, slabs.grid.spacing) != (g.shape, g.spacing):
            raise CFDInputError("slabs", slabs.grid.shape, f"slabs of the gas grid {g.shape}")
        be = backend or get_backend("auto")
        self.comm = comm
        self.rank = comm.Get_rank()
        self.slabs = slabs
        self.overlap = int(overlap)
        self.global_grid = g
        self.global_model = model
        self._coarse_cells = int(coarse_cells)
        self.halo = CellHalo(slabs, self.rank, comm, be, self.overlap)
        local, self._all_zones = slab_model(model, slabs, self.rank, self.overlap)
        super().__init__(local, be)
        xp, N = be.xp, self.grid.n_padded
        # scheduled zones: every face of the widened slab (face_bc stays the global one)
        self._scheduled = self._scheduled_zones(self._all_zones)
        self._scratch = (xp.zeros(N), xp.zeros(N), xp.zeros(N))
        mask = np.zeros(3 * N)
        slabs.kept(mask, self.rank, self.overlap)[...] = 1.0
        #: 1 on the owned faces: the dot products of the momentum solve
        self._face_mask = be.asarray(mask)

    # ------------------------------------------------------------ public halo
    def refresh(self, *arrays) -> None:
        """Copy the owners' values into every non-owned layer (overlap and padding) of
        the widened-slab arrays ``arrays`` (padded cell arrays or blocks of them), in
        place; collective."""
        self.halo.exchange(*arrays)

    def fold(self, *arrays) -> None:
        """Add each non-owned interior layer of ``arrays`` (the caller's deposits in the
        overlap) into its owner's layer (the owner's value first, then the other ranks'
        in rank order: lower ranks before higher), then :meth:`refresh`: every rank then
        holds the owners' sums; collective."""
        self.halo.fold(*arrays)

    def gather(self, a) -> np.ndarray:
        """The global padded host array of the widened-slab array ``a`` (cell field or
        blocks of them), on every rank (an allgather; :meth:`CellSlabs.gather`)."""
        parts = self.comm.allgather(np.asarray(self.backend.to_host(a)))
        return self.slabs.gather(parts, self.overlap)

    def scatter(self, a_global):
        """This rank's widened-slab (device) array of the global padded array ``a_global``."""
        return self.backend.asarray(self.slabs.scatter(np.asarray(a_global), self.rank,
                                                       self.overlap))

    # ------------------------------------------------------------ solver hooks
    def _make_pressure_solver(self) -> DistributedPressureSolver:
        s, r, xp = self.slabs, self.rank, self.backend.xp
        flags = self.global_model.arrays.flags
        n = s.subgrid(r).n_padded
        self._ps_G, self._ps_b, self._ps_x = xp.zeros(3 * n), xp.zeros(n), xp.zeros(n)
        return DistributedPressureSolver(
            s, self.comm, s.scatter(flags, r) == FLUID, self.backend, self.model.pressure,
            self._ps_G, singular=not bool(np.any(flags == OUTLET)),
            coarse_cells=self._coarse_cells)

    def _slab_layers(self, a):
        """View of the (not widened) slab's padded layers of widened array ``a``."""
        s, r = self.slabs, self.rank
        o = s.bounds[r] - s.extent(r, self.overlap)[0]
        return s._layers(a, o, o + s.count(r) + 2, self.grid.padded_shape)

    def _slab_shaped(self, a):
        return a.reshape((-1, *self.pressure_solver.grid.padded_shape))

    def _pressure_coefficients(self) -> None:
        self._slab_shaped(self._ps_G)[...] = self._slab_layers(self.conductance)
        self.pressure_solver.update_coefficients()

    def _solve_pressure(self) -> tuple[int, float]:
        self._slab_shaped(self._ps_b)[...] = self._slab_layers(self.rhs)
        out = self.pressure_solver.solve(self._ps_b, self._ps_x)
        self._slab_layers(self.correction)[...] = self._slab_shaped(self._ps_x)
        return out

    def _refresh(self, *arrays) -> None:
        self.halo.exchange(*arrays)

    def _kept(self, a):
        return self.slabs.kept(a, self.rank, self.overlap)

    def _maxima(self, *arrays) -> list[float]:
        from mpi4py import MPI

        local = np.array([float(self._kept(a).max()) for a in arrays])
        out = np.empty_like(local)
        self.comm.Allreduce(local, out, op=MPI.MAX)
        return [float(v) for v in out]

    def _sums(self, *arrays) -> list[float]:
        xp = self.backend.xp
        local = np.array([float(xp.sum(self._kept(a))) for a in arrays])
        return [float(v) for v in rank_ordered_sum(self.comm, local)]

    def _dots(self, basis, w):
        part = np.asarray(self.backend.to_host(basis @ (w * self._face_mask)), dtype=np.float64)
        return self.backend.asarray(rank_ordered_sum(self.comm, part))

    def _norm(self, v) -> float:
        part = np.array([float((v * self._face_mask) @ v)])
        return math.sqrt(float(rank_ordered_sum(self.comm, part)[0]))

    def _boundary_rate(self) -> float:
        from mpi4py import MPI

        return float(self.comm.allreduce(super()._boundary_rate(), op=MPI.MAX))

    def _global(self, *names: str) -> tuple:
        return (self.global_grid, self.global_model,
                [self.backend.asarray(self.gather(getattr(self, n))) for n in names])

    # ------------------------------------------------------------ coupling / state
    def initialize_gas_fraction(self, eps_g) -> None:
        """GasSolver's, then the overlap of ε refreshed from the owners."""
        super().initialize_gas_fraction(eps_g)
        self.halo.exchange(self.eps_old, self.eps_new)

    def set_face_velocity(self, c: int, values) -> None:
        """GasSolver's on the widened slab's faces; the overlap refreshed and the CFL
        rate the maximum over the ranks (collective)."""
        from mpi4py import MPI

        super().set_face_velocity(c, values)
        self.halo.exchange(self.vel)
        self._rate = float(self.comm.allreduce(self._rate, op=MPI.MAX))

    def state_dict(self) -> dict:
        """The one-process state dict of the whole grid (arrays gathered; collective)."""
        out = super().state_dict()
        for name in self._STATE_ARRAYS:
            out[name] = self.gather(out[name])
        return out

    def load_state_dict(self, state: dict) -> None:
        """Restore a global (one-process layout) :meth:`state_dict`, scattered to the
        slab; the run then continues as the one that wrote it."""
        local = dict(state)
        N, n = self.global_grid.n_padded, self.grid.n_padded
        for name in self._STATE_ARRAYS:
            a = np.asarray(state[name])
            want = (getattr(self, name).size // n) * N
            if a.shape != (want,):
                raise CFDInputError(f"restart.{name}", a.shape,
                                    f"shape {(want,)} of the gas grid {self.global_grid.shape}")
            local[name] = self.slabs.scatter(a, self.rank, self.overlap)
        super().load_state_dict(local)
