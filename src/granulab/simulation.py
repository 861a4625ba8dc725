"""The run loop: clock, stop criteria, output, checkpoints (DESIGN.md principle 4, 7).

``Simulation(case).run(until=...)`` and ``granulab run case.toml`` do the same thing.
The solver never does I/O; this class schedules it:

* every ``run.output_interval``: a stats row (results.h5 series + stats.csv), a particle
  snapshot (results.h5 + particles/particles_<k>.vtp in particles.pvd);
* every ``run.checkpoint_interval``: an exact checkpoint (all state, contact history,
  wall positions, RNG), the last ``run.checkpoints_kept`` kept;
* Ctrl-C (SIGINT) or SIGTERM: finish the current step, write a checkpoint, stop;
* a blow-up (NaN, particles leaving the domain): stop with the diagnosis; the last
  good checkpoint is kept.

Every file is written atomically.  ``resume=DIR`` continues from the last checkpoint of
``DIR``; on the CPU the continuation is bit-identical to an uninterrupted run.

What is stepped, written and checkpointed comes from the run's subsystems
(:mod:`granulab.subsystems`: dem, gas, coupling, spray, particle_flow, probes, in that
order): this class only schedules their hooks and moves their declared fields to the
files.  The particle snapshot and the ``.vtp`` hold the per-particle fields declared with
``results`` / ``vtk``; a checkpoint holds every subsystem's :meth:`at_checkpoint` arrays
and meta plus all per-particle arrays of the state and the contact list.
"""
from __future__ import annotations

import csv
import io as _io
import logging
import math
import signal
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

from .backend import get_backend
from .backend.device import prefer_threading_layer
from .config import Case, dump_case, load_case
from .dem.particle_source import planned_particle_count
from .errors import SimulationDiverged
from .io import (PvdSeries, ResultsStore, atomic_write_text, load_latest_checkpoint,
                 save_checkpoint, write_vtp)
from .io.checkpoint import CheckpointNotFoundError
from .subsystems import FieldSpec, Outputs, RunContext, Subsystem, build_subsystems
from .subsystems.base import HookLists
from .subsystems.fields import (catalogue_json, checkpoint_exclusions, particle_fields,
                                snapshot_arrays, vtk_point_data)

log = logging.getLogger(__name__)



def _stats_csv_with_row(text: str, row: Mapping[str, float]) -> str:
    """``stats.csv`` text with ``row`` appended (10 significant digits).  The columns are
    the union in order of appearance, as in results.h5's series: a column that appears
    later (the DEM's columns of a bed that starts empty and is poured, a subsystem's
    columns once its first particle is there) is added to the header, the earlier rows'
    cells left empty, and a row without some column leaves that cell empty (both read
    back as NaN, :func:`granulab.results._read_stats_csv`), so every row has the header's
    columns."""
    rows = list(csv.reader(text.splitlines())) if text else []
    header = rows[0] if rows else []
    added = [k for k in row if k not in header]
    buf = _io.StringIO()
    w = csv.writer(buf)
    if added:
        header = header + added
        w.writerow(header)
        w.writerows(r + [""] * (len(header) - len(r)) for r in rows[1:] if r)
    else:
        buf.write(text)
    w.writerow([f"{row[k]:.10g}" if k in row else "" for k in header])
    return buf.getvalue()


@dataclass
class RunSummary:
    """What a run did (returned by :meth:`Simulation.run`)."""

    out_dir: Path
    time: float
    steps: int
    wall_seconds: float
    particle_steps_per_s: float
    interrupted: bool = False


