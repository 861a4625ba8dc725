"""The spray models over MPI ranks (``zone``, ``nozzle_zone``, ``raycast``, ``droplets``;
``none`` tracks only): each rank tracks the spray zone and deposits liquid on its *owned*
particles; the global quantities (:mod:`granulab.spray.ranks`) are reduced over the ranks
with every rank adding the same numbers in the same order, so all ranks book the same
liquid ledger, bit for bit:

* sums (the zone model's cross-section of the particles inside the zone, the
  nozzle-zone model's per-level cross-sections, the liquid deposited in a step) are
  allgathers added in rank order (:func:`~.gas.rank_ordered_sum`; an MPI reduction's
  association order is left to the library);
* a ray's first particle (ray caster) is the nearest entry over the ranks, equal
  distances going to the lower particle id (on one process: the lower row; an exact tie
  of two entry distances is the only case the two can differ).

Against the one-process run: the ray caster's deposits are the same numbers (a ray's
mass goes to the same particle); the zone and nozzle-zone models' shares differ by the
round-off of the sums, which run over the ranks' partial sums instead of all rows in
one order (relative 1e-16 a step; tests/test_parallel_spray.py measures it).

The spray-zone passes (``spray_passes`` events) are drained from every rank's owned
rows together (:meth:`SprayRanks.drain`) and written by rank 0 in the one-process order
(exit time, then id).

The discrete droplets (``model = "droplets"``, :mod:`granulab.spray.droplets`): every
rank creates all droplets (the same seeded RNG) and flies them through the replicated
gas among its owned particles, with the sub-step bound of all particles (the count and
largest radius over the ranks, :meth:`RankSums.extent`).  Up to a droplet's first event
anywhere its path is the same on every rank, so the ranks' first events compare exactly
by (sub-step, path parameter): one allgather per step, and every rank keeps the first
over the ranks (:func:`first_droplet_events`; equal parameters: a particle before a wall
before the domain box, then the lowest particle id, as the one-process kernel orders
them).  The owner of the particle hit deposits on it; every rank books the same removal
(position, time, fate, particle id), so the droplet arrays, the ledger, the wall
tallies and the events are the same on every rank, and rank 0 writes the events.
Against the one-process run the droplets meet the same particles where the particle
positions and the gas agree (they differ by the round-off of the force and gas-source
sums: tests/test_parallel_droplets.py measures it).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..spray.tracker import DRAIN_CHECK_EVERY, SLOTS
from .gas import rank_ordered_sum


class RankSums:
    """:class:`granulab.spray.ranks.OneProcess` for one rank of ``comm``: deposits on the
    first ``n_owned()`` rows; sums and first hits over all ranks (module docstring)."""

    collective = True

    def __init__(self, comm, backend, n_owned: Callable[[], int]):
        self.comm = comm
        self.be = backend
        self._n_owned = n_owned

    def n_owned(self, n: int) -> int:
        return min(int(self._n_owned()), n)

    def sum(self, values):
        """Collective: sum over the ranks of ``values`` (k,), the same bits on all."""
        host = np.ascontiguousarray(self.be.to_host(values), dtype=np.float64)
        return self.be.xp.asarray(rank_ordered_sum(self.comm, host))

    def extent(self, n: int, r_max: float) -> tuple[int, float]:
        """Collective: (particle count, largest radius [m]) over the ranks (exact)."""
        parts = self.comm.allgather((int(n), float(r_max)))
        return sum(p[0] for p in parts), max(p[1] for p in parts)

    def first_events(self, records: dict):
        """Collective: this rank's droplet events of the step (:func:`first_droplet_events`
        fields) to the first event of every droplet over the ranks; returns (the winning
        records in slot order, (k,) bool: the record is this rank's)."""
        win, rank = first_droplet_events(self.comm.allgather(records))
        return win, rank == self.comm.Get_rank()

    def first_hits(self, hit, t_hit, pid):
        """Collective: keep the rays whose nearest particle over all ranks is this rank's
        (entry distance, then id); returns (hit (R,) local index or -1, rays that hit
        nothing on any rank)."""
        be, xp = self.be, self.be.xp
        h = be.to_host(hit).astype(np.int64)
        t = be.to_host(t_hit).astype(np.float64)
        p = np.full(h.shape, np.iinfo(np.int64).max, dtype=np.int64)
        if pid is not None and h.size:
            mine = h >= 0
            p[mine] = be.to_host(pid)[h[mine]]
        parts = self.comm.allgather((t, p))
        ts = np.stack([q[0] for q in parts])
        ps = np.stack([q[1] for q in parts])
        best_t = ts.min(axis=0)
        best_p = np.where(ts == best_t[None, :], ps, np.iinfo(np.int64).max).min(axis=0)
        won = (h >= 0) & (t == best_t) & (p == best_p)
        missed = int(np.count_nonzero(~np.isfinite(best_t)))
        return xp.asarray(np.where(won, h, -1)), missed


def first_droplet_events(parts: list[dict]) -> tuple[dict, np.ndarray]:
    """The first event of each droplet over the ranks' records ``parts`` (one dict per
    rank, arrays (k_r,): ``slot`` droplet slot, ``sub`` sub-step, ``s`` path parameter,
    ``fate`` 0 particle / 1 wall / 2 domain exit, ``id`` particle id or wall index (-1),
    plus any per-record payload: ``row``, ``t``, ``x`` (k_r, 3), ...).  The order is the
    one-process kernel's: earlier sub-step, smaller parameter, then fate, then lower id.
    Returns (the winners' records sorted by slot, the rank each came from)."""
    rank = np.concatenate([np.full(len(p["slot"]), r, dtype=np.int64) for r, p in enumerate(parts)])
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    order = np.lexsort((cat["id"], cat["fate"], cat["s"], cat["sub"], cat["slot"]))
    if order.size:
        slot = cat["slot"][order]
        order = order[np.r_[True, slot[1:] != slot[:-1]]]
    return {k: v[order] for k, v in cat.items()}, rank[order]


class SprayRanks:
    """Wires a :class:`~granulab.spray.process.SprayProcess` to the ranks: the process
    steps the rank's local state and its owned rows; the pass drains are collective."""

    def __init__(self, spray_subsystem, comm, backend, local, n_owned: Callable[[], int]):
        self.sub = spray_subsystem
        self.sp = spray_subsystem.spray
        self.comm = comm
        self.rank = comm.Get_rank()
        self.local = local
        self.n_owned = n_owned
        self.mirror = self.sp.state
        self.sp.set_ranks(RankSums(comm, backend, n_owned))
        self.on_mirror(False)
        self.sp.needs_drain = self.needs_drain
        self.sub.drain = self.drain_hook
        self._writing = False

    def on_mirror(self, yes: bool) -> None:
        """The spray (and its tracker) sees the gathered mirror (rank 0's output: stats,
        all rows) or the rank's local state (stepping: its owned rows)."""
        sp = self.sp
        st = self.mirror if yes else self.local
        sp.state = st
        if sp.tracker is not None:
            sp.tracker.state = st
            sp.tracker.rows = None if yes else self.n_owned
        self._writing = yes

    def needs_drain(self) -> bool:
        """Collective: some rank's owned particles have nearly full pass slots (looked
        at every DRAIN_CHECK_EVERY steps on all ranks alike)."""
        t = self.sp.tracker
        if t is None or t._since_check < DRAIN_CHECK_EVERY:
            return False
        t._since_check = 0
        k = self.n_owned()
        mine = bool(k) and int(self.local.be.xp.max(self.local.zone_count[:k])) >= SLOTS - 1
        return any(self.comm.allgather(mine))

    def drain_hook(self) -> None:
        """The subsystem's drain: collective while stepping; a no-op in rank 0's output
        (the passes were drained from all ranks just before the gather: :meth:`drain`)."""
        if not self._writing:
            self.drain()

    def drain(self) -> None:
        """Collective: every rank's completed passes (owned rows) to rank 0's results.h5,
        in exit-time then id order as on one process; the dropped-pass count summed.  The
        removed droplets (the same on every rank) are drained on all, written by rank 0."""
        drops = self.sp.drain_droplet_events()
        t = self.sp.tracker
        if t is not None:
            self._drain_passes(t)
        out = self.sub.ctx.outputs
        if drops is not None and len(drops["t_born"]) and self.rank == 0 and out is not None \
                and out.store is not None:
            out.store.append_events("droplets", {"time": drops["t_removed"], **drops})

    def _drain_passes(self, t) -> None:
        d0 = t.dropped
        table = t.drain()
        parts = self.comm.gather((table, t.dropped - d0), root=0)
        dropped = self.comm.bcast(sum(q[1] for q in parts) if parts is not None else 0, root=0)
        t.dropped = d0 + dropped
        if parts is None:
            return
        rows = {k: np.concatenate([q[0][k] for q in parts]) for k in table}
        order = np.lexsort((rows["pid"], rows["t_out"]))
        rows = {k: v[order] for k, v in rows.items()}
        out = self.sub.ctx.outputs
        store = out.store if out is not None else None
        if len(rows["pid"]) and store is not None:
            store.append_events("spray_passes", {"time": rows["t_out"], **rows})
