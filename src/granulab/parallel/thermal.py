"""The thermal subsystem over MPI ranks (``[thermal]``, :mod:`granulab.subsystems.thermal`):
each rank advances the film and particle balances of its *owned* particles; what is
global is reduced over the ranks in rank order (allgathers, :func:`~.gas.rank_ordered_sum`),
so every rank books the same ledgers and holds the same gas sources:

* the heat and vapour each particle gives to the gas go to the cells with the coupling's
  owned-row void-fraction shares, summed over the ranks
  (:meth:`~.gas.OwnedVoidFraction.distribute`), into the replicated pending account;
* the interval's totals (sprayed energy, water and solids, evaporated water, wall heat,
  growth) are summed over the ranks before they are booked; the largest growth (the
  neighbour-list skin watch) is the maximum over the ranks;
* contact conduction: the owned particles' pairs with ghosts need the ghosts'
  temperatures now (refreshed from their owners before each conduction pass), and after a
  layering growth the ghosts' radius, mass and inertia are refreshed for the contacts.

Everything the thermal update reads per particle is a per-particle array of the state,
moved with its particle at every migration: the thermal fields, the spray received, and
the coupling's gas velocity and gas fraction at the particle (``u_gas``, ``eps_p``; the
gas fraction was held by the coupler outside the state until issue 17 and, after each
migration, read another particle's value: the first attempt departed from the
one-process run by 0.28 K in the gas and 3 % in the layer mass).  So each owned
particle is updated with the very numbers of the one-process run; the 2-rank run agrees
with it to round-off (tests/test_parallel_thermal.py).

The stats row's flush of newly sprayed suspension (``update(0.0)``) runs collectively on
the local states before each gather (:meth:`ThermalRanks.flush`), not on rank 0's mirror.

With the gas cells split (``[parallel] gas = "slabs"``, :mod:`.slabcoupling`) the
stepping sees the rank's slab gas: the particles read the slab's temperature and
humidity, their sources go into a pending account on the slab's widened cells (folded
into their owners' cells with the coupling's pieces, the overlap then equal to the
owner's), the slab gas tracks its boundary flows (summed over the ranks).  The output and
the checkpoint see the full gas, its pending account gathered from the slabs and its
boundary flows copied (:meth:`ThermalRanks.sync_full`); a restore goes the other way
(:meth:`ThermalRanks.load_from_full`), and so does a move of the slabs.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .gas import rank_ordered_sum


class ThermalRanks:
    """Wires a :class:`~granulab.subsystems.thermal.ThermalSubsystem` to the ranks."""

    def __init__(self, thermal, comm, solver, local, n_owned: Callable[[], int], slab=None):
        self.th = thermal
        self.comm = comm
        self.solver = solver
        self.local = local
        self.n_owned = n_owned
        self.mirror = thermal.state
        thermal.over_ranks_sum = self.sum
        thermal.over_ranks_max = self.max
        thermal.refresh_ghosts = self.refresh
        solver.mass_changes = bool(thermal.props["growth"])
        #: the gas slabs' coupler (:mod:`.slabcoupling`), else None; the full gas pieces
        #: (gas, coupler, pending account, fluid cells) and this rank's slab ones
        self.slab = slab
        self._full = self._slab_pieces = None
        if slab is not None and thermal.gas is not None:
            self._full = (thermal.gas, thermal.coupler, thermal.bank, thermal._fluid)
            slab.listeners.append(self._moved)
            self._moved(None, slab.gas)
        self.on_mirror(False)

    # ---------------------------------------------------------------- gas slabs
    def _slab_columns(self, gas, cols, to_slab: bool):
        """(ncell, k) columns of interior cell values: global -> ``gas``'s slab
        (``to_slab``) or the slab's -> global (collective)."""
        xp = self.th.be.xp
        src_grid = gas.global_grid if to_slab else gas.grid
        dst_grid = gas.grid if to_slab else gas.global_grid
        out = xp.zeros((int(np.prod(dst_grid.shape)), cols.shape[1]))
        for j in range(cols.shape[1]):
            buf = xp.zeros(src_grid.n_padded)
            src_grid.interior(buf)[...] = cols[:, j].reshape(src_grid.shape)
            moved = gas.scatter(buf) if to_slab else gas.gather(buf)
            out[:, j] = dst_grid.interior(xp.asarray(moved)).reshape(-1)
        return out

    def _moved(self, old, new) -> None:
        """Collective: the gas moved from the slab gas ``old`` (None: from the full gas)
        to ``new``: the pending account scattered to the new layout, the new slab's fluid
        cells, its boundary flows tracked from the old totals."""
        from ..cfd.stencil import FLUID

        th, xp = self.th, self.th.be.xp
        full_gas, _, full_bank, _ = self._full
        bank = full_bank if old is None else self._slab_columns(old, self._slab_pieces[1], False)
        g = new.grid
        fluid = th.be.to_host(new.flags).reshape(g.padded_shape)[1:-1, 1:-1, 1:-1] == FLUID
        src = full_gas if old is None else old
        new.track_scalar_flows(src.scalar_flow_ref["temperature"])
        for k, v in src.scalar_flows.items():
            new.scalar_flows[k][:] = v
        self._slab_pieces = (new, self._slab_columns(new, bank, True),
                             xp.asarray(fluid.ravel().astype(float)))
        if th.gas is not full_gas:  # stepping: on the new slab from now on
            self.full_gas(False)

    def sync_full(self) -> None:
        """Collective: the full gas's pending account gathered from the slabs, its boundary
        flows the slab gas's (what the output and the checkpoint read)."""
        if self._full is None:
            return
        full_gas, _, full_bank, _ = self._full
        gas, bank, _ = self._slab_pieces
        full_bank[...] = self._slab_columns(gas, bank, False)
        for k, v in gas.scalar_flows.items():
            full_gas.scalar_flows[k][:] = v

    def load_from_full(self) -> None:
        """Collective (after a restore into the full pieces): the slab's pending account
        and boundary flows from them."""
        if self._full is not None:
            self._moved(None, self._slab_pieces[0])
            self.on_mirror(False)

    def full_gas(self, yes: bool) -> None:
        """The thermal subsystem on the full gas pieces (``yes``: output, checkpoint,
        restore) or on this rank's slab (stepping)."""
        if self._full is None:
            return
        th = self.th
        if yes:
            th.gas, th.coupler, th.bank, th._fluid = self._full
        else:
            th.gas, th.bank, th._fluid = self._slab_pieces
            th.coupler = self.slab
        th.ncell = int(th.bank.shape[0])

    def sum(self, values: np.ndarray) -> np.ndarray:
        """Collective: sum over the ranks, the same bits on every rank."""
        return rank_ordered_sum(self.comm, np.ascontiguousarray(values, dtype=np.float64))

    def max(self, value: float) -> float:
        """Collective: the largest value over the ranks."""
        return max(self.comm.allgather(float(value)))

    def refresh(self, names) -> None:
        """Collective: the ghosts' arrays ``names`` from their owners."""
        self.solver.exchange_fields(self.local, list(names))

    def on_mirror(self, yes: bool) -> None:
        """Rank 0's output sees the gathered mirror (stats, size distribution; no flush
        there); stepping sees the rank's local state and its owned rows."""
        self.th.state = self.mirror if yes else self.local
        self.th.rows = None if yes else self.n_owned
        self.th.skip_flush = yes
        self.full_gas(yes)

    def flush(self) -> None:
        """Collective: book the suspension sprayed since the last thermal update on every
        rank (what the stats row's ``update(0.0)`` does on one process)."""
        self.th.update(0.0)
