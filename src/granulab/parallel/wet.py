"""Wet contacts over MPI ranks (``[dem] cohesion = "liquid_bridge"``, ``restitution_wet``;
:mod:`granulab.subsystems.wet`, :mod:`granulab.dem.bridges`, :mod:`granulab.dem.wall_film`).

A pair straddling a cut is evaluated on both ranks, each for its owned particle (the
slot owner there: owned rows come before the ghosts), with the same inputs: the owners
send their ghosts the film ``liquid`` (the partner's film thickness h_j and share m_b,
001 eqs (18)-(19)) and ``wetted_fraction`` (000's e(phi)) with x, v, omega every step
(:attr:`~.domain.DecomposedDEMSolver.halo_fields`).  :func:`~granulab.dem.bridges.
bridge_update` is symmetric under swapping the two particles (the shares swap, the
forces change sign), so both ranks form and rupture the bridge at the same step with the
same masses, and each books only its owned particle's film: a ghost's film change is
thrown away (its owner made it), so every share is booked exactly once.  (The one
asymmetric input: the gap s = d - r_i - r_j, rounded differently for r_i != r_j; a
decision flipped by that ulp is detected below and stops the run.)  Per force pass
(:class:`WetRanks`, around :meth:`~.domain.DecomposedDEMSolver.compute_forces`):

* the exchange pass scales a particle's shares of the bridges formed in one step down to
  its film when they exceed it; a ghost's scale is computed from the partners present on
  this rank only, so after the pass each rank sends the owned particles' shares of the
  bridges formed across the cut this step to the partner's rank, which puts them in its
  slot (m_b): both copies of the bridge then hold the same two shares.  The sets of
  bridges formed across the cut must agree on both sides (else an AssertionError);
* the wall film cells ``wall_film (K,)`` are one array on every rank: the cell pass books
  only the owned rows' wall bridges (:meth:`~.domain.DecomposedDEMSolver.own_rows`),
  and the changed cells are allgathered: a cell one rank changed takes that rank's value,
  a cell several changed takes the sum of their changes in rank order, so every rank
  holds the same cells, bit for bit;
* the wet tallies (formations, ruptures, lifetimes, impact speeds, intact bridges and
  their forces: :data:`~granulab.dem.bridges.WET_WIDTH`) go to the slot owner: a pair
  across the cut would be counted on both ranks.  The rank whose owned particle has the
  higher id evaluates those slots once more on copies of their pre-step history
  (:func:`cut_pair_tally_body`: the very same :func:`~granulab.dem.contact_point.
  pair_bridge`, so the same numbers) and subtracts them from its particle, so the pair
  is counted once, on the lower id (the rank that carries its record at rebuilds).

Outlets (:class:`~.flow.FlowRanks`) release the removed particles' bridges on every rank
(:meth:`WetRanks.release`): each rank returns the shares of its owned kept partners and,
for its owned removed particles, their wall shares to the cells (the cells then merged as
above); the removed shares are summed over the ranks in rank order.  Everything else
that is per particle (``bridge_liquid``, ``wet_tally``, ``wetted_fraction``) migrates
with its particle, and the pair records carry the bridge block with its two shares
swapped when the orientation flips (:func:`~.domain.orient`).
"""
from __future__ import annotations

import numpy as np

from ..backend import kernel
from ..dem.bridges import WET_WIDTH
from ..dem.contact.liquid_bridge import LB_MA, LB_MB, LB_NEW, LB_STATE
from ..dem.contact_point import pair_bridge
from ..dem.wall_film import release_removed_bridges


@kernel
def cut_pair_tally_body(q, x, v, w, radius, mat, liquid, wet, hist, c, pp, dt):
    """The wet tallies one pair slot adds to its owner in a force pass: pair q's owner
    in row 2q, its partner in row 2q+1 of copies x, v, w (2Q, 3), radius (2Q,), mat
    (2Q,) int32, film liquid (2Q,) [kg] of the pass's inputs, hist (Q, H) a copy of the
    slot's history before the pass (bridge block at column c), pp the pair table, dt
    [s]; the slot's tallies are added to wet[2q] (2Q, WET_WIDTH), zero before."""
    i = 2 * q
    j = i + 1
    pair_bridge(i, j, q, x, v, w, radius, mat, liquid, wet, hist, c, pp, x[i, 0], x[i, 1],
                x[i, 2], radius[i], mat[i], v[i, 0], v[i, 1], v[i, 2], w[i, 0], w[i, 1],
                w[i, 2], dt)


