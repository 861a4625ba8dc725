"""Online spray-zone residence tracking (issue 6 items 2-3; seed 004 §3, seed 002 §4.2).

After every DEM step one kernel tests each particle against the zone
(:func:`~granulab.spray.zone.zone_contains`).  Where the inside flag changed during the
step, the crossing is located on the straight segment from the previous to the new
position by bisection (exact for a particle moving in a straight line within a step: the
position is linear in time), which gives the entry or exit time and point.  Per particle:

* ``residence (N, 4)`` (the state's reserved accumulators): accumulated time inside the
  zone [s] (the passive-scalar residence time of seed 002 Figs 4.11-4.12: it integrates
  the inside-indicator exactly, partial steps included), number of exits from the zone,
  time of the first entry (or of first being seen inside) and of the last exit [s]
  (0 = never);
* ``zone_flag (N,) int8``: 0 = not yet seen (a newly inserted particle), 1 outside, 2 inside;
* ``zone_prev (N, 3)``: the position of the last check [m];
* ``zone_entry (N, 4)``: time [s] and point [m] of the open pass's entry (NaN time: the
  particle was inside when tracking began, its entry is unknown and that pass is not
  recorded, seed 004 counts "crossing particles");
* ``zone_slots (N, K, 8)`` + ``zone_count (N,) int32``: completed passes (t_in, t_out,
  x_in (3), x_out (3)) not yet collected.  The host drains them into the pass table
  (``results.h5`` events ``spray_passes``) before they fill; a pass beyond K between two
  drains is counted in ``dropped``.

No per-step host copies: the host looks at ``zone_count`` once every
:data:`DRAIN_CHECK_EVERY` steps (one reduction) and copies slots only when it drains.
A pass that begins and ends within one DEM step (a grazing touch shorter than dt) is not
seen.
"""
from __future__ import annotations

import math

import numpy as np

from ..backend.launcher import kernel
from .zone import SprayZone, zone_contains

SLOTS = 4              #: completed passes held per particle between drains
SLOT_WIDTH = 8         #: t_in, t_out, x_in (3), x_out (3)
DRAIN_CHECK_EVERY = 8  #: steps between looks at the fill level of the slots
BISECTION_STEPS = 48   #: halvings of the step's segment: 2^-48 dt resolution

ARRAYS = {  # name: (trailing shape, dtype, fill of new particles)
    "zone_flag": ((), np.int8, 0),
    "zone_prev": ((3,), np.float64, 0.0),
    "zone_entry": ((4,), np.float64, 0.0),
    "zone_slots": ((SLOTS, SLOT_WIDTH), np.float64, 0.0),
    "zone_count": ((), np.int32, 0),
}


@kernel
def zone_track_body(i, x, zp, t0, dt, n_bisect, flag, prev, entry, slots, count, residence):
    """One particle after one step from time t0 to t0 + dt [s]: update its zone flag,
    accumulators and pass slots (see module docstring)."""
    px = x[i, 0]
    py = x[i, 1]
    pz = x[i, 2]
    now = zone_contains(zp, px, py, pz)
    f = flag[i]
    if f == 0:
        if now:  # inside when first seen: entry unknown
            residence[i, 2] = t0 + dt
            entry[i, 0] = math.nan
            entry[i, 1] = px
            entry[i, 2] = py
            entry[i, 3] = pz
    else:
        was = f == 2
        if was and now:
            residence[i, 0] += dt
        elif was != now:
            qx = prev[i, 0]
            qy = prev[i, 1]
            qz = prev[i, 2]
            lo = 0.0
            hi = 1.0
            for _k in range(n_bisect):
                mid = 0.5 * (lo + hi)
                if zone_contains(zp, qx + mid * (px - qx), qy + mid * (py - qy),
                                 qz + mid * (pz - qz)) == now:
                    hi = mid
                else:
                    lo = mid
            tc = t0 + hi * dt
            cx = qx + hi * (px - qx)
            cy = qy + hi * (py - qy)
            cz = qz + hi * (pz - qz)
            if now:  # entry
                residence[i, 0] += (1.0 - hi) * dt
                if residence[i, 2] == 0.0:
                    residence[i, 2] = tc
                entry[i, 0] = tc
                entry[i, 1] = cx
                entry[i, 2] = cy
                entry[i, 3] = cz
            else:  # exit
                residence[i, 0] += hi * dt
                residence[i, 1] += 1.0
                residence[i, 3] = tc
                t_in = entry[i, 0]
                if t_in == t_in:  # entry known (not NaN): a completed pass
                    c = count[i]
                    if c < slots.shape[1]:
                        slots[i, c, 0] = t_in
                        slots[i, c, 1] = tc
                        slots[i, c, 2] = entry[i, 1]
                        slots[i, c, 3] = entry[i, 2]
                        slots[i, c, 4] = entry[i, 3]
                        slots[i, c, 5] = cx
                        slots[i, c, 6] = cy
                        slots[i, c, 7] = cz
                    count[i] = c + 1
                entry[i, 0] = math.nan
    flag[i] = 2 if now else 1
    prev[i, 0] = px
    prev[i, 1] = py
    prev[i, 2] = pz


