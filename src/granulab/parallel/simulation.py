"""The run loop over MPI ranks: :class:`ParallelSimulation`.

Every rank builds the whole case (the same seed gives the same particles on every rank)
and keeps that full state as the *mirror*; the DEM then steps a local state of the
rank's slab (:class:`~.domain.DecomposedDEMSolver`).  The gas is replicated
(:mod:`.gas`).  At each output and checkpoint the owned particles of all ranks are
gathered into rank 0's mirror (its rows are the built particles, in id order; with the contact history of every
pair, as a half list to be rebuilt), and rank 0 alone writes the one results directory
through the single-process code path (:class:`granulab.simulation.Simulation`): same
files, same stats.  ``parallel.json`` there records the decomposition (cuts, rebuilds,
migrations, time in the ghost exchange and in rebuilds, per rank).

Every checkpoint is a re-localization point: after rank 0 writes the gathered state, every
rank rebuilds its local state from it (the mirror is gathered on all ranks for that) as a
resumed run does from the file, so ``--resume`` continues a decomposed run bit for bit
(same ranks, same machine); a one-process checkpoint, or one from another number of
ranks, resumes the same way.  ``--from DIR[:TIME]`` (with ``--contacts``) builds the
mirror from another run as on one process.

The continuous sprays (``zone``, ``nozzle_zone``, ``raycast``) act on each rank's owned
particles with their global sums reduced over the ranks (:mod:`.spray`); so does the
thermal subsystem (:mod:`.thermal`).  The droplet spray (``droplets``): every rank
creates and flies all droplets among its owned particles and the ranks agree on each
droplet's first event (one allgather per step, :mod:`.spray`); the owners deposit, the
droplet ledger and events are the same on every rank (rank 0 writes them).  The
analysis probes sample the gathered state on rank 0 (one gather per sample step).  Pour / outlets insert and remove particles on
their owners' ranks (:mod:`.flow`): the mirror then takes the gathered rows in id order.
Wet contacts (liquid bridges, wall film cells, the wet restitution) run on the local
states with the ghosts' films refreshed every step, the bridges' shares across a cut
and the wall film cells made the same on every rank (:mod:`.wet`).
The droplet spray with wet contacts needs nothing more: every rank lands the same
droplets on its copy of the wall film cells between force passes, and the cells' merge
takes only the changes of a force pass (:mod:`.wet`).
Not supported yet under MPI (a clear error from the CLI, exit code 2): a GPU backend.
"""
from __future__ import annotations

import contextlib
import json
import logging
from pathlib import Path

import numpy as np

from ..io import atomic_write_text
from ..simulation import RunSummary, Simulation
from .decomposition import AXES
from .domain import DecomposedDEMSolver, records_to_csr
from .flow import FlowRanks
from .gas import OwnedVoidFraction
from .slabcoupling import SlabCoupler
from .spray import SprayRanks
from .thermal import ThermalRanks
from .wet import WetRanks

log = logging.getLogger(__name__)


