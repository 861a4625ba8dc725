"""The DEM over MPI ranks: :class:`DecomposedDEMSolver`, a layer around
:class:`~granulab.dem.solver.DEMSolver` (the kernels and the step are the solver's own).

Each rank holds one :class:`~granulab.dem.state.ParticleState` with its *owned* particles
first (rows ``0 .. n_own-1``) and then its *ghosts*: copies of the particles other ranks
own within the ghost cutoff of this rank's slab (:mod:`.decomposition`), in one block per
source rank, in rank order, marked ``fixed`` so the integrator leaves them alone (forces
on ghosts are computed but never integrated).  Per step (:meth:`exchange_halo`, after the
drift, before the forces) the owners send the ghosts' x, v, omega (and the
:attr:`~DecomposedDEMSolver.halo_fields`: the wet contacts' films, :mod:`.wet`).  At a
rebuild, decided by all ranks together (:meth:`needs_rebuild`), :meth:`rebuild_neighbors`

1. takes each contact pair's history (tangential / rolling springs, contact flag, liquid
   bridge) from the rank owning its lower-id particle, oriented from lower to higher id
   (the half list keeps a pair's springs in its owner's slot, antisymmetric under
   swapping i, j: :mod:`granulab.dem.neighbors`; a bridge's two shares are swapped
   instead, :func:`orient`);
2. rebalances the slab cuts at count quantiles when the imbalance exceeds the threshold;
3. migrates every owned particle (all its per-particle arrays, wall springs included) to
   the rank whose slab holds it, and sends each pair record to the new owners of both
   particles;
4. sends the new ghosts, installs owned + ghost rows with the carried pair records as the
   "old" contact list and lets the solver rebuild the list, which carries the history of
   every pair that is still a candidate.

Particle count, mass and liquid are conserved exactly by construction (rows are moved,
never recomputed); the count is checked at every rebuild, and with ``check=True`` every
particle's id and mass against the start (the mass against the rows it migrated with
when a layering growth changes it) and its liquid against the rows it migrated with (a
spray or drying changes it between rebuilds), by id, to the bit.
"""
from __future__ import annotations

import logging
import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..coupling.coupler import number_mean_diameter
from ..dem.contact.liquid_bridge import LB_MA, LB_MB
from ..dem.solver import DEMSolver
from ..dem.state import ParticleState
from .decomposition import ghost_mask, imbalance, owner_rank, quantile_cuts

log = logging.getLogger(__name__)

Rows = dict  # name -> host array with the particle index first


@dataclass
class FlowEdit:
    """The particles a pour / outlet step removes and adds (the same ``removed`` and
    ``new`` on every rank): ``gone`` (n_own,) bool, this rank's owned rows removed;
    ``removed`` (k,) int64, the ids removed on all ranks; ``new`` the new particles'
    rows (:meth:`~granulab.dem.state.ParticleState.new_rows`, every array) or None."""

    gone: np.ndarray
    removed: np.ndarray
    new: Rows | None = None


def take(rows: Rows, idx) -> Rows:
    """The rows ``idx`` (index array or bool mask) of every array."""
    return {k: v[idx] for k, v in rows.items()}


def concat(parts: list[Rows]) -> Rows:
    """Rows of several blocks, in order."""
    keys = parts[0].keys()
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def orient(hist: np.ndarray, flip: np.ndarray, lb_col: int = -1) -> np.ndarray:
    """History rows (M, H) with the roles of the two particles swapped where ``flip`` (M,)
    bool: the springs negated (antisymmetric, :mod:`granulab.dem.neighbors`) and, with
    liquid bridges (block from column ``lb_col``; -1 without), the bridge's two shares
    exchanged (m_a the owner's, m_b the partner's) and its other columns (state, impact
    speed, age) kept, as the neighbour-list rebuild does when two particles swap order."""
    out = hist * np.where(flip, -1.0, 1.0)[:, None]
    if lb_col >= 0 and out.shape[0]:
        out[:, lb_col:] = hist[:, lb_col:]
        out[flip, lb_col + LB_MA] = hist[flip, lb_col + LB_MB]
        out[flip, lb_col + LB_MB] = hist[flip, lb_col + LB_MA]
    return out


