"""Cell lists with a Verlet skin and a persistent contact list (DESIGN.md §3 DEM).

The neighbour list is a half list in CSR form: particle i's candidates are
``nbr_j[nbr_start[i]:nbr_start[i+1]]``, every j > i with
|x_i - x_j| < r_i + r_j + reach + skin, ``reach`` the contact models' interaction range
(0 for dry contact, :func:`.contact.cohesion.interaction_range`).
Each pair is computed once, by its *owner*, the smaller index: the owner's slot keeps
the pair's history (tangential spring, rolling spring) and contact flag, and receives
the partner's share of the step's force and torque (``share``).  The partner finds its
pairs through the *incoming* list ``in_k[in_start[j]:in_start[j+1]]`` (the slots whose
partner is j, in slot order) and gathers the shares (see :mod:`.forces`).  On a rebuild
the new list looks up every pair in the old list and carries its history.  Particles
are periodically re-sorted by cell (memory locality, coalesced GPU access); the old
list is then addressed through ``old_of_new``.

Built in two passes (count, exclusive scan, fill) so the list is exactly as long as it
needs to be, on CPU and GPU alike; the incoming list is a sort of the slots by partner
on a unique key, so its order is the same on every device.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..backend import Backend, kernel, physics
from .contact.liquid_bridge import LB_ACTIVE, LB_NEW, LB_STATE

log = logging.getLogger(__name__)

# a slot's contact flag (``touch``): apart; in contact; in contact, new this step (a
# collision); inside the cohesion range without touching (attraction only, no collision)
TOUCH_APART, TOUCH_CONTACT, TOUCH_NEW, TOUCH_COHESIVE = 0, 1, 2, 3


@physics
def cell_coords(px, py, pz, lo, inv_cell, dims):
    """Integer cell coordinates of a point, clamped into the grid."""
    cx = int(math.floor((px - lo[0]) * inv_cell))
    cy = int(math.floor((py - lo[1]) * inv_cell))
    cz = int(math.floor((pz - lo[2]) * inv_cell))
    cx = min(max(cx, 0), dims[0] - 1)
    cy = min(max(cy, 0), dims[1] - 1)
    cz = min(max(cz, 0), dims[2] - 1)
    return cx, cy, cz


@kernel
def cell_key_body(i, x, lo, inv_cell, dims, n, key):
    """key[i] = cell_id * n + i (unique, so any sort is deterministic)."""
    cx, cy, cz = cell_coords(x[i, 0], x[i, 1], x[i, 2], lo, inv_cell, dims)
    key[i] = (cx + dims[0] * (cy + dims[1] * cz)) * n + i


@kernel
def neighbor_pass_body(i, x, radius, skin, lo, inv_cell, dims, cell_start, cell_particles,
                       fill, nbr_start, nbr_j, hist, touch, old_start, old_j, old_hist,
                       old_touch, old_of_new, counts, lb_col):
    """Pass 1 (fill == 0): count i's neighbours j > i.  Pass 2 (fill == 1): write them.

    In pass 2 every new slot copies history and touch flag from the old owner's slot of
    the same pair (the owner is the smaller index, old or new), found by a linear search
    of that particle's short old list.  ``lb_col`` is the first column of the liquid
    bridge's block (:mod:`.bridges`; -1 without): its columns are not springs, so they are
    copied unsigned, and the two partners' liquid masses are exchanged when the roles swap.
    """
    xi = x[i, 0]
    yi = x[i, 1]
    zi = x[i, 2]
    ri = radius[i]
    cx, cy, cz = cell_coords(xi, yi, zi, lo, inv_cell, dims)
    c = 0
    k = 0
    oi = 0
    if fill == 1:
        k = nbr_start[i]
        oi = old_of_new[i]
    for ez in range(max(cz - 1, 0), min(cz + 2, dims[2])):
        for ey in range(max(cy - 1, 0), min(cy + 2, dims[1])):
            for ex in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                cell = ex + dims[0] * (ey + dims[1] * ez)
                for s in range(cell_start[cell], cell_start[cell + 1]):
                    j = cell_particles[s]
                    if j <= i:
                        continue
                    dx = xi - x[j, 0]
                    dy = yi - x[j, 1]
                    dz = zi - x[j, 2]
                    cut = ri + radius[j] + skin
                    if dx * dx + dy * dy + dz * dz < cut * cut:
                        if fill == 1:
                            nbr_j[k] = j
                            for h in range(hist.shape[1]):
                                hist[k, h] = 0.0
                            touch[k] = 0
                            oj = old_of_new[j]
                            # the old owner is the smaller old index; its slot holds
                            # the springs, antisymmetric if the roles swapped
                            a = oi
                            b = oj
                            sign = 1.0
                            if oj < oi:
                                a = oj
                                b = oi
                                sign = -1.0
                            for q in range(old_start[a], old_start[a + 1]):
                                if old_j[q] == b:
                                    for h in range(hist.shape[1]):
                                        hist[k, h] = sign * old_hist[q, h]
                                    if lb_col >= 0:
                                        for h in range(lb_col, hist.shape[1]):
                                            hist[k, h] = old_hist[q, h]
                                        if sign < 0.0:  # m_a (owner's) <-> m_b (partner's)
                                            hist[k, lb_col + 1] = old_hist[q, lb_col + 2]
                                            hist[k, lb_col + 2] = old_hist[q, lb_col + 1]
                                    touch[k] = old_touch[q]
                                    break
                            k += 1
                        c += 1
    if fill == 0:
        counts[i] = c


@physics
def owner_of_slot(nbr_start, k):
    """The owner i of slot k: nbr_start[i] <= k < nbr_start[i+1] (binary search)."""
    lo = 0
    hi = nbr_start.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if nbr_start[mid] <= k:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def counting_sort_body(_i, key, start, cursor, order):
    """One index (a serial pass): stable counting sort of ``key`` (M,) int, values in
    [0, K): ``start`` (K+1,) int64 the exclusive scan of the counts, ``order`` (M,) the
    indices in key order, equal keys in index order -- the permutation ``argsort`` gives
    for the unique key ``key * M + index`` (so the result is the same on every device);
    ``cursor`` (K,) int64 scratch.  O(M + K) without comparisons: on the CPU a rebuild's
    two sorts (cells, incoming list) take 0.1-0.3 ms instead of 0.4-5 ms (issue 16)."""
    n_keys = cursor.shape[0]
    for b in range(n_keys + 1):
        start[b] = 0
    for k in range(key.shape[0]):
        start[key[k] + 1] += 1
    for b in range(n_keys):
        start[b + 1] += start[b]
        cursor[b] = start[b]
    for k in range(key.shape[0]):
        b = key[k]
        order[cursor[b]] = k
        cursor[b] += 1


def sorted_by_key(be: Backend, key, n_keys: int, order_dtype=np.int64):
    """(order, start) of ``key`` (M,) int in [0, n_keys): the stable sort by key (ties in
    index order) and the key ranges (n_keys+1,) int64 (:func:`counting_sort_body`; a GPU
    sorts the unique key key*M + index instead, the same permutation)."""
    xp = be.xp
    m = int(key.shape[0])
    if be.name == "cpu":
        start = xp.empty(n_keys + 1, dtype=np.int64)
        order = xp.empty(m, dtype=order_dtype)
        counting_sort_body(be, 1, key=key, start=start, cursor=xp.empty(n_keys, dtype=np.int64),
                           order=order)
        return order, start
    k64 = key.astype(np.int64)
    order = xp.argsort(k64 * max(m, 1) + xp.arange(m, dtype=np.int64))
    start = xp.searchsorted(k64[order], xp.arange(n_keys + 1, dtype=np.int64))
    return order.astype(order_dtype), start


@kernel(light=True)
def displacement_body(i, x, x_ref, disp2):
    """Squared displacement since the last rebuild."""
    dx = x[i, 0] - x_ref[i, 0]
    dy = x[i, 1] - x_ref[i, 1]
    dz = x[i, 2] - x_ref[i, 2]
    disp2[i] = dx * dx + dy * dy + dz * dz


class NeighborList:
    """Half CSR neighbour list with history, rebuilt when max displacement > skin/2.

    Attributes (device arrays), M pairs: start (N+1,) int64, j (M,) int32 (j > owner),
    hist (M, H) float64 (springs), touch (M,) int8 (TOUCH_*: apart, in contact, contact
    new this step, cohesive without touching), share (M, 6) float64 (force [N] and torque [N m] on the partner,
    valid where touch != 0), in_start (N+1,) int64 and in_k (M,) int32 (the incoming
    list).  ``rebuilds`` counts rebuilds; ``max_cells`` caps the grid size.
    """

    SHARE_WIDTH = 6

    def __init__(self, backend: Backend, n: int, history_width: int, skin: float,
                 resort_every: int = 10, max_cells_per_particle: int = 8, reach: float = 0.0):
        if skin <= 0:
            raise ValueError(f"neighbour skin must be > 0 m, got {skin}")
        if reach < 0:
            raise ValueError(f"interaction range must be >= 0 m, got {reach}")
        xp = backend.xp
        self.be = backend
        self.skin = float(skin)
        #: interaction range [m] (gap): pairs up to this gap are computed (0.0 when dry)
        self.reach = float(reach)
        self.H = history_width
        #: first history column of the liquid-bridge block, -1 without (see neighbor_pass_body)
        self.lb_col = -1
        self.resort_every = int(resort_every)
        self.max_cells_per_particle = max_cells_per_particle
        self.rebuilds = 0
        self.n = n
        self.start = xp.zeros(n + 1, dtype=np.int64)
        self.j = xp.zeros(0, dtype=np.int32)
        self.hist = xp.zeros((0, history_width))
        self.touch = xp.zeros(0, dtype=np.int8)
        self.x_ref = xp.zeros((n, 3))
        self._disp2 = xp.zeros(n)
        # the skipped skin checks (DEMSolver.needs_rebuild): device flag set by the drift
        # kernel, the host's displacement bound [m] and speed bound [m/s] (None: unknown,
        # check exactly), the dt they hold for, steps skipped since the last exact check
        self.stale = xp.zeros(1, dtype=np.int32)
        self.disp_bound = 0.0
        self.v_bound = None
        self.check_dt = 0.0
        self.since_check = 0
        self.skip_check = False
        self.checks_skipped = 0
        self.exact_checks = 0
        self._key = None  # cell keys and ranges, held from build() to finish_build()
        self._cell_start = None
        self.build_incoming()
        self.valid = False
        self.lo = np.zeros(3)
        self.hi = np.zeros(3)

    def max_displacement2(self, x) -> float:
        displacement_body(self.be, self.n, x=x, x_ref=self.x_ref, disp2=self._disp2)
        return float(self._disp2.max()) if self.n else 0.0

    def needs_rebuild(self, x, disp2_ready: bool = False) -> bool:
        """True when the list is invalid or a particle moved more than skin/2.

        ``disp2_ready``: the drift kernel already filled ``disp2`` for this step.
        """
        if not self.valid:
            return True
        if not disp2_ready:
            displacement_body(self.be, self.n, x=x, x_ref=self.x_ref, disp2=self._disp2)
        return self.n > 0 and float(self._disp2.max()) > (0.5 * self.skin) ** 2

    def build(self, x, r_max: float, lo: np.ndarray, hi: np.ndarray):
        """First half of a rebuild: bin particles into cells; returns the cell order.

        ``order[k]`` is the k-th particle in cell order.  To re-sort, the caller applies
        it to every per-particle array (new i = old order[i]) and then calls
        :meth:`finish_build` with ``resorted=True``.
        """
        be, xp, n = self.be, self.be.xp, self.n
        cell = 2.0 * r_max + self.reach + self.skin
        span = np.maximum(np.asarray(hi) - np.asarray(lo), cell)
        dims = np.maximum(np.floor(span / cell).astype(np.int64), 1)
        # cap the grid for dilute systems: coarser cells, same correctness
        while dims.prod() > max(self.max_cells_per_particle * n, 64):
            cell *= 1.26
            dims = np.maximum(np.floor(span / cell).astype(np.int64), 1)
        self.lo = np.asarray(lo, dtype=np.float64)
        self.hi = np.asarray(hi, dtype=np.float64)
        self.cell_size = cell
        self._inv_cell = 1.0 / cell
        self._dims_h = dims
        self._dims = xp.asarray(dims.astype(np.int64))
        self._lo = xp.asarray(self.lo)
        self._key = xp.zeros(n, dtype=np.int64)
        cell_key_body(be, n, x=x, lo=self._lo, inv_cell=self._inv_cell, dims=self._dims, n=n,
            key=self._key)
        # the particles by cell, in index order within a cell: argsort of the unique key
        order, self._cell_start = sorted_by_key(be, self._key // max(n, 1), int(dims.prod()))
        return order

    def finish_build(self, x, radius, order, resorted: bool):
        """Second half of a rebuild: cell ranges, count, scan, fill (history carried),
        incoming list."""
        be, xp, n = self.be, self.be.xp, self.n
        cell_start = self._cell_start
        self._key = self._cell_start = None
        identity = xp.arange(n, dtype=np.int64)
        if resorted:  # particle order == cell order now; old list addressed via order
            cell_particles, old_of_new = identity, order
        else:
            cell_particles, old_of_new = order, identity
        counts = xp.zeros(n, dtype=np.int64)
        grid = dict(x=x, radius=radius, skin=self.reach + self.skin, lo=self._lo, inv_cell=self._inv_cell,
                    dims=self._dims, cell_start=cell_start, cell_particles=cell_particles)
        old = dict(old_start=self.start, old_j=self.j, old_hist=self.hist, old_touch=self.touch,
                   old_of_new=old_of_new, counts=counts, lb_col=self.lb_col)
        neighbor_pass_body(be, n, **grid, **old, fill=0, nbr_start=self.start, nbr_j=self.j,
                           hist=self.hist, touch=self.touch)
        new_start = xp.zeros(n + 1, dtype=np.int64)
        new_start[1:] = xp.cumsum(counts)
        m = int(new_start[-1])
        new_j = xp.zeros(m, dtype=np.int32)
        new_hist = xp.zeros((m, self.H))
        new_touch = xp.zeros(m, dtype=np.int8)
        neighbor_pass_body(be, n, **grid, **old, fill=1, nbr_start=new_start, nbr_j=new_j,
                           hist=new_hist, touch=new_touch)
        self.start, self.j, self.hist, self.touch = new_start, new_j, new_hist, new_touch
        self.build_incoming()
        self.x_ref[...] = x
        self.valid = True
        self.rebuilds += 1

    def build_incoming(self) -> None:
        """The incoming list (each particle's slots as partner, in slot order) and a
        fresh share array, from ``start`` and ``j``."""
        xp, n = self.be.xp, self.n
        m = int(self.j.shape[0])
        # the slots by partner, in slot order within a partner
        self.in_k, self.in_start = sorted_by_key(self.be, self.j, n, np.int32)
        self.share = xp.zeros((m, self.SHARE_WIDTH))

    def resize(self, keep, n_new: int) -> None:
        """Renumber the list after particles were removed and/or appended.

        ``keep`` (device int array): old indices of the particles kept, increasing;
        ``n_new`` particles are appended after them with empty lists.  Entries
        whose partner was removed are dropped; every other entry keeps its history
        (the renumbering keeps the order, so owners stay the smaller index).  The list
        stays valid (new particles get their lists at the next rebuild, which the caller
        forces).
        """
        xp = self.be.xp
        n_old = self.n
        n_keep = int(keep.shape[0])
        n = n_keep + int(n_new)
        new_index = xp.full(n_old + 1, -1, dtype=np.int64)
        new_index[keep] = xp.arange(n_keep, dtype=np.int64)
        counts = self.start[1:] - self.start[:-1]
        owner = xp.repeat(xp.arange(n_old, dtype=np.int64), counts)
        new_owner = new_index[owner]
        new_j = new_index[self.j.astype(np.int64)]
        ok = (new_owner >= 0) & (new_j >= 0)
        # keep is increasing, so surviving entries stay grouped by (renumbered) owner
        new_owner = new_owner[ok]
        self.j = new_j[ok].astype(np.int32)
        self.hist = self.hist[ok]
        self.touch = self.touch[ok]
        start = xp.zeros(n + 1, dtype=np.int64)
        start[1:] = xp.cumsum(xp.bincount(new_owner, minlength=n))
        self.start = start
        x_ref = xp.zeros((n, 3))
        x_ref[:n_keep] = self.x_ref[keep]
        self.x_ref = x_ref
        self.reset_workspace(n)
        self.build_incoming()

    def reset_workspace(self, n: int) -> None:
        """(Re)allocate the per-particle work arrays for ``n`` particles."""
        self.n = n
        self._disp2 = self.be.xp.zeros(n)

    def partners(self, on=None):
        """Number of particles each particle touches now, (N,) int64 (device); ``on``
        (M,) bool: count these slots instead (e.g. touching or bridged)."""
        xp = self.be.xp
        if self.touch.size == 0 or self.start.shape[0] != self.n + 1:
            return xp.zeros(self.n, dtype=np.int64)
        if on is None:
            on = self.touching()
        owned = xp.concatenate([xp.zeros(1, dtype=np.int64), xp.cumsum(on)])
        incoming = xp.concatenate([xp.zeros(1, dtype=np.int64), xp.cumsum(on[self.in_k])])
        return (owned[self.start[1:]] - owned[self.start[:-1]]
                + incoming[self.in_start[1:]] - incoming[self.in_start[:-1]])

    def load(self, start, j, hist, touch, x_ref, valid: bool) -> None:
        """Restore the list from host arrays (a checkpoint); the incoming list and
        share are derived."""
        xp = self.be.xp
        self.start = xp.asarray(start)
        self.j = xp.asarray(j)
        self.hist = xp.asarray(hist)
        self.touch = xp.asarray(touch)
        self.x_ref = xp.asarray(x_ref)
        self.n = int(self.x_ref.shape[0])
        self.reset_workspace(self.n)
        self.build_incoming()
        self.valid = valid

    def touching(self):
        """(M,) bool: the slots whose pair touches now (not the cohesive-only ones)."""
        return (self.touch == TOUCH_CONTACT) | (self.touch == TOUCH_NEW)

    def engaged(self):
        """(M,) bool: the slots whose pair touches or, with liquid bridges, is bridged now
        (001's wet contact lasts from film touch to rupture)."""
        on = self.touching()
        if self.lb_col >= 0 and self.hist.shape[0]:
            st = self.hist[:, self.lb_col + LB_STATE]
            on = on | (st == LB_NEW) | (st == LB_ACTIVE)
        return on

    @property
    def pairs(self) -> int:
        """Neighbour pairs in the list (each pair once)."""
        return int(self.j.shape[0])

    def nbytes(self) -> int:
        return int(self.start.nbytes + self.j.nbytes + self.hist.nbytes + self.touch.nbytes
                   + self.share.nbytes + self.in_start.nbytes + self.in_k.nbytes
                   + self.x_ref.nbytes + self._disp2.nbytes)
