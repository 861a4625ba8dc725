"""The gas-particle coupling with the gas cells split over the MPI ranks (issue 17):
``[parallel] gas = "slabs"``.

Every rank steps the gas on its slab of cells widened by an overlap
(:class:`~.slabgas.SlabGasSolver`), and the particle slabs are the gas slabs: the slab
cuts are on the gas cell edges that split the work of the particles and of the cells
(``cell_weight`` particles a cell) most evenly (:func:`~.decomposition.cell_edge_cuts`;
``cell_weight`` 0: the particle-count quantiles), so every owned particle is inside its rank's
gas slab, at most half a skin outside between two rebuilds (the particles are placed in
their slabs at once, also at every re-localization: ``localize_by_slab``).  When the
cuts move (a rebalance, a re-localization at a checkpoint) the gas moves with them: its
state gathered and scattered to the new slabs (:meth:`SlabCoupler.set_cuts`).

The coupling is the one-process :class:`~granulab.coupling.coupler.CFDDEMCoupler` on the
rank's widened slab grid, with one difference, in the cell sums of the particles'
pieces (the solid volume of the void fraction, 001 eq (3); the cell drag coefficient and
momentum source, 001 eq (4); :class:`SlabVoidFraction`): each rank sums its *owned*
particles' pieces into its widened slab's cells, then the pieces that fell into the
overlap are added into their owners' cells (the gas solver's ``fold``, a reverse halo)
and the overlaps refreshed from the owners.  So a cell's sum is the owner's particles'
plus its neighbours', in a fixed rank order: the same on every rank that holds the cell,
the one-process sum to round-off (its association differs).  Gas -> particle
interpolation is local: an owned particle's pieces lie in the widened slab
(:meth:`SlabVoidFraction.check_inside` stops the run with a diagnosis otherwise).

The output and the checkpoints see the one-process gas: before each, the slab gas state
is gathered into the run's full :class:`~granulab.cfd.GasSolver` (the *mirror* gas, never
stepped) with the coupling's clock (:meth:`SlabCoupler.sync_full`); rank 0 writes it
through the single-process code, so a checkpoint is an ordinary one and resumes on any
number of ranks or on one process.

The thermal subsystem's gas sources and ledgers follow the slabs too (:mod:`.thermal`).
The droplet spray flies every droplet on every rank through the whole grid's cell
velocities, gathered once per gas step (:meth:`SlabCoupler.gas_cells`).
"""
from __future__ import annotations

import numpy as np

from ..cfd.grid import AXES
from ..coupling.coupler import CFDDEMCoupler
from ..coupling.voidfraction import VOID_FRACTION_MODELS, VoidFraction
from ..errors import SimulationDiverged
from .cells import MIN_CELLS, CellSlabs
from .decomposition import cell_edge_cuts

#: gas cells each slab is widened by on its cut sides
OVERLAP = 2
#: default work of a gas cell per DEM step in particles' ([parallel] cell_weight)
CELL_WEIGHT = 3.0
#: the coupling's clock, copied between the slab coupler and the full (mirror) one
CLOCK = ("next_gas_step", "gas_steps", "d_mean", "last_substeps")


class SlabOverlapError(SimulationDiverged):
    """An owned particle's void-fraction pieces left its rank's widened gas slab."""