def pair_records(start, j, hist, touch, pid, responsible, coord, lb_col: int = -1):
    """The contact pairs with history (touch flag set or a spring non-zero) whose lower-id
    particle is ``responsible`` (bool per local index), keyed by particle ids:
    dict pa < pb (int64), hist (M, H) oriented from pa to pb (:func:`orient`; ``lb_col``
    the liquid bridge block's first column, -1 without), touch (M,) int8, and ca, cb
    the two particles' coordinates along the cut axis ``coord`` (n,) [m] (which rank
    owns them after the cuts)."""
    n = pid.shape[0]
    owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(start))
    j = j.astype(np.int64)
    keep = (touch != 0) | np.any(hist != 0.0, axis=1)
    a, b = owner[keep], j[keep]
    swap = pid[a] > pid[b]
    lower = np.where(swap, b, a)
    sel = responsible[lower]
    lo, hi = np.where(swap, b, a)[sel], np.where(swap, a, b)[sel]
    return {"pa": pid[lo], "pb": pid[hi], "hist": orient(hist[keep][sel], swap[sel], lb_col),
            "touch": touch[keep][sel], "ca": coord[lo], "cb": coord[hi]}


def empty_records(width: int) -> dict:
    return {"pa": np.zeros(0, np.int64), "pb": np.zeros(0, np.int64),
            "hist": np.zeros((0, width)), "touch": np.zeros(0, np.int8),
            "ca": np.zeros(0), "cb": np.zeros(0)}


def records_to_csr(rec: dict, pid: np.ndarray, lb_col: int = -1):
    """Half CSR list (start (n+1,), j (M,) int32 > owner, hist (M, H), touch (M,)) in the
    local indices of ``pid`` (n,) of the records whose two particles are both present;
    re-oriented (:func:`orient`: springs negated, bridge shares swapped) where the lower
    local index holds the higher id."""
    n = pid.shape[0]
    sorter = np.argsort(pid, kind="stable")
    sp = pid[sorter]

    def local(p):
        k = np.minimum(np.searchsorted(sp, p), max(n - 1, 0))
        ok = (sp[k] == p) if n else np.zeros(p.shape, bool)
        return sorter[k] if n else k, ok

    la, oka = local(rec["pa"])
    lb, okb = local(rec["pb"])
    ok = oka & okb
    la, lb = la[ok], lb[ok]
    o, q = np.minimum(la, lb), np.maximum(la, lb)
    order = np.lexsort((q, o))
    start = np.zeros(n + 1, dtype=np.int64)
    start[1:] = np.cumsum(np.bincount(o, minlength=n))
    return (start, q[order].astype(np.int32), orient(rec["hist"][ok], la > lb, lb_col)[order],
            rec["touch"][ok][order].astype(np.int8))