class Simulation:
    """Owns one case's subsystems (model, state, solvers, spray, probes) and its results
    directory; :meth:`run` drives the subsystems' hooks in order
    (:mod:`granulab.subsystems`).  ``threads``: CPU threads (default
    :func:`~granulab.backend.device.default_threads`)."""

    def __init__(self, case: Case | str | Path, out_dir: str | Path | None = None,
                 device: str | None = None, resume: str | Path | None = None,
                 subsystems: Mapping[str, type] | None = None, threads: int | None = None):
        if not isinstance(case, Case):
            case = load_case(case)
        self.case = case
        t_build = _time.perf_counter()
        prefer_threading_layer(planned_particle_count(case))
        self.backend = get_backend(device or case.run.device, threads)
        self.out_dir = Path(resume or out_dir or f"results/{case.case.name}")
        self.resuming = resume is not None
        self.dt = case.run.dt
        self.context = RunContext(case, self.backend, self.dt)
        #: the run's subsystems in run order (``subsystems``: a registry to use instead
        #: of :data:`granulab.subsystems.SUBSYSTEMS`, e.g. with a test's own subsystem)
        self.subsystems: list[Subsystem] = build_subsystems(case, self.context, subsystems)
        self._hooks = HookLists.of(self.subsystems)
        self.particle_fields: list[FieldSpec] = particle_fields(self.subsystems)
        # per-particle fields declared checkpointed=False: left out of every checkpoint
        self._checkpoint_skip = checkpoint_exclusions(self.particle_fields)
        dem = self.context.get("dem")
        self.dem = dem
        self.model, self.state, self.rng = dem.model, dem.state, dem.rng
        self.solver, self.flow = dem.solver, dem.flow
        gas, coupling = self.context.get("gas"), self.context.get("coupling")
        self.gas = gas.solver if gas is not None else None
        self.coupler = coupling.coupler if coupling is not None else None
        spray = self.context.get("spray")
        self.spray = spray.spray if spray is not None else None
        probes = self.context.get("probes")
        self.probes = probes.probes if probes is not None else {}
        self.n_output = max(1, round(case.run.output_interval / self.dt))
        self.n_checkpoint = max(1, round(case.run.checkpoint_interval / self.dt))
        self._stop_requested = False
        self._store: ResultsStore | None = None
        self._pvd: PvdSeries | None = None
        self._log_handler: logging.Handler | None = None
        self.outputs: Outputs | None = None
        self.build_seconds = _time.perf_counter() - t_build

    def subsystem(self, name: str) -> Subsystem | None:
        """The active subsystem ``name`` (None when the case does not use it)."""
        return self.context.get(name)

    @classmethod
    def from_toml(cls, path: str | Path, **kw) -> "Simulation":
        return cls(load_case(path), **kw)

    # ------------------------------------------------------------------ results dir
    def _open_outputs(self) -> None:
        d = self.out_dir
        (d / "particles").mkdir(parents=True, exist_ok=True)
        self._log_handler = logging.FileHandler(d / "log.txt", mode="a" if self.resuming else "w")
        self._log_handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        logging.getLogger("granulab").addHandler(self._log_handler)
        logging.getLogger("granulab").setLevel(logging.INFO)
        log.info("case built in %.3g s (%d particles; DEM %s)", self.build_seconds, self.state.n,
                 ", ".join(f"{k} {v:.3g} s" for k, v in self.model.build_timings.items()))
        if self.resuming:
            ck = load_latest_checkpoint(d)
            self._restore(ck)
            log.info("resumed from checkpoint step %d, t = %.6g s", ck.step, ck.time)
        else:
            atomic_write_text(d / "case.toml", dump_case(self.case))
        t0 = self.state.time
        if self.case.output.hdf5:
            self._store = ResultsStore(d / "results.h5", mode="a" if self.resuming else "w")
            if self.resuming:
                self._store.truncate_after(t0)
            else:
                self._store.set_case_toml(dump_case(self.case))
            # what each stored field is (name, location, shape, dtype, unit, ...): Results.fields()
            self._store.attrs["fields"] = catalogue_json(self.subsystems)
        if self.case.output.vtk:
            self._pvd = PvdSeries(d / "particles.pvd", mode="a" if self.resuming else "w",
                                  restart_time=t0 if self.resuming else None)
        self.outputs = Outputs(d, self._store, bool(self.case.output.vtk),
                               restart_time=t0 if self.resuming else None)
        self.context.outputs = self.outputs
        for sub in self._hooks["at_open"]:
            sub.at_open(self.outputs)
        if self.resuming:
            self._truncate_csv(d / "stats.csv", t0)

    def _close_outputs(self) -> None:
        if self._store is not None:
            self._store.close()
            self._store = None
        if self._log_handler is not None:
            logging.getLogger("granulab").removeHandler(self._log_handler)
            self._log_handler.close()
            self._log_handler = None

    @staticmethod
    def _truncate_csv(path: Path, t: float) -> None:
        if not path.exists():
            return
        rows = list(csv.reader(path.read_text().splitlines()))
        if not rows:
            return
        # keep the rows up to and including t (the row at the checkpoint's time was written
        # before the checkpoint and is not written again), as ResultsStore.truncate_after
        # does; the tolerance covers the 10 digits of the csv, far below an output interval
        kept = [rows[0]] + [r for r in rows[1:] if r and float(r[0]) <= t + 1e-9 * abs(t) + 1e-15]
        buf = _io.StringIO()
        csv.writer(buf).writerows(kept)
        atomic_write_text(path, buf.getvalue())

    # ------------------------------------------------------------------ stats, snapshots
    def stats(self) -> dict[str, float]:
        """One row of bulk statistics of the current state: ``time`` and each subsystem's
        :meth:`~granulab.subsystems.Subsystem.stats` columns, in run order."""
        row = {"time": self.state.time}
        for sub in self._hooks["stats"]:
            row.update(sub.stats())
        return row

    def _write_output(self) -> None:
        st = self.state
        row = self.stats()
        path = self.out_dir / "stats.csv"
        atomic_write_text(path, _stats_csv_with_row(path.read_text() if path.exists() else "", row))
        if self._store is not None:
            self._store.append_series("dem", st.time, {k: v for k, v in row.items() if k != "time"})
        fields = self.particle_fields
        host = snapshot_arrays(st, fields)  # before the hooks: the spray drain edits its slots
        index = int(round(st.time / self.case.run.output_interval))
        for sub in self._hooks["at_output"]:
            sub.at_output(self.outputs, st.time, index)
        if self._store is not None:
            self._store.write_snapshot("particles", st.time,
                                       {f.name: host[f.name] for f in fields if f.results})
            self._store.flush()
        if self._pvd is not None:
            f = self.out_dir / "particles" / f"particles_{index:06d}.vtp"
            write_vtp(f, host["x"], vtk_point_data(host, fields), time=st.time)
            self._pvd.add(st.time, f)

    # ------------------------------------------------------------------ checkpoints
    def checkpoint(self) -> Path:
        """Write a checkpoint: each subsystem's :meth:`at_checkpoint` arrays and meta,
        then every per-particle array of the state (declared fields; those declared
        ``checkpointed=False`` left out) and the contact list."""
        st = self.state
        arrays: dict = {}
        meta: dict = {}
        for sub in self._hooks["at_checkpoint"]:
            sub_arrays, sub_meta = sub.at_checkpoint()
            for what, have, new in (("array", arrays, sub_arrays), ("meta key", meta, sub_meta)):
                clash = set(have) & set(new)
                if clash:
                    raise ValueError(f"subsystem {sub.name!r}: checkpoint {what} {sorted(clash)} "
                                     "already written by another subsystem")
            arrays.update(sub_arrays)
            meta.update(sub_meta)
        skip = self._checkpoint_skip
        arrays.update({k: v for k, v in st.to_host().items() if k not in skip and k not in arrays})
        return save_checkpoint(self.out_dir, st.step_count, st.time, arrays, meta,
                               keep=self.case.run.checkpoints_kept)

    def _restore(self, ck) -> None:
        st = self.state
        st.load_host(ck.arrays, ck.time, ck.step, bool(ck.meta["contacts_valid"]))
        for sub in self._hooks["restore"]:
            sub.restore(ck.arrays, ck.meta)

    # ------------------------------------------------------------------ run
    def _on_signal(self, signum, _frame) -> None:
        log.warning("signal %d received: checkpointing and stopping after this step", signum)
        self._stop_requested = True

    def run(self, until: float | None = None,
            progress: Callable[[float, float, int, float], None] | None = None) -> RunSummary:
        """Advance to ``until`` (default ``run.end_time``) [s]; returns a :class:`RunSummary`.

        Each step k (0-based count of steps done): every subsystem's ``before_dem_step(k)``
        (the coupling advances the gas when a coupling interval starts, then
        ``after_gas_step(k)``), the DEM step, the clock t = (k+1) dt, every
        ``after_dem_step(k+1, t)`` (spray, pour/outlets, probes), then output and
        checkpoint when due, progress, and a requested stop."""
        end = float(until if until is not None else self.case.run.end_time)
        self._open_outputs()
        st, dt = self.state, self.dt
        n_end = int(math.floor(end / dt + 1e-9))
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            for s in old:
                signal.signal(s, self._on_signal)
        except ValueError:  # not in the main thread
            old = {}
        t_wall0 = _time.perf_counter()
        steps0 = st.step_count
        interrupted = False
        hooks = self._hooks
        before, after_gas, after = hooks["before_dem_step"], hooks["after_gas_step"], hooks["after_dem_step"]
        advance = self.dem.advance
        try:
            if not self.resuming:
                for sub in hooks["at_start"]:
                    sub.at_start()
                self._write_output()
                self.checkpoint()
            while st.step_count < n_end:
                k = st.step_count
                gas_stepped = False
                for sub in before:
                    gas_stepped = bool(sub.before_dem_step(k)) or gas_stepped
                if gas_stepped:
                    for sub in after_gas:
                        sub.after_gas_step(k)
                advance()
                k = st.step_count
                st.time = k * dt  # no drift of the clock over millions of steps
                for sub in after:
                    sub.after_dem_step(k, st.time)
                if k % self.n_output == 0:
                    self._write_output()
                if k % self.n_checkpoint == 0:
                    self.checkpoint()
                if progress is not None and (k % 50 == 0 or k == n_end):
                    el = _time.perf_counter() - t_wall0
                    progress(st.time, end, k, st.n * (k - steps0) / max(el, 1e-9))
                if self._stop_requested:
                    self.checkpoint()
                    interrupted = True
                    break
        except SimulationDiverged as err:
            log.error("run stopped: %s (last checkpoint kept in %s)", err,
                      self.out_dir / "checkpoints")
            raise
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            if not interrupted and st.step_count >= n_end and st.step_count % self.n_checkpoint:
                try:
                    self.checkpoint()
                except Exception:  # pragma: no cover - best effort at the end
                    log.exception("final checkpoint failed")
            for sub in hooks["at_end"]:
                try:
                    sub.at_end()
                except Exception:  # pragma: no cover - best effort at the end
                    log.exception("subsystem %s: at_end failed", sub.name)
            el = _time.perf_counter() - t_wall0
            log.info("run %s: t = %.6g s, %d steps, wall %.1f s, %.3g particle-steps/s",
                     "interrupted" if interrupted else "stopped", st.time, st.step_count, el,
                     st.n * (st.step_count - steps0) / max(el, 1e-9))
            self._close_outputs()
        if self.case.output.report and st.step_count > steps0:
            self.write_report()
        el = _time.perf_counter() - t_wall0
        return RunSummary(self.out_dir, st.time, st.step_count, el,
                          st.n * (st.step_count - steps0) / max(el, 1e-9), interrupted)

    def write_report(self) -> Path | None:
        """(Re)write ``analysis.json`` and ``report.html``; a failure is logged, never
        fatal to the run."""
        try:
            from .analysis.run_analysis import write_analysis
            from .report import write_report

            if self.case.output.hdf5:
                write_analysis(self.out_dir)

            return write_report(self.out_dir)
        except Exception:  # noqa: BLE001 - the results themselves are safe on disk
            log.exception("report.html could not be written (rebuild with `granulab report %s`)",
                          self.out_dir)
            return None


def latest_checkpoint_time(out_dir: str | Path) -> float | None:
    try:
        return load_latest_checkpoint(out_dir).time
    except CheckpointNotFoundError:
        return None