class ParallelSimulation(Simulation):
    """:class:`Simulation` with the particles decomposed over the ranks of ``comm``
    (default MPI.COMM_WORLD) as the case's ``[parallel]`` section says
    (:class:`~granulab.config.schema.ParallelSettings`: the slab cut axis, the count
    imbalance that moves the cuts, exact conservation asserts at every rebuild)."""

    def __init__(self, case, out_dir=None, device=None, comm=None, resume=None):
        from ..config.schema import ParallelSettings

        if comm is None:
            from mpi4py import MPI
            comm = MPI.COMM_WORLD
        self.comm = comm
        self.rank = comm.Get_rank()
        self._stop_flag = False
        super().__init__(case, out_dir=out_dir, device=device, resume=resume)
        spray = self.subsystem("spray")
        par = self.case.parallel or ParallelSettings()
        self.mirror = self.state
        self._mirror_pid = self.backend.to_host(self.mirror.pid).copy()
        # mirror row of the k-th smallest id (the built particles' ids are their rows)
        self._mirror_rows = np.argsort(self._mirror_pid, kind="stable")
        solver = DecomposedDEMSolver(self.model, self.backend, comm, axis=AXES[par.axis],
                                     rebalance=par.rebalance, check=par.check)
        solver.coupled = self.dem.solver.coupled
        wet = self.subsystem("wet")
        self._wet = WetRanks(wet, comm, solver, self.dem.solver) if wet is not None else None
        #: the coupling on the gas slabs ([parallel] gas = "slabs"), else None
        self._slab = None
        if self.coupler is not None and par.gas == "slabs":
            self._slab = SlabCoupler(self.coupler, solver, comm,  # the cuts: cell edges
                                     cell_weight=par.cell_weight)
        self.local = solver.localize(self.mirror)  # slabs: the gas slabs built here
        self.dem.solver = self.solver = solver
        self.dem.state = self.local
        self.dem.advance = self._advance
        if self._slab is not None:
            c = self.coupler = self._slab
            c.state = self.local
            c.mean_diameter_now = lambda exact: solver.mean_diameter(self.local, exact)  # all ranks
            self.subsystem("coupling").coupler = c
        elif self.coupler is not None:
            c = self.coupler
            c.dem, c.state = solver, self.local
            c.mean_diameter_now = lambda exact: solver.mean_diameter(self.local, exact)  # all ranks
            c.vf = OwnedVoidFraction(c.vf, comm, lambda: solver.n_own)
        self._spray = (SprayRanks(spray, comm, self.backend, self.local, lambda: solver.n_own)
                       if spray is not None else None)
        thermal = self.subsystem("thermal")
        self._thermal = None
        if thermal is not None:
            self._thermal = ThermalRanks(thermal, comm, solver, self.local, lambda: solver.n_own,
                                         slab=self._slab)
            thermal.at_end = self._thermal_end
            start = thermal.at_start

            def thermal_start():
                # the initial temperatures set on the local states, gathered everywhere
                # before the ledgers (after this subsystem) open on the gathered state
                start()
                self.sync_mirror(everywhere=True)
            thermal.at_start = thermal_start
        ledgers = self.subsystem("ledgers")
        if self._slab is not None and self._thermal is not None and ledgers is not None:
            open_ledgers = ledgers.at_start

            def ledgers_start():
                # the gas stocks' opening values of the whole gas, not of a rank's slab
                self._sync_gas()
                with self._on_full_coupler():
                    open_ledgers()
            ledgers.at_start = ledgers_start
        flow = self.subsystem("particle_flow")
        release = self._wet.release if self._wet is not None and self._wet.bridges else None
        self._flow = (FlowRanks(flow, comm, solver, self.local, lambda: solver.n_own, release)
                      if flow is not None else None)
        probes = self.subsystem("probes")
        if probes is not None and probes.every:
            probes.after_dem_step = self._sample_probes

    def _sample_probes(self, step: int, time: float) -> None:
        """The probes sample the gathered state on rank 0 (a gather every sample step)."""
        probes = self.subsystem("probes")
        if step % probes.every == 0:
            self.sync_mirror()
            if self.rank == 0:
                for probe in probes._list:
                    probe.sample(self.mirror, self.backend)

    # ------------------------------------------------------------------ stepping
    def _advance(self) -> None:
        loc = self.local
        self.solver.step(loc, self.dt)
        loc.time = loc.step_count * self.dt
        self.mirror.step_count = loc.step_count

    #: steps between the ranks' agreement on a requested stop (a signal seen by any rank
    #: stops all of them at the same step, at most this many steps later)
    STOP_CHECK_EVERY = 50

    @property
    def _stop_requested(self) -> bool:
        from mpi4py import MPI

        if self.local.step_count % self.STOP_CHECK_EVERY:
            return False  # every rank reads this at every step: the same answer on all
        return bool(self.comm.allreduce(self._stop_flag, op=MPI.LOR))

    @_stop_requested.setter
    def _stop_requested(self, value: bool) -> None:
        self._stop_flag = bool(value)

    # ------------------------------------------------------------------ gather, output
    def sync_mirror(self, everywhere: bool = False) -> None:
        """Collective: rank 0's mirror (every rank's with ``everywhere``) gets every owned
        particle's arrays (in id order) and the contact history of every pair (a half
        list marked for rebuild)."""
        rows, rec = self.solver.gather(self.local, everywhere=everywhere)
        if rows is None:
            return
        m, xp = self.mirror, self.backend.xp
        at = self._mirror_rows
        if not np.array_equal(rows["pid"], self._mirror_pid[at]):
            if self._flow is None:
                raise AssertionError("gathered particle ids differ from the case's")
            self._reload_mirror(rows, rec)
            return
        for k, v in rows.items():
            a = self.backend.to_host(getattr(m, k)).copy()
            a[at] = v
            setattr(m, k, xp.asarray(a))
        start, j, hist, touch = records_to_csr(rec, self._mirror_pid, m.contacts.lb_col)
        m.contacts.load(start, j, hist, touch, self.backend.to_host(m.x).copy(), valid=False)
        m.contacts.rebuilds = self.local.contacts.rebuilds
        m.time = self.local.time
        m.step_count = self.local.step_count

    def _reload_mirror(self, rows, rec) -> None:
        """Pour / outlets changed the particles: the mirror becomes the gathered rows (in
        id order) with the pairs' history (a half list marked for rebuild)."""
        m = self.mirror
        d = dict(rows)
        start, j, hist, touch = records_to_csr(rec, rows["pid"], m.contacts.lb_col)
        d.update(nl_start=start, nl_j=j, nl_hist=hist, nl_touch=touch, nl_x_ref=rows["x"].copy())
        m.load_host(d, self.local.time, self.local.step_count, contacts_valid=False)
        m.contacts.rebuilds = self.local.contacts.rebuilds
        self._mirror_pid = rows["pid"].copy()
        self._mirror_rows = np.arange(self._mirror_pid.shape[0])

    def _relocalize(self) -> None:
        """Every rank: the local state again from the (replicated) mirror: even blocks,
        cuts at the count quantiles and the contact list rebuilt on the next step
        (:meth:`DecomposedDEMSolver.localize`).  The slab layout before it is kept for
        ``parallel.json`` (the last checkpoint of a run re-localizes too)."""
        s = self.solver
        if s.cuts is not None:
            self._layout = (s.n_own, self.local.n - s.n_own, s.cuts.copy())
        s.localize(self.mirror, into=self.local)

    @contextlib.contextmanager
    def _on_mirror(self):
        """The subsystems see the gathered state while rank 0 writes (and the full gas
        and coupler, with the gas cells split: synced before, :meth:`_sync_gas`)."""
        self.dem.state = self.mirror
        for ranks in (self._spray, self._thermal):
            if ranks is not None:
                ranks.on_mirror(True)
        try:
            with self._on_full_coupler():
                yield
        finally:
            self.dem.state = self.local
            for ranks in (self._spray, self._thermal):
                if ranks is not None:
                    ranks.on_mirror(False)

    def _thermal_end(self) -> None:
        """Collective (the thermal subsystem's end of run): the suspension sprayed since
        the last update booked on every rank, then the states gathered on every rank so
        that the ledgers' end check reads the balances the bookings belong to."""
        self._thermal.flush()
        self.sync_mirror(everywhere=True)
        if self._slab is not None:  # the ledgers read the full gas from now on
            self._sync_gas()
            self._thermal.full_gas(True)

    def _drain_spray(self) -> None:
        """Collective: the spray-zone passes of all ranks to rank 0's results.h5 before a
        gather (the mirror's pass slots are then empty: none is written twice)."""
        if self._spray is not None:
            self._spray.drain()

    def _write_output(self) -> None:
        if self._thermal is not None:
            self._thermal.flush()  # the stats row's booking of new spray, on every rank
        self._drain_spray()
        self.sync_mirror()
        self._sync_gas()
        if self.rank == 0:
            with self._on_mirror():
                super()._write_output()

    def _sync_gas(self) -> None:
        """Collective, with the gas cells split: the full gas and coupler (rank 0's
        output) take the slabs' state."""
        if self._slab is not None:
            self._slab.sync_full()
            if self._thermal is not None:
                self._thermal.sync_full()

    def checkpoint(self) -> Path | None:
        """Collective: rank 0 writes the gathered state as an ordinary checkpoint (its
        contact list a half list marked for rebuild), then every rank re-localizes from
        it.  So every checkpoint is a rebuild point of the run that writes it, and a
        run resumed from it (:meth:`_restore`) starts from the very same local states:
        the continuation is bit-identical to the uninterrupted run (same ranks, same
        machine), whichever checkpoint it resumes from."""
        self._drain_spray()
        self.sync_mirror(everywhere=True)
        self._sync_gas()
        path = None
        if self.rank == 0:
            with self._on_mirror():
                path = super().checkpoint()
        self._relocalize()
        return path

    def _open_outputs(self) -> None:
        if self.rank == 0:
            super()._open_outputs()   # resuming: loads the checkpoint, calls _restore
        elif self.resuming:
            self._restore(None)

    def _restore(self, ck) -> None:
        """Collective (resume): rank 0's checkpoint to every rank (a broadcast: the ranks
        need not share a file system), restored into the mirror and the subsystems as on
        one process, then every rank localizes from the restored mirror as the run that
        wrote the checkpoint did right after writing it.  A checkpoint of a one-process
        run (rows re-sorted, a valid full contact list) or of a run on another number of
        ranks resumes the same way."""
        ck = self.comm.bcast(ck, root=0)
        with self._on_full_coupler():
            super()._restore(ck)
        self._mirror_pid = self.backend.to_host(self.mirror.pid).copy()
        self._mirror_rows = np.argsort(self._mirror_pid, kind="stable")
        self._relocalize()
        if self._slab is not None:
            self._slab.load_from_full()
            if self._thermal is not None:
                self._thermal.load_from_full()

    @contextlib.contextmanager
    def _on_full_coupler(self):
        """The coupling subsystem holds the full coupler (a restore loads it)."""
        sub, th = self.subsystem("coupling"), self._thermal
        if self._slab is not None:
            sub.coupler = self._slab.full
            if th is not None:
                th.full_gas(True)
        try:
            yield
        finally:
            if self._slab is not None:
                sub.coupler = self._slab
                if th is not None:
                    th.full_gas(False)

    def write_report(self) -> Path | None:
        return super().write_report() if self.rank == 0 else None

    # ------------------------------------------------------------------ run
    def decomposition_info(self) -> dict | None:
        """Collective: per-rank owned and ghost counts and the cuts (of the slab layout
        in use, else of the last one before a checkpoint re-localized the ranks),
        rebuilds, migrations and times on rank 0 (None elsewhere)."""
        s = self.solver
        owned, ghosts, cuts = ((s.n_own, self.local.n - s.n_own, s.cuts) if s.cuts is not None
                               else getattr(self, "_layout", (s.n_own, 0, None)))
        mine = {"rank": self.rank, "owned": owned, "ghosts": ghosts,
                "migrated": s.migrated, "halo_s": s.timers["halo"],
                "rebuild_s": s.timers["migration"]}
        if self._wet is not None and self._wet.bridges:
            mine.update(self._wet.info())
        ranks = self.comm.gather(mine, root=0)
        inserted, removed = self._flow.totals() if self._flow is not None else (0, 0)
        if ranks is None:
            return None
        return {"ranks": self.comm.Get_size(), "axis": "xyz"[s.axis],
                "cuts": [float(c) for c in cuts[1:-1]] if cuts is not None else [],
                "ghost_cutoff": s.cutoff, "rebalance_threshold": s.rebalance,
                "rebalances": s.rebalances, "rebuilds": self.local.contacts.rebuilds,
                "inserted": inserted, "removed": removed,
                "gas": ("none" if self.coupler is None else
                        "slabs" if self._slab is not None else "replicated"),
                "gas_bounds": list(self._slab.slabs.bounds) if self._slab is not None else None,
                "gas_reslabs": self._slab.reslabs if self._slab is not None else 0,
                "per_rank": ranks}

    def run(self, until=None, progress=None) -> RunSummary:
        summary = super().run(until=until, progress=progress if self.rank == 0 else None)
        info = self.decomposition_info()
        if info is not None:
            atomic_write_text(self.out_dir / "parallel.json", json.dumps(info, indent=1))
        return summary