class SlabVoidFraction(VoidFraction):
    """A :class:`VoidFraction` on a rank's widened gas slab (``gas.grid``) whose cell sums
    take the owned rows only (the first ``n_owned()``) and are folded into their owners'
    cells (``gas.fold``: module docstring)."""

    def __init__(self, backend, settings, gas, n_owned, axis: int):
        g = gas.grid
        super().__init__(backend, settings.void_fraction, g.origin, g.spacing, g.shape,
                         eps_min=settings.eps_min)
        self.gas = gas
        self.n_owned = n_owned
        self.axis = int(axis)
        self._smoothed = self.model_id == VOID_FRACTION_MODELS["smoothed"]

    def update(self, x, radius) -> None:
        super().update(x, radius)
        self.check_inside(x, radius)

    def check_inside(self, x, radius) -> None:
        """Every owned particle's pieces inside the widened slab on its cut sides (the
        pieces of a particle outside would be clamped into the slab's edge cells)."""
        n = self.n_owned()
        if not n:
            return
        gas, a, be = self.gas, self.axis, self.be
        c = be.to_host(x[:n, a])
        reach = (np.full(n, gas.grid.spacing[a]) if self._smoothed
                 else (be.to_host(radius[:n]) if self.model_id != 1 else np.zeros(n)))
        slabs, r = gas.slabs, gas.rank
        lo = gas.grid.origin[a]
        hi = lo + gas.grid.shape[a] * gas.grid.spacing[a]
        bad = np.zeros(n, dtype=bool)
        if r > 0:
            bad |= c - reach < lo
        if r < slabs.n_ranks - 1:
            bad |= c + reach >= hi
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise SlabOverlapError(
                f"rank {r}: {int(bad.sum())} owned particle(s) reach out of the gas slab "
                f"[{lo:.6g}, {hi:.6g}] m along {AXES[a]} (its cells and {gas.overlap} "
                f"overlap cells each side), e.g. at {AXES[a]} = {c[k]:.6g} m: a particle "
                "moved more than the overlap since the last neighbour rebuild (dem.skin "
                "larger than the gas cell?)")

    def _owned_share(self, a):
        b = a.copy()
        b[self.n_owned():] = 0.0
        return b

    def _folded(self, cols):
        """(ncell, k) cell sums of this rank's pieces -> the folded sums (module doc)."""
        xp, g = self.be.xp, self.gas.grid
        k = cols.shape[1]
        buf = xp.zeros(k * g.n_padded)
        for j in range(k):
            g.interior(buf[j * g.n_padded:(j + 1) * g.n_padded])[...] = cols[:, j].reshape(g.shape)
        self.gas.fold(buf)
        out = xp.empty_like(cols)
        for j in range(k):
            out[:, j] = g.interior(buf[j * g.n_padded:(j + 1) * g.n_padded]).reshape(-1)
        return out

    def solid_volume(self):
        """(ncell,) volume of the owned particles of every rank per slab cell [m^3]."""
        xp = self.be.xp
        local = xp.bincount(self.cell.ravel(), weights=self._owned_share(self.weight).ravel(),
                            minlength=self.ncell)
        return self._folded(local[:, None])[:, 0]

    def distribute(self, values):
        """(ncell, k): every rank's owned particles' values (N, k) spread to the slab's
        cells with the void-fraction weights, folded."""
        xp = self.be.xp
        share = self._owned_share(self.shares())
        idx = self.cell.ravel()
        out = xp.zeros((self.ncell, values.shape[1]))
        for j in range(values.shape[1]):
            out[:, j] = xp.bincount(idx, weights=(values[:, j:j + 1] * share).ravel(),
                                    minlength=self.ncell)
        return self._folded(out)