def pair_slots(start: np.ndarray, n: int) -> np.ndarray:
    """(M,) the owner row of every slot of a half CSR list (start (n+1,))."""
    return np.repeat(np.arange(n, dtype=np.int64), np.diff(start))


def merge_cells(film0: np.ndarray, parts: list) -> np.ndarray:
    """The wall film cells (K,) [kg] after every rank changed its copy of ``film0``:
    ``parts`` the ranks' (cell indices, new values), in rank order.  A cell one rank
    changed takes that value; a cell several changed, film0 plus their changes in rank
    order (the same bits on every rank)."""
    film = film0.copy()
    if not parts:
        return film
    idx = np.concatenate([p[0] for p in parts])
    times = np.bincount(idx, minlength=film0.shape[0])
    for k, val in parts:
        one = times[k] == 1
        film[k[one]] = val[one]
    shared = times > 1
    if shared.any():
        film[shared] = film0[shared]
        for k, val in parts:
            s = shared[k]
            film[k[s]] += val[s] - film0[k[s]]
    return film


class WetRanks:
    """Wires the ``wet`` subsystem to the ranks (module docstring): the ghosts' film and
    wetted fraction refreshed with the halo; with liquid bridges the per-pass work
    around the force pass and the rank-aware outlet release.

    wet: the :class:`~granulab.subsystems.wet.WetSubsystem`; solver: the
    :class:`~.domain.DecomposedDEMSolver`; original: the one-process solver it replaces
    (its ``wall_film`` array, read by the liquid ledger and checkpointed, is shared)."""

    def __init__(self, wet, comm, solver, original):
        self.sub = wet
        self.comm = comm
        self.solver = solver
        self.bridges = bool(wet.bridges)
        fields = []
        if self.bridges:
            fields.append("liquid")
        if wet.restitution:
            fields.append("wetted_fraction")
        solver.halo_fields = tuple(fields)
        if self.bridges:
            solver.wall_film = original.wall_film
            solver.wet_ranks = self
        #: bridges formed across a cut and slots re-evaluated for the tallies (diagnostics)
        self.cut_formed = 0
        self.cut_tallied = 0

    def info(self) -> dict:
        """This rank's counters for ``parallel.json``."""
        return {"cut_bridges_formed": self.cut_formed, "cut_slots_retallied": self.cut_tallied}

    # ------------------------------------------------------------------ per force pass
    def before_forces(self, state, dt: float):
        """Before the force pass: the wall film cells as they are, and the wet tallies
        that the cut pairs this rank does not count will add (:func:`cut_pair_tally_body`
        on copies of their inputs)."""
        s, be = self.solver, state.be
        film0 = be.to_host(s.wall_film).copy()
        n, n_own = state.n, min(s.n_own, state.n)
        nl = state.contacts
        if n == n_own or not nl.j.shape[0]:
            return film0, None, None
        start, j = be.to_host(nl.start), be.to_host(nl.j).astype(np.int64)
        owner = pair_slots(start, n)
        pid = be.to_host(state.pid)
        k = np.nonzero((owner < n_own) & (j >= n_own) & (pid[owner] > pid[j]))[0]
        if not k.size:
            return film0, None, None
        rows = np.empty(2 * k.size, dtype=np.int64)
        rows[0::2], rows[1::2] = owner[k], j[k]
        xp = be.xp
        h = be.to_host

        def pick(a):
            return xp.asarray(np.ascontiguousarray(h(a)[rows]))

        wet = xp.zeros((rows.shape[0], WET_WIDTH))
        cut_pair_tally_body(be, int(k.size), x=pick(state.x), v=pick(state.v), w=pick(state.w),
                            radius=pick(state.radius), mat=pick(state.material),
                            liquid=pick(state.liquid), wet=wet,
                            hist=xp.asarray(np.ascontiguousarray(h(nl.hist)[k])), c=nl.lb_col,
                            pp=s.pp, dt=float(dt))
        self.cut_tallied += int(k.size)
        return film0, owner[k], be.to_host(wet)[0::2]

    def after_forces(self, state, pre) -> None:
        """Collective, after the force pass: the doubly counted tallies taken off, the
        shares of the bridges formed across a cut this step to the partners' ranks, the
        wall film cells merged (module docstring)."""
        film0, owners, tallies = pre
        be, xp = state.be, state.be.xp
        if owners is not None:
            uniq, inv = np.unique(owners, return_inverse=True)
            rows = be.to_host(state.wet_tally)[uniq].copy()
            np.subtract.at(rows, inv, tallies)
            state.wet_tally[uniq] = xp.asarray(rows)
        new = self._cut_formed(state)
        parts = self._allgather_cells(film0, new)
        self._install_shares(state, new, [p[2] for p in parts])

    def _cut_formed(self, state):
        """This rank's bridges formed across a cut in the pass: (owned id, ghost id, the
        owned particle's share m_a [kg], slot index)."""
        s, be = self.solver, state.be
        n, n_own = state.n, min(s.n_own, state.n)
        nl = state.contacts
        empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64))
        if n == n_own or not nl.j.shape[0]:
            return empty
        hist = be.to_host(nl.hist)
        c = nl.lb_col
        j = be.to_host(nl.j).astype(np.int64)
        new = np.nonzero((hist[:, c + LB_STATE] == LB_NEW) & (j >= n_own))[0]
        if not new.size:
            return empty
        owner = pair_slots(be.to_host(nl.start), n)[new]
        keep = owner < n_own
        new, owner = new[keep], owner[keep]
        pid = be.to_host(state.pid)
        return pid[owner], pid[j[new]], hist[new, c + LB_MA].copy(), new

    def _allgather_cells(self, film0, new, extra=None):
        """Collective: every rank's changed wall film cells (merged into the shared array
        in place, :func:`merge_cells`), its cut formations ``new`` and ``extra``; returns
        the ranks' (indices, values, new, extra) in rank order."""
        film = self.solver.wall_film
        now = self.solver.be.to_host(film)
        k = np.nonzero(now != film0)[0]
        parts = self.comm.allgather((k, now[k].copy(), new[:3] if new is not None else None, extra))
        film[...] = self.solver.be.xp.asarray(merge_cells(film0, [(p[0], p[1]) for p in parts]))
        return parts

    def _install_shares(self, state, mine, parts) -> None:
        """The partners' shares of the bridges formed across a cut into this rank's slots
        (m_b); the formations seen from the two sides must be the same pairs."""
        s, be = self.solver, state.be
        n_own = min(s.n_own, state.n)
        pid = be.to_host(state.pid)
        own_ids = pid[:n_own]
        got_a, got_b, got_m = [], [], []
        for p in parts:
            if p is None or not p[0].size:
                continue
            here = np.isin(p[1], own_ids)
            got_a.append(p[1][here])   # my owned particle
            got_b.append(p[0][here])   # its partner, a ghost here
            got_m.append(p[2][here])   # the partner's share, from its owner
        ga = np.concatenate(got_a) if got_a else np.zeros(0, np.int64)
        gb = np.concatenate(got_b) if got_b else np.zeros(0, np.int64)
        gm = np.concatenate(got_m) if got_m else np.zeros(0)
        a, b, _m, slots = mine
        if not a.size and not ga.size:
            return
        key_mine = a * (int(pid.max()) + 1) + b
        key_got = ga * (int(pid.max()) + 1) + gb
        om, og = np.argsort(key_mine), np.argsort(key_got)
        if not np.array_equal(key_mine[om], key_got[og]):
            only = np.setxor1d(key_mine, key_got)[:5]
            m = int(pid.max()) + 1
            raise AssertionError(
                "liquid bridges across the cut formed on one side only (pairs of particle ids "
                f"{[(int(q // m), int(q % m)) for q in only]}): the two ranks evaluated a pair "
                "differently (the gap's round-off for unequal radii?)")
        c = state.contacts.lb_col
        hist = be.to_host(state.contacts.hist)
        vals = np.empty(slots.size)
        vals[om] = gm[og]
        hist[slots, c + LB_MB] = vals
        state.contacts.hist[slots] = be.xp.asarray(hist[slots])
        self.cut_formed += int(slots.size)

    # ------------------------------------------------------------------ outlets
    def release(self, state, mask: np.ndarray) -> float:
        """Collective (every rank, the same outlet): the bridges of the removed particles
        ``mask`` (N,) bool over all local rows (owned and ghosts) rupture
        (:func:`~granulab.dem.wall_film.release_removed_bridges` for the owned rows);
        returns the removed shares [kg] summed over the ranks in rank order."""
        s = self.solver
        film0 = s.be.to_host(s.wall_film).copy()
        out = release_removed_bridges(state, mask, s.wall_film, owned=min(s.n_own, state.n))
        parts = self._allgather_cells(film0, None, float(out))
        total = 0.0
        for p in parts:  # rank order: the same sum on every rank
            total += p[3]
        return total
