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
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .gas import rank_ordered_sum


class ThermalRanks:
    """Wires a :class:`~granulab.subsystems.thermal.ThermalSubsystem` to the ranks."""

    def __init__(self, thermal, comm, solver, local, n_owned: Callable[[], int]):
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
        self.on_mirror(False)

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

    def flush(self) -> None:
        """Collective: book the suspension sprayed since the last thermal update on every
        rank (what the stats row's ``update(0.0)`` does on one process)."""
        self.th.update(0.0)