class SlabCoupler(CFDDEMCoupler):
    """:class:`CFDDEMCoupler` on this rank's gas slab (module docstring), made from the
    run's one-process coupler ``full`` (on the full gas: the mirror the output reads).

    ``solver``: the :class:`~.domain.DecomposedDEMSolver` (its cuts become the gas
    slabs: it calls :meth:`set_cuts`); ``comm``: the ranks, in slab order."""

    def __init__(self, full: CFDDEMCoupler, solver, comm, overlap: int = OVERLAP,
                 cell_weight: float = CELL_WEIGHT):
        # the settings and the clock of the full coupler; the gas bound at the first cuts
        self.__dict__.update({k: v for k, v in full.__dict__.items()
                              if k not in ("gas", "vf", "fields", "open_volume", "_inv_open",
                                           "_open", "_cell_fields")})
        self.full = full
        self.dem = solver
        self.comm = comm
        self.overlap = int(overlap)
        self.axis = solver.axis
        self.slabs: CellSlabs | None = None
        #: times the gas moved to new slabs (the first placement included)
        self.reslabs = 0
        #: called (old slab gas or None the first time, new slab gas) after each move,
        #: collectively: what else lives on the slab's cells moves with it (the thermal
        #: subsystem's pending account: :mod:`.thermal`)
        self.listeners: list = []
        self.gas = None
        self._cell_fields = None
        #: (gas step, (ncell, 3) cell velocity of the whole grid) for the droplets
        self._global_cells = None
        grid, a = full.gas.grid, solver.axis
        size = comm.Get_size()
        self.min_cells = max(MIN_CELLS, self.overlap + 1)
        if grid.shape[a] < size * self.min_cells:
            from ..cfd.errors import CFDInputError
            raise CFDInputError(f"gas.cells.{AXES[a]}", grid.shape[a],
                                f">= {self.min_cells} cells per rank along the cut axis "
                                f"([parallel] gas = \"slabs\" on {size} ranks)")
        #: a gas cell's work per DEM step in particles' (the cuts balance the sum)
        self.cell_weight = float(cell_weight)
        across = int(np.prod(grid.shape)) // grid.shape[a]
        layer = self.cell_weight * across
        solver.place_cuts = lambda coord: cell_edge_cuts(
            coord, size, grid.origin[a], grid.spacing[a], grid.shape[a], self.min_cells,
            layer_weight=layer)
        solver.localize_by_slab = True
        solver.on_cuts = self.set_cuts
        solver.slab_work = lambda counts: (np.asarray(counts, dtype=np.float64)
                                           + layer * np.diff(self.slabs.bounds))

    # ------------------------------------------------------------------ slabs
    def set_cuts(self, cuts) -> None:
        """Collective: the gas on the slabs of the particle cuts ``cuts`` (cell edges);
        when they changed, the state gathered from the old slabs (or the full gas,
        the first time) and scattered to the new ones."""
        from .slabgas import SlabGasSolver

        full = self.full.gas
        slabs = CellSlabs.from_cuts(full.grid, self.axis, cuts)
        if self.slabs is not None and slabs.bounds == self.slabs.bounds:
            return
        old = self.gas
        state = old.state_dict() if old is not None else full.state_dict()
        gas = SlabGasSolver(full.model, self.be, self.comm, slabs, overlap=self.overlap)
        gas.load_state_dict(state)
        gas.last = old.last if old is not None else full.last
        self.slabs = slabs
        self.reslabs += 1
        self.bind_gas(gas, gas.model.open_fraction)  # the widened slab's block
        for fn in self.listeners:
            fn(old, gas)

    def make_void_fraction(self, g) -> VoidFraction:
        return SlabVoidFraction(self.be, self.settings, self.gas, lambda: self.dem.n_own,
                                self.axis)

    # ------------------------------------------------------------------ mirror
    def sync_full(self) -> None:
        """Collective: the full (mirror) gas and coupler take this rank's slab state,
        gathered: what the output and the checkpoint write."""
        full = self.full
        full.gas.load_state_dict(self.gas.state_dict())
        full.gas.last = self.gas.last
        for k in CLOCK:
            setattr(full, k, getattr(self, k))
        full._cell_fields = None

    def load_from_full(self) -> None:
        """Collective (after a restore into the full coupler): the slab gas and the clock
        from the full gas and coupler."""
        full = self.full
        self.gas.load_state_dict(full.gas.state_dict())
        for k in CLOCK:
            setattr(self, k, getattr(full, k))
        self._cell_fields = self._global_cells = None

    def gas_cells(self):
        """Collective: the one-process :meth:`CFDDEMCoupler.gas_cells` of the whole grid
        (the droplet spray: every rank flies all droplets), from the slabs' velocity and
        gas fraction gathered once per gas step (an allgather of 4 N values)."""
        g = self.gas
        if self._global_cells is None or self._global_cells[0] != g.step_count:
            full, xp = self.full, self.be.xp
            vel = xp.asarray(g.gather(g.vel))
            eps = full.gas.grid.interior(xp.asarray(g.gather(g.eps_old)))
            self._global_cells = (g.step_count, full.fields.velocity(vel, eps))
        grid = self.full.gas.grid
        return (self._global_cells[1].reshape(*grid.shape, 3), np.asarray(grid.origin, float),
                np.asarray(grid.spacing, float))