class ZoneTracker:
    """Tracks one spray zone over a run; its per-particle arrays live in the particle
    state (registered with :meth:`~granulab.dem.state.ParticleState.add_array`) so that
    re-sorting, insertion, removal and checkpoints carry them."""

    def __init__(self, zone: SprayZone, state):
        self.zone = zone
        self.state = state
        self.be = state.be
        self.zp = self.be.asarray(zone.to_params())
        for name, (shape, dtype, fill) in ARRAYS.items():
            state.add_array(name, shape, dtype, fill)
        self.dropped = 0
        self._since_check = 0
        #: rows tracked and drained: all (None), or the first ``rows()`` (a rank's owned
        #: particles under MPI; its ghosts are another rank's, tracked there)
        self.rows = None

    def _n(self) -> int:
        return self.state.n if self.rows is None else self.rows()

    def step(self, t0: float, dt: float) -> None:
        """After a DEM step from t0 to t0 + dt [s]."""
        st = self.state
        zone_track_body(self.be, self._n(), x=st.x, zp=self.zp, t0=float(t0), dt=float(dt),
            n_bisect=BISECTION_STEPS, flag=st.zone_flag, prev=st.zone_prev, entry=st.zone_entry,
            slots=st.zone_slots, count=st.zone_count, residence=st.residence)
        self._since_check += 1

    def needs_drain(self) -> bool:
        """True when some particle's slots are nearly full (checked every few steps)."""
        if self._since_check < DRAIN_CHECK_EVERY or self._n() == 0:
            return False
        self._since_check = 0
        return int(self.be.xp.max(self.state.zone_count[:self._n()])) >= SLOTS - 1

    def drain(self) -> dict[str, np.ndarray]:
        """Collect and clear the completed passes: the pass table rows (pid (P,) int64,
        t_in, t_out (P,) [s], x_in, x_out (P, 3) [m]) sorted by exit time."""
        st, xp, be = self.state, self.be.xp, self.be
        empty = {"pid": np.zeros(0, np.int64), "t_in": np.zeros(0), "t_out": np.zeros(0),
                 "x_in": np.zeros((0, 3)), "x_out": np.zeros((0, 3))}
        n = self._n()
        if n == 0:
            return empty
        idx = xp.nonzero(st.zone_count[:n])[0]
        if int(idx.shape[0]) == 0:
            return empty
        count = be.to_host(st.zone_count[idx]).astype(np.int64)
        slots = be.to_host(st.zone_slots[idx])
        pid = be.to_host(st.pid[idx])
        st.zone_count[idx] = 0
        self.dropped += int(np.sum(np.maximum(count - SLOTS, 0)))
        kept = np.minimum(count, SLOTS)
        rows = slots[np.arange(SLOTS)[None, :] < kept[:, None]]  # (P, SLOT_WIDTH), particle order
        pids = np.repeat(pid, kept)
        order = np.lexsort((pids, rows[:, 1]))
        rows, pids = rows[order], pids[order]
        return {"pid": pids.astype(np.int64), "t_in": rows[:, 0].copy(), "t_out": rows[:, 1].copy(),
                "x_in": rows[:, 2:5].copy(), "x_out": rows[:, 5:8].copy()}

    def inside(self):
        """Device bool array (N,): particles inside the zone at the last check."""
        return self.state.zone_flag == 2
