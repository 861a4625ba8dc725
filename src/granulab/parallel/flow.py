"""Pour inserters and outlets over MPI ranks (``[[pour]]``, ``[[outlets]]``,
:class:`~granulab.dem.flow.ParticleFlow`): the particle set changes, so every pour /
outlet step is a rebuild of the decomposition (:meth:`.domain.DecomposedDEMSolver.
rebuild_neighbors` with a :class:`~.domain.FlowEdit`).

* Outlets: each rank selects its *owned* particles inside the outlet; the removed
  particles' ids, masses and liquids are allgathered and the outlet's count and the
  removed totals (the ledgers' outflows: mass, liquid, and the tallies other subsystems
  ask for, e.g. the thermal enthalpy) are booked from them on every rank alike (the
  totals summed in id order, the tallies' per-rank sums in rank order), so every rank
  holds the one-process counters, and rank 0 writes them.  With liquid bridges the
  removed particles' bridges rupture first on every rank, ghosts included (their kept
  partners may be on other ranks: :meth:`.wet.WetRanks.release`), and the liquid they
  held leaves with them.
* Pours: the new particles avoid all particles (the owned positions and radii of all
  ranks, allgathered: the placement's overlap tests do not depend on their order), and
  every rank draws them from its copy of the run's generator (every rank built the case
  from the same seed and draws the same numbers: the same ids, positions, sizes and
  velocities as the one-process run, and the same generator state in the checkpoint).
  Each new particle joins the rows of the rank whose slab holds it.
* Then the decomposition rebuilds at once: the removed particles' ghosts are gone on
  every rank, the new ones are ghosts where they must be, and the count check reads
  ``inserted - removed`` against the change of the owned counts' sum.

What the one-process run would do between two particle-flow steps is unchanged.
"""
from __future__ import annotations

import logging
from typing import Callable

import numpy as np

from .domain import FlowEdit

log = logging.getLogger(__name__)


class FlowRanks:
    """Wires the ``particle_flow`` subsystem to the ranks: its ``after_dem_step`` becomes
    the collective :meth:`after_dem_step` below, on the rank's local state."""

    def __init__(self, subsystem, comm, solver, local, n_owned: Callable[[], int],
                 release: Callable | None = None):
        self.sub = subsystem
        self.flow = subsystem.flow
        self.comm = comm
        self.solver = solver
        self.local = local
        self.n_owned = n_owned
        if (self.flow.release is None) != (release is None):
            raise AssertionError("pour/outlets under MPI: liquid bridges need the ranks' release "
                                 "(granulab.parallel.wet.WetRanks.release)")
        #: collective (state, mask over all local rows) -> the removed particles' bridge
        #: shares [kg] summed over the ranks, their bridges ruptured (liquid bridges)
        self.release = release
        subsystem.after_dem_step = self.after_dem_step

    def totals(self) -> tuple[int, int]:
        """(inserted, removed): the particles poured and removed since the start of the
        run, over all ranks: the pours' and outlets' counters, booked alike on every rank
        from the allgathered rows and restored from a checkpoint (one-process or not),
        so a resumed run reports the run's totals (``parallel.json``)."""
        return (sum(int(ins.n_inserted) for _, ins, _, _ in self.flow.pours),
                sum(int(o.n_removed) for _, o, _ in self.flow.outlets))

    def after_dem_step(self, step: int, time: float) -> None:
        """Collective (every rank at the same steps): the outlets, then the pours due at
        ``step`` (module docstring), as :meth:`ParticleFlow.apply` does on one process."""
        flow, st, comm = self.flow, self.local, self.comm
        dt = self.sub.dt
        outlets = [o for o in flow.outlets if step % o[2] == 0]
        pours = [p for p in flow.pours if step % p[3] == 0]
        if not outlets and not pours:
            return
        be = st.be
        k = min(int(self.n_owned()), st.n)
        x = be.to_host(st.x)[:k]
        pid = be.to_host(st.pid)[:k]
        gone = np.zeros(st.n, dtype=bool)
        removed = []
        for name, outlet, _every in outlets:
            before = outlet.n_removed
            mask = np.zeros(st.n, dtype=bool)
            if k:
                mask[:k] = outlet.select(x) & ~gone[:k]
            tallies = [float(fn(st, mask)) if mask.any() else 0.0 for fn in flow.tallies.values()]
            mine = (pid[mask[:k]], be.to_host(st.mass)[:k][mask[:k]],
                    be.to_host(st.liquid)[:k][mask[:k]], tallies)
            parts = comm.allgather(mine)
            ids = np.concatenate([p[0] for p in parts])
            outlet.n_removed = before + int(ids.shape[0])
            if not ids.shape[0]:
                continue
            order = np.argsort(ids, kind="stable")
            flow.removed["mass"] += float(np.concatenate([p[1] for p in parts])[order].sum())
            if self.release is not None:  # their bridges rupture first, on every rank
                flow.removed["liquid"] += self.release(st, np.isin(be.to_host(st.pid), ids))
            flow.removed["liquid"] += float(np.concatenate([p[2] for p in parts])[order].sum())
            for i, key in enumerate(flow.tallies):
                total = 0.0
                for p in parts:  # rank order, the same sum on every rank
                    total += p[3][i]
                flow.removed[key] = flow.removed.get(key, 0.0) + total
            gone |= mask
            removed.append(ids)
            log.info("outlet %s: removed %d particles (total %d)", name, int(ids.shape[0]),
                     outlet.n_removed)
        new = self._pour(pours, step, time, dt, x[~gone[:k]], be.to_host(st.radius)[:k][~gone[:k]],
                         pid[~gone[:k]])
        if not removed and new is None:
            return
        edit = FlowEdit(gone=gone[:k], new=new,
                        removed=np.concatenate(removed) if removed else np.zeros(0, np.int64))
        self.solver.rebuild_neighbors(st, edit=edit)

    def _pour(self, pours, step, t, dt, x, radius, pid):
        """Collective: the pours' new particles (rows of every array, the same on every
        rank) or None; obstacles: the remaining particles of all ranks."""
        flow, st = self.flow, self.local
        if not pours:
            return None
        parts = self.comm.allgather((x, radius, pid))
        pos_all = np.concatenate([p[0] for p in parts]).reshape(-1, 3)
        rad_all = np.concatenate([p[1] for p in parts])
        ids = np.concatenate([p[2] for p in parts])
        top = int(ids.max()) + 1 if ids.shape[0] else 0
        new = []
        for name, ins, mat, every in pours:
            t_prev = flow.last_t.get(name, t - every * dt)
            count = ins.due(t_prev, t)
            flow.last_t[name] = t
            if count <= 0:
                continue
            pos, rad, vel = ins.generate(count, pos_all, rad_all)
            if len(rad) == 0:
                continue
            flow.next_pid = max(flow.next_pid, top)
            pids = np.arange(flow.next_pid, flow.next_pid + len(rad))
            flow.next_pid += len(rad)
            top = flow.next_pid
            new.append(st.new_rows({"positions": pos, "radii": rad, "density": flow.density[mat],
                                    "material": np.full(len(rad), mat), "velocities": vel,
                                    "pids": pids}))
            pos_all = np.concatenate([pos_all, pos])
            rad_all = np.concatenate([rad_all, rad])
        if not new:
            return None
        rows = {key: np.concatenate([r[key] for r in new]) for key in new[0]}
        if self.solver.check:  # every rank drew the same particles
            ref = self.comm.bcast(rows, root=0)
            if not all(np.array_equal(ref[key], rows[key]) for key in rows):
                raise AssertionError("pour under MPI: the ranks drew different particles")
        return rows