class DecomposedDEMSolver(DEMSolver):
    """:class:`DEMSolver` on a slab of the particles (module docstring).

    comm: an mpi4py communicator (only its lower-case object collectives are used, and
    Isend/Irecv for the ghosts; the reductions are allgathers: a handful of numbers per
    rank); axis: 0, 1, 2, the cut axis; rebalance: imbalance
    (max/mean - 1) above which the cuts move to the current count quantiles; check:
    assert at every rebuild that each particle is owned once with its mass and liquid of
    the start, by id, to the bit (an allgather of the owned arrays: debugging and tests).
    """

    def __init__(self, model, backend, comm, axis: int = 2, rebalance: float = 0.1,
                 check: bool = False):
        super().__init__(model, backend)
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.axis = int(axis)
        self.rebalance = float(rebalance)
        self.check = bool(check)
        self.cuts: np.ndarray | None = None
        self.n_own = 0
        self.cutoff = 0.0
        self._send: dict[int, np.ndarray] = {}   # peer -> local owned indices it needs
        self._recv: dict[int, slice] = {}        # peer -> its ghost rows here
        self._pending = None                     # pair records of the initial state
        self._ref = None  # (N, ids, masses, liquids by id) at the start, for the checks
        #: wall seconds in the ghost exchange and in rebuilds (migration + list build)
        self.timers = {"halo": 0.0, "migration": 0.0}
        #: cut placements (the first included) and owned particles sent to another rank
        self.rebalances = 0
        self.migrated = 0
        #: the particles' masses change during the run (the thermal subsystem's layering
        #: growth): the check compares them with the migrated rows, not the start
        self.mass_changes = False
        #: particles poured in and removed by outlets (:meth:`rebuild_neighbors` ``edit``),
        #: over all ranks, since this process started (the run's totals, restored on a
        #: resume: :meth:`.flow.FlowRanks.totals`)
        self.inserted = 0
        self.removed = 0
        #: the liquid bridge block's first history column (-1: none; set by :meth:`localize`)
        self.lb_col = -1
        #: more per-particle (N,) float64 arrays the owners send their ghosts every step with
        #: x, v, omega (the wet contacts: the film ``liquid``, ``wetted_fraction``)
        self.halo_fields: tuple[str, ...] = ()
        #: the wet contacts' per-step work around the force pass (:mod:`.wet`), or None
        self.wet_ranks = None
        #: (all ranks' owned coordinates along the axis (N,)) -> the slab cuts
        #: (size + 1,) [m]: the count quantiles, or (the gas cells split too,
        #: :mod:`.slabcoupling`) the quantiles moved to the gas cells' edges
        self.place_cuts = lambda coord: quantile_cuts(coord, self.size)
        #: :meth:`localize` places the particles in slabs at once (cuts from
        #: :attr:`place_cuts` of the full state's coordinates) instead of even blocks of
        #: ids: every owned particle is then in its slab before the first rebuild (the
        #: gas cells split too need the particles' deposits in their own slab)
        self.localize_by_slab = False
        #: called with the new cuts (collectively, every rank) whenever they change
        self.on_cuts = None
        #: (owned counts per rank (size,)) -> the work per rank whose imbalance moves the
        #: cuts (default: the counts; the gas slabs add their cells' work)
        self.slab_work = lambda counts: counts

    # ------------------------------------------------------------------ setup
    def localize(self, full: ParticleState, into: ParticleState | None = None) -> ParticleState:
        """This rank's local state from the replicated ``full`` one: an even block of
        the particles (in ``full``'s row order) as owned, no ghosts, the contact list
        marked for rebuild (the next step's rebuild places the slab cuts at the count
        quantiles and moves the particles to their slabs) and, as pair records, the
        contact history of the pairs whose lower-id particle is in the block.

        ``into``: an existing local state to reload in place (its contact-rebuild count
        kept), as at every checkpoint of a decomposed run and at a resume: the local
        layout is then a function of ``full`` alone, so a run resumed from a checkpoint
        takes the same steps, bit for bit, as the run that wrote it went on to take
        (:class:`~granulab.parallel.simulation.ParallelSimulation`).  Collective only in
        that every rank must call it (no communication here)."""
        host = full.to_host()
        names = full.particle_array_names()
        n = full.n
        cuts = None
        if self.localize_by_slab:
            cuts = self.place_cuts(host["x"][:, self.axis])
            block = owner_rank(host["x"][:, self.axis], cuts) == self.rank
        else:
            lo, hi = (n * self.rank) // self.size, (n * (self.rank + 1)) // self.size
            block = np.zeros(n, dtype=bool)
            block[lo:hi] = True
        rows = take({k: host[k] for k in names}, block)
        self.lb_col = full.contacts.lb_col
        self._pending = pair_records(host["nl_start"], host["nl_j"], host["nl_hist"],
                                     host["nl_touch"], host["pid"], block, host["x"][:, self.axis],
                                     self.lb_col)
        if into is None:
            local = ParticleState(self.be, 0, full.n_walls, full.H, full.contacts.skin,
                                  resort_every=0, mesh=full.slot_tri.shape[1] > 0,
                                  reach=full.contacts.reach)
            local._extra = dict(full._extra)
            local.contacts.lb_col = self.lb_col
            rebuilds = 0
        else:
            local = into
            rebuilds = into.contacts.rebuilds
        self._set_cuts(cuts)
        self._send, self._recv = {}, {}
        self._load(local, rows, empty_records(full.H), full.time, full.step_count)
        local.contacts.rebuilds = rebuilds
        self.n_own = int(np.count_nonzero(block))
        order = np.argsort(host["pid"], kind="stable")
        self._ref = (n, host["pid"][order], host["mass"][order], host["liquid"][order])
        return local

    def _set_cuts(self, cuts) -> None:
        """New slab cuts (None: not placed yet), :attr:`on_cuts` told when they change."""
        changed = (cuts is not None and (self.cuts is None or not np.array_equal(cuts, self.cuts)))
        self.cuts = cuts
        if changed and self.on_cuts is not None:
            self.on_cuts(cuts)

    def _load(self, state: ParticleState, rows: Rows, rec: dict, time: float, step: int) -> None:
        start, j, hist, touch = records_to_csr(rec, rows["pid"], self.lb_col)
        d = dict(rows)
        d.update(nl_start=start, nl_j=j, nl_hist=hist, nl_touch=touch, nl_x_ref=rows["x"].copy())
        state.load_host(d, time, step, contacts_valid=False)

    # ------------------------------------------------------------------ per step
    def exchange_halo(self, state: ParticleState) -> None:
        """Owners send x, v, omega (and the :attr:`halo_fields`) of the particles that are
        ghosts elsewhere."""
        if not self._send and not self._recv:
            return
        from mpi4py import MPI

        t0 = _time.perf_counter()
        be, xp = self.be, self.be.xp
        x, v, w = be.to_host(state.x), be.to_host(state.v), be.to_host(state.w)
        extra = [be.to_host(getattr(state, k)) for k in self.halo_fields]
        width = 9 + len(extra)
        reqs, bufs = [], {}
        for r, sl in self._recv.items():
            bufs[r] = np.empty((sl.stop - sl.start, width))
            reqs.append(self.comm.Irecv(bufs[r], source=r, tag=11))
        sends = []
        for r, idx in self._send.items():
            b = np.ascontiguousarray(np.concatenate([x[idx], v[idx], w[idx]]
                                                    + [a[idx][:, None] for a in extra], axis=1))
            sends.append(b)
            reqs.append(self.comm.Isend(b, dest=r, tag=11))
        MPI.Request.Waitall(reqs)
        for r, sl in self._recv.items():
            b = bufs[r]
            state.x[sl] = xp.asarray(b[:, 0:3])
            state.v[sl] = xp.asarray(b[:, 3:6])
            state.w[sl] = xp.asarray(b[:, 6:9])
            for c, k in enumerate(self.halo_fields):
                getattr(state, k)[sl] = xp.asarray(b[:, 9 + c])
        self.timers["halo"] += _time.perf_counter() - t0

    def compute_forces(self, state: ParticleState, dt: float, time: float | None = None) -> None:
        """The solver's force pass, with the wet contacts' per-step work around it
        (:class:`~.wet.WetRanks`: collective)."""
        wet = self.wet_ranks
        pre = wet.before_forces(state, dt) if wet is not None else None
        super().compute_forces(state, dt, time)
        if wet is not None:
            wet.after_forces(state, pre)

    def own_rows(self, state: ParticleState) -> int:
        """The owned rows: they move liquid to and from the wall film cells (a ghost's wall
        bridges are its owner's, :mod:`.wet`), and a pair with a ghost counts in the
        CT_NOW contact tallies only where the owned particle has the lower id (the rule
        of :func:`pair_records`: each pair once over the ranks)."""
        return min(self.n_own, state.n)

    def mean_diameter(self, state: ParticleState, exact: bool) -> float | None:
        """Collective: the number-mean diameter [m] of every rank's owned particles
        (:func:`~granulab.coupling.coupler.number_mean_diameter`), None when no rank owns
        one; the same value on every rank: of the radii allgathered and sorted by id, so
        the one-process value of the particles in id order (the rows at the start; the
        ``exact`` mean does not depend on the order).  Where the coupling takes its <d>
        (:meth:`~granulab.coupling.coupler.CFDDEMCoupler._ensure_mean_diameter`)."""
        be, k = self.be, min(self.n_own, state.n)
        parts = self.comm.allgather((be.to_host(state.pid)[:k], be.to_host(state.radius)[:k]))
        pid = np.concatenate([p[0] for p in parts])
        radius = np.concatenate([p[1] for p in parts])[np.argsort(pid, kind="stable")]
        return number_mean_diameter(np, radius, exact)

    def exchange_fields(self, state: ParticleState, names) -> None:
        """Collective: the owners send the per-particle arrays ``names`` (float64, any
        trailing shape) of the particles that are ghosts elsewhere, as
        :meth:`exchange_halo` does x, v, omega (the thermal subsystem: temperatures
        before the conduction, sizes after a growth)."""
        if not self._send and not self._recv:
            return
        from mpi4py import MPI

        t0 = _time.perf_counter()
        be, xp = self.be, self.be.xp
        arrays = [be.to_host(getattr(state, k)) for k in names]
        width = [int(np.prod(a.shape[1:])) for a in arrays]
        reqs, bufs = [], {}
        for r, sl in self._recv.items():
            bufs[r] = np.empty((sl.stop - sl.start, sum(width)))
            reqs.append(self.comm.Irecv(bufs[r], source=r, tag=12))
        sends = []
        for r, idx in self._send.items():
            b = np.ascontiguousarray(np.concatenate(
                [a[idx].reshape(len(idx), -1).astype(np.float64) for a in arrays], axis=1))
            sends.append(b)
            reqs.append(self.comm.Isend(b, dest=r, tag=12))
        MPI.Request.Waitall(reqs)
        for k, a in zip(names, arrays):
            dev = getattr(state, k)
            off = sum(width[:names.index(k)])
            w = width[names.index(k)]
            for r, sl in self._recv.items():
                dev[sl] = xp.asarray(bufs[r][:, off:off + w].reshape((sl.stop - sl.start,) + a.shape[1:]))
        self.timers["halo"] += _time.perf_counter() - t0

    def needs_rebuild(self, state: ParticleState) -> bool:
        """All ranks rebuild together when any owned particle moved more than skin/2."""
        nl = state.contacts
        mine = not nl.valid
        if not mine and self.n_own:
            mine = float(nl._disp2[:self.n_own].max()) > (0.5 * nl.skin) ** 2
        return any(self.comm.allgather(bool(mine)))

    # ------------------------------------------------------------------ rebuild
    def rebuild_neighbors(self, state: ParticleState, edit: FlowEdit | None = None) -> None:
        """Migrate, rebalance, new ghosts, then the solver's own rebuild (module doc).

        ``edit``: the pour / outlet changes of this step (:class:`FlowEdit`, collective:
        every rank passes one): its removed owned rows are dropped and the new particles
        join the rows of the rank whose slab holds them before the migration, so the
        ghosts of a removed particle are gone on every rank after this call and the new
        particles have their ghosts; the conservation check counts them."""
        t0 = _time.perf_counter()
        comm, size, rank, be = self.comm, self.size, self.rank, self.be
        names = state.particle_array_names()
        host = {k: be.to_host(getattr(state, k)) for k in names}
        n, n_own = state.n, self.n_own
        nl = state.contacts
        responsible = np.arange(n) < n_own
        rec = pair_records(be.to_host(nl.start), be.to_host(nl.j), be.to_host(nl.hist),
                           be.to_host(nl.touch), host["pid"], responsible, host["x"][:, self.axis],
                           self.lb_col)
        own = take(host, slice(0, n_own))
        if edit is not None:
            own = self._apply_edit(own, edit)
        r_max = max(comm.allgather(float(own["radius"].max()) if n_own else 0.0))
        self.cutoff = 2.0 * r_max + self.reach + nl.skin
        ax = self.axis
        coord = own["x"][:, ax]
        if self._pending is not None:  # (every rank: they all localized together)
            rec = {k: np.concatenate([rec[k], v]) for k, v in self._refreshed_pending(own, coord).items()}
            self._pending = None
        # 2. rebalance
        first = rebalance = self.cuts is None
        if not rebalance:
            counts = np.sum(comm.allgather(np.bincount(owner_rank(coord, self.cuts), minlength=size)), axis=0)
            rebalance = imbalance(self.slab_work(counts)) > self.rebalance
        if rebalance:
            self._set_cuts(self.place_cuts(np.concatenate(comm.allgather(coord))))
            self.rebalances += 1
        cuts = self.cuts
        # 3. migration of the owned rows and of the pair records
        dest = owner_rank(coord, cuts)
        if not first:  # the first rebuild distributes the initial blocks: not migration
            self.migrated += int(np.count_nonzero(dest != rank))
        got = comm.alltoall([take(own, dest == r) for r in range(size)])
        new_own = concat(got)
        # locality: owned rows in coarse-cell order (ghost cutoff cells, z slowest)
        cell = np.floor(new_own["x"] / max(self.cutoff, 1e-300)).astype(np.int64)
        new_own = take(new_own, np.lexsort((cell[:, 0], cell[:, 1], cell[:, 2])))
        # a ghost's x is its owner's, bit for bit: both sides agree on its new owner
        da, db = owner_rank(rec["ca"], cuts), owner_rank(rec["cb"], cuts)
        rgot = comm.alltoall([take(rec, (da == r) | (db == r)) for r in range(size)])
        rec_new = concat(rgot)
        # 4. ghosts from the new owners, one block per source rank
        c_new = new_own["x"][:, ax]
        mine = np.full(c_new.shape[0], rank, dtype=np.int64)
        self._send = {}
        gsend = []
        for r in range(size):
            idx = (np.nonzero(ghost_mask(c_new, mine, cuts, r, self.cutoff))[0] if r != rank
                   else np.zeros(0, np.int64))
            if idx.size:
                self._send[r] = idx
            gsend.append(take(new_own, idx))
        ggot = comm.alltoall(gsend)
        n_own_new = new_own["pid"].shape[0]
        self._recv = {}
        off = n_own_new
        for r in range(size):
            k = ggot[r]["pid"].shape[0] if r != rank else 0
            if k:
                self._recv[r] = slice(off, off + k)
                off += k
        rows = concat([new_own] + [ggot[r] for r in range(size) if r in self._recv])
        rows["fixed"] = rows["fixed"].copy()
        rows["fixed"][n_own_new:] = 1
        rebuilds = nl.rebuilds
        self._load(state, rows, rec_new, state.time, state.step_count)
        nl.rebuilds = rebuilds
        self.n_own = n_own_new
        self._check_conservation(new_own, own)
        super().rebuild_neighbors(state)
        self.timers["migration"] += _time.perf_counter() - t0

    def _apply_edit(self, own: Rows, edit: FlowEdit) -> Rows:
        """The owned rows less the removed ones, plus the new particles in this rank's
        slab (all on rank 0 before the first cuts: the migration places them); the
        reference of the conservation check (count, ids, masses, liquids) updated by the
        removed ids and the new rows (the same on every rank)."""
        own = take(own, ~edit.gone)
        new = edit.new
        k = 0 if new is None else int(new["pid"].shape[0])
        if k:
            mine = (owner_rank(new["x"][:, self.axis], self.cuts) == self.rank if self.cuts is not None
                    else np.full(k, self.rank == 0))
            own = concat([own, take(new, mine)])
        n0, pid0, mass0, liquid0 = self._ref
        keep = ~np.isin(pid0, edit.removed)
        if k:
            pid1 = np.concatenate([pid0[keep], new["pid"]])
            order = np.argsort(pid1, kind="stable")
            self._ref = (n0 - int(edit.removed.shape[0]) + k, pid1[order],
                         np.concatenate([mass0[keep], new["mass"]])[order],
                         np.concatenate([liquid0[keep], new["liquid"]])[order])
        else:
            self._ref = (n0 - int(edit.removed.shape[0]), pid0[keep], mass0[keep], liquid0[keep])
        if self._ref[0] != self._ref[1].shape[0]:
            raise AssertionError(f"pour/outlets: {self._ref[1].shape[0]} particle ids for a count "
                                 f"of {self._ref[0]} (removed ids not all present)")
        self.inserted += k
        self.removed += int(edit.removed.shape[0])
        return own

    def _refreshed_pending(self, own: Rows, coord: np.ndarray) -> dict:
        """Collective: the pair records taken at :meth:`localize`, their two particles'
        coordinates ``ca``, ``cb`` set to where the particles are now.  The records go to
        the ranks whose slabs hold those coordinates; the ones of the localized state
        may be a drift step old (a localize at a checkpoint, the rebuild after the next
        step's drift), and a particle that crossed a cut in that step would otherwise
        send its pairs' history to the wrong rank (an allgather of the owned ids and
        coordinates, once per localize)."""
        rec = dict(self._pending)
        pids = np.concatenate(self.comm.allgather(own["pid"]))
        cs = np.concatenate(self.comm.allgather(np.ascontiguousarray(coord)))
        order = np.argsort(pids, kind="stable")
        sp, sc = pids[order], cs[order]
        present = np.isin(rec["pa"], sp) & np.isin(rec["pb"], sp)  # an outlet removed some
        if not present.all():
            rec = take(rec, present)
        if rec["pa"].size:
            rec["ca"] = sc[np.searchsorted(sp, rec["pa"])]
            rec["cb"] = sc[np.searchsorted(sp, rec["pb"])]
        return rec

    def _check_conservation(self, own: Rows, before: Rows) -> None:
        """Every rebuild: the owned counts add up to the particles at the start.  With
        ``check``: every particle is owned exactly once (the ids of the start), with its
        own liquid (film, and with liquid bridges the liquid in its bridges) of just
        before this rebuild (``before``: the owned rows it migrated; a
        spray adds liquid and drying removes it between rebuilds, the migration must
        not) and its mass of the start (of just before the rebuild with
        :attr:`mass_changes`: a layering growth), by id, to the bit
        (allgathers of the owned ids, masses, liquids), so the totals are conserved
        exactly (reported as math.fsum)."""
        n0, pid0, _mass0, _liquid0 = self._ref
        n = sum(self.comm.allgather(int(own["pid"].shape[0])))
        if n != n0:
            raise AssertionError(f"decomposition lost particles: {n} owned in all, {n0} at the start"
                                 + (f" + {self.inserted} poured - {self.removed} removed"
                                    if self.inserted or self.removed else ""))
        if not self.check:
            return

        def by_id(rows):
            pids = np.concatenate(self.comm.allgather(rows["pid"]))
            order = np.argsort(pids, kind="stable")
            liquid = np.concatenate(self.comm.allgather(rows["liquid"]))[order]
            if "bridge_liquid" in rows:  # the liquid in its bridges travels with it too
                held = np.concatenate(self.comm.allgather(rows["bridge_liquid"]))[order]
                liquid = np.stack([liquid, held], axis=1)
            return pids[order], np.concatenate(self.comm.allgather(rows["mass"]))[order], liquid

        pids, mass, liquid = by_id(own)
        _, mass1, liquid1 = by_id(before)
        if not self.mass_changes:
            mass1 = _mass0  # the particles' masses are those of the start
        bad = []
        if not np.array_equal(pids, pid0):
            bad.append("the owned particle ids are not those of the start, each once")
        elif not np.array_equal(mass, mass1):
            bad.append(f"total mass {math.fsum(mass)!r} kg, {math.fsum(mass1)!r} kg "
                       f"{'before the migration' if self.mass_changes else 'at the start'} "
                       f"({int(np.count_nonzero(mass != mass1))} particle(s) changed)")
        elif not np.array_equal(liquid, liquid1):
            bad.append(f"total liquid {math.fsum(liquid.ravel())!r} kg, {math.fsum(liquid1.ravel())!r} "
                       f"kg before the migration (films and bridges; "
                       f"{int(np.count_nonzero(np.any((liquid != liquid1).reshape(len(pids), -1), axis=1)))}"
                       " particle(s) changed)")
        if bad:
            raise AssertionError("decomposition broke conservation: " + "; ".join(bad))

    # ------------------------------------------------------------------ gather
    def gather(self, state: ParticleState, root: int = 0, everywhere: bool = False):
        """Collective: (rows of all owned particles sorted by id, pair records of every
        pair with history) on ``root`` (on every rank with ``everywhere``: an
        allgather); (None, None) elsewhere."""
        be = self.be
        names = state.particle_array_names()
        own = {k: be.to_host(getattr(state, k))[:self.n_own] for k in names}
        nl = state.contacts
        responsible = np.arange(state.n) < self.n_own
        pid = be.to_host(state.pid)
        rec = pair_records(be.to_host(nl.start), be.to_host(nl.j), be.to_host(nl.hist),
                           be.to_host(nl.touch), pid, responsible,
                           be.to_host(state.x)[:, self.axis], self.lb_col)
        parts = (self.comm.allgather((own, rec)) if everywhere
                 else self.comm.gather((own, rec), root=root))
        if parts is None:
            return None, None
        rows = concat([p[0] for p in parts])
        rows = take(rows, np.argsort(rows["pid"], kind="stable"))
        return rows, concat([p[1] for p in parts])
