"""Replicated gas over MPI ranks: every rank holds the whole gas grid and steps the same
:class:`~granulab.cfd.GasSolver`; the particle -> gas coupling sources (solid volume per
cell for the void fraction, 001 eq (3); cell drag coefficient and momentum source,
001 eq (4)) are summed over the ranks' *owned* particles, so every rank gets the same
gas field, bit for bit.

The sum is an allgather of the per-rank cell arrays added in rank order on every rank
(not an MPI reduction, whose association order the standard leaves to the library): all
ranks add the same numbers in the same order.  Gas -> particle interpolation is local
(owned and ghost rows alike; the ghosts' values are never used).

This is the stepping stone of the issue's plan: runs do not split the cells yet, so the
gas costs the same on every rank (the slabs, their halos and the distributed pressure
solve exist: :mod:`.cells`, :mod:`.pressure`; the rest of the gas step on slabs does
not).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..coupling.voidfraction import VoidFraction


def rank_ordered_sum(comm, local: np.ndarray) -> np.ndarray:
    """sum_r local_r, the same bits on every rank (allgather, added in rank order).

    float64 arrays go through the buffer ``Allgather`` (no pickling: ~30x less latency
    for the distributed solvers' scalar dots, called a few times per iteration)."""
    a = np.ascontiguousarray(local)
    if a.dtype == np.float64 and hasattr(comm, "Allgather"):
        parts = np.empty((comm.Get_size(), *a.shape))
        comm.Allgather(a, parts)
    else:
        parts = comm.allgather(a)
    out = np.array(parts[0], copy=True)
    for p in parts[1:]:
        out += p
    return out


class OwnedVoidFraction(VoidFraction):
    """A :class:`VoidFraction` whose cell sums take only the owned rows (the first
    ``n_owned()``) and add them over the ranks (:func:`rank_ordered_sum`)."""

    def __init__(self, vf: VoidFraction, comm, n_owned: Callable[[], int]):
        self.__dict__.update(vf.__dict__)
        self.comm = comm
        self.n_owned = n_owned

    def _owned(self, a):
        xp = self.be.xp
        b = a.copy()
        b[self.n_owned():] = 0.0
        return xp.asarray(b)

    def solid_volume(self):
        """(ncell,) volume of all ranks' owned particles per cell [m^3]."""
        xp, be = self.be.xp, self.be
        local = xp.bincount(self.cell.ravel(), weights=self._owned(self.weight).ravel(),
                            minlength=self.ncell)
        return xp.asarray(rank_ordered_sum(self.comm, be.to_host(local)))

    def distribute(self, values):
        """(ncell, k): the owned particles' values (N, k) of all ranks spread to cells
        with the void-fraction weights (sum over cells = sum over owned particles)."""
        xp, be = self.be.xp, self.be
        share = self.weight / xp.sum(self.weight, axis=1, keepdims=True)
        share = self._owned(share)
        idx = self.cell.ravel()
        out = xp.zeros((self.ncell, values.shape[1]))
        for k in range(values.shape[1]):
            out[:, k] = xp.bincount(idx, weights=(values[:, k:k + 1] * share).ravel(),
                                    minlength=self.ncell)
        return xp.asarray(rank_ordered_sum(self.comm, be.to_host(out)))
