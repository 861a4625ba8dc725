"""Run a study on dask.distributed: :func:`run_study`.

Each run is one task (:func:`~granulab.study.runner.execute_run`: case TOML + results
directory -> summary dict) in ``<out>/runs/<run-id>/``.  The runs execute on

* a ``LocalCluster`` (default): ``workers`` processes (``processes=True``) of one dask
  thread each, every worker with ``NUMBA_NUM_THREADS = threads_per_worker``; the rule is
  ``workers = max(1, cores // threads_per_worker)``, so the runs never oversubscribe the
  cores (this 2-core machine: 2 workers x 1 thread).  One simulation per worker process:
  numba's parallel kernels belong to the process, not to a dask thread;
* an existing scheduler (``scheduler = "tcp://host:8786"``, ``--scheduler``): a
  dask-jobqueue or ``dask scheduler`` / ``dask worker --nthreads 1`` cluster, whose
  workers see the study's output directory (a shared file system) and whose
  environment sets ``NUMBA_NUM_THREADS``.

A run whose worker dies (killed, out of memory) is started again up to ``retries`` times
(the LocalCluster scheduler's ``allowed_failures``; an external scheduler applies its
own ``distributed.scheduler.allowed-failures``), as is a run that raised (dask's
``retries=``); the new attempt continues from the run's last checkpoint.  A run that
still fails is recorded with its error in ``<out>/manifest.json`` and the study goes on.
Finished runs (their directory holds the completion marker) are never redone: running
the same study again does only what is left.
"""
from __future__ import annotations

import contextlib
import json
import logging
import os
import time
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

from ..errors import CaseError
from ..io.atomic import atomic_write_text
from .loader import load_study
from .plan import PlannedRun, plan_runs, resolve_base, varied_keys
from .runner import attempts, collect_outputs, execute_run, read_marker
from .schema import StudySpec
from .summary import write_summary

log = logging.getLogger(__name__)

__all__ = ["StudyResult", "run_study", "default_workers", "MANIFEST"]

MANIFEST = "manifest.json"


@dataclass
class StudyResult:
    """What :func:`run_study` did: the output directory, one record per run (``id``,
    ``dir``, ``overrides``, ``status`` done | failed | pending, ``attempts``, ``wall_time``
    [s], ``error``, ``outputs``), the runs executed by this call and the summary files."""

    out_dir: Path
    runs: list[dict[str, Any]]
    executed: list[str] = field(default_factory=list)
    summary_csv: Path | None = None
    summary_html: Path | None = None

    @property
    def failed(self) -> list[str]:
        return [r["id"] for r in self.runs if r["status"] == "failed"]

    @property
    def complete(self) -> bool:
        return all(r["status"] == "done" for r in self.runs)


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def default_workers(threads_per_worker: int, cores: int | None = None) -> int:
    """LocalCluster workers: ``max(1, cores // threads_per_worker)``."""
    return max(1, (cores or available_cores()) // max(1, threads_per_worker))


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class _Manifest:
    """``<out>/manifest.json``: every run with status, attempts, wall time, error;
    rewritten atomically on each change."""

    def __init__(self, out: Path, spec: StudySpec, runs: list[PlannedRun], keys: list[str]):
        self.path = out / MANIFEST
        old = {}
        if self.path.is_file():
            try:
                old = {r["id"]: r for r in json.loads(self.path.read_text()).get("runs", [])}
            except (ValueError, KeyError, TypeError):
                old = {}
        self.data = {"study": spec.name, "description": spec.description, "source": spec.source,
                     "base": str(resolve_base(spec.base, spec.source)), "outputs": spec.outputs,
                     "varied_keys": keys, "updated": _now(), "runs": []}
        self.by_id: dict[str, dict] = {}
        for r in runs:
            rec = {"id": r.id, "dir": f"runs/{r.id}", "overrides": r.overrides, "status": "pending",
                   "attempts": 0, "wall_time": None, "error": None, "outputs": {}}
            prev = old.get(r.id)
            if prev is not None:
                rec.update({k: prev.get(k) for k in ("status", "error", "wall_time") if k in prev})
                if rec["status"] not in ("done", "failed"):
                    rec["status"] = "pending"
            self.data["runs"].append(rec)
            self.by_id[r.id] = rec

    def write(self) -> None:
        self.data["updated"] = _now()
        atomic_write_text(self.path, json.dumps(self.data, indent=1, default=str))


def _check_finished(out: Path, runs: list[PlannedRun], where: str) -> dict[str, dict]:
    """The markers of the finished runs; a marker of another case is an error (the study
    file changed under the same output directory)."""
    done = {}
    for r in runs:
        m = read_marker(out / "runs" / r.id)
        if m is None:
            continue
        if m.get("case_sha256") != r.case_sha256:
            raise CaseError(f"{where}{out / 'runs' / r.id} holds a finished run of a different case "
                            "(the study file or its base case changed); use another output directory "
                            "(--out) or remove that run's directory")
        done[r.id] = m
    return done


def _start_client(spec: StudySpec, scheduler: str | None, workers: int | None, threads: int):
    import dask
    from distributed import Client, LocalCluster

    address = scheduler or spec.cluster.scheduler
    if address:
        log.info("study: connecting to the dask scheduler at %s", address)
        return Client(address, timeout="30s"), None
    n = workers or spec.cluster.workers or default_workers(threads)
    log.info("study: LocalCluster of %d worker process(es) x 1 run, NUMBA_NUM_THREADS = %d", n, threads)
    # NUMBA_NUM_THREADS in the environment the worker processes are spawned with: set
    # later (the nanny's env=), it would come after a script's top-level imports re-run
    # in the spawned process (numba then started with its default and refuses the change)
    # (and GRANULAB_THREADS, the CPU backend's default: one set for the caller must not
    # ask a worker for more threads than its NUMBA_NUM_THREADS)
    run_env = {"NUMBA_NUM_THREADS": str(threads), "GRANULAB_THREADS": str(threads)}
    env = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **run_env}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=run_env,
                               memory_limit=spec.cluster.memory_limit, dashboard_address=None,
                               scheduler_kwargs={"allowed_failures": spec.cluster.retries},
                               silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _error_text(err: BaseException, retries: int) -> str:
    from distributed import KilledWorker

    if isinstance(err, KilledWorker):
        return (f"the worker process running it died (killed or out of memory) on each of "
                f"{retries + 1} attempt(s); run the study again to continue it from its last checkpoint")
    return f"{type(err).__name__}: {err}"


def run_study(study: str | Path | StudySpec | dict, *, out: str | Path | None = None, scheduler: str | None = None,
              workers: int | None = None, threads_per_worker: int | None = None, dry_run: bool = False,
              progress: Callable[[int, int, int, dict], None] | None = None) -> StudyResult:
    """Run (or continue) the study ``study`` (a study file, a :class:`StudySpec` or the
    dict of a parsed study file).

    ``out``: output directory (default the study's ``out``, else results/studies/<name>);
    ``scheduler``: address of a running dask scheduler (default the study's, else a
    LocalCluster); ``workers``, ``threads_per_worker``: override the study's
    ``[cluster]``; ``dry_run``: validate and plan, run and write nothing;
    ``progress(done, failed, total, record)``: called as each run ends.

    Every point is validated against the case schema before anything runs
    (:class:`~granulab.errors.CaseError`, exit code 2 in the CLI).  Runs that fail are
    recorded (``StudyResult.failed``) and the others go on."""
    if isinstance(study, dict):
        from .loader import study_from_dict

        spec = study_from_dict(study)  # paths relative to the current directory
    else:
        spec = study if isinstance(study, StudySpec) else load_study(study)
    where = f"{spec.source}: " if spec.source else ""
    runs = plan_runs(spec)
    keys = varied_keys(spec)
    out_dir = Path(out or spec.out or Path("results") / "studies" / spec.name)
    threads = threads_per_worker or spec.cluster.threads_per_worker
    finished = _check_finished(out_dir, runs, where) if out_dir.is_dir() else {}
    todo = [r for r in runs if r.id not in finished]
    log.info("study %s: %d runs, %d finished, %d to run -> %s", spec.name, len(runs), len(finished),
             len(todo), out_dir)
    if dry_run:
        recs = [{"id": r.id, "dir": str(out_dir / "runs" / r.id), "overrides": r.overrides,
                 "status": "done" if r.id in finished else "pending",
                 "attempts": len(attempts(out_dir / "runs" / r.id)), "wall_time": None, "error": None,
                 "outputs": {}} for r in runs]
        return StudyResult(out_dir, recs)
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    man = _Manifest(out_dir, spec, runs, keys)
    for r in runs:
        rec = man.by_id[r.id]
        rec["attempts"] = len(attempts(out_dir / "runs" / r.id))
        if r.id in finished:
            m = finished[r.id]
            rec.update(status="done", error=None, wall_time=m.get("wall_time"))
        elif rec["status"] == "done":  # marker gone: the run is redone
            rec["status"] = "pending"
    man.write()
    executed: list[str] = []
    if todo:
        with _environment_kept("NUMBA_NUM_THREADS", "GRANULAB_THREADS"):
            executed = _execute(spec, todo, out_dir, man, scheduler, workers, threads, progress, len(runs))
    # the outputs of every finished run (recomputed when the study's outputs changed)
    for r in runs:
        rec = man.by_id[r.id]
        if rec["status"] != "done":
            continue
        m = read_marker(out_dir / "runs" / r.id) or {}
        vals = m.get("outputs") or {}
        if set(vals) != set(spec.outputs):
            vals, problems = collect_outputs(out_dir / "runs" / r.id, spec.outputs)
            for p in problems:
                log.warning("study run %s: %s", r.id, p)
        rec["outputs"] = vals
    man.write()
    info = {"name": spec.name, "description": spec.description, "base": man.data["base"]}
    csv_path, html_path = write_summary(out_dir, info, man.data["runs"], keys, spec.outputs)
    n_failed = sum(1 for r in man.data["runs"] if r["status"] != "done")
    log.info("study %s: %d of %d runs finished%s; summary in %s", spec.name, len(runs) - n_failed, len(runs),
             f", {n_failed} failed" if n_failed else "", csv_path)
    return StudyResult(out_dir, man.data["runs"], executed, csv_path, html_path)


@contextlib.contextmanager
def _environment_kept(*names: str):
    """Restore the calling process's environment variables ``names`` afterwards: the dask
    nanny applies ``pre-spawn-environ`` with ``os.environ.update`` in *this* process and never
    undoes it, and a NUMBA_NUM_THREADS left behind makes numba refuse the next compile here
    ("Cannot set NUMBA_NUM_THREADS to a different value once the threads have been launched")."""
    saved = {n: os.environ.get(n) for n in names}
    try:
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v


def _execute(spec: StudySpec, todo: list[PlannedRun], out_dir: Path, man: _Manifest, scheduler, workers,
             threads: int, progress, total: int) -> list[str]:
    from distributed import as_completed

    client, cluster = _start_client(spec, scheduler, workers, threads)
    executed = []
    n_done = sum(1 for r in man.data["runs"] if r["status"] == "done")
    n_failed = 0
    # On the LocalCluster at most one run per worker is submitted at a time: a worker then
    # holds only the run it executes, so a worker that dies takes no queued run with it,
    # and a freed worker gets the next run at once.  To an external scheduler every run
    # goes at once (an adaptive dask-jobqueue cluster scales with the queue).
    limit = max(1, len(cluster.workers)) if cluster is not None else len(todo)
    try:
        token = uuid.uuid4().hex[:8]
        futures: dict = {}
        queue = list(todo)
        pending = as_completed()

        def submit_next() -> None:
            r = queue.pop(0)
            d = (out_dir / "runs" / r.id).resolve()
            fut = client.submit(execute_run, r.id, r.case_toml, str(d), spec.outputs,
                                key=f"granulab-study-{r.id}-{token}", pure=False, retries=spec.cluster.retries)
            futures[fut] = (r, time.perf_counter())
            pending.add(fut)
            man.by_id[r.id].update(status="submitted", error=None)

        while queue and len(futures) < limit:
            submit_next()
        man.write()
        for fut in pending:
            r, t_submit = futures[fut]
            rec = man.by_id[r.id]
            executed.append(r.id)
            try:
                res = fut.result()
            except Exception as err:  # noqa: BLE001 - every failure is recorded, the study goes on
                res = {"status": "failed", "error": _error_text(err, spec.cluster.retries),
                       "wall_time": time.perf_counter() - t_submit}
            rec.update(status=res["status"], error=res.get("error"), wall_time=res.get("wall_time"),
                       attempts=len(attempts(out_dir / "runs" / r.id)))
            for p in res.get("problems") or ():
                log.warning("study run %s: %s", r.id, p)
            if rec["status"] == "done":
                n_done += 1
                log.info("study run %s done in %.1f s (%d/%d)", r.id, rec["wall_time"] or 0.0, n_done, total)
            else:
                n_failed += 1
                log.error("study run %s failed: %s", r.id, rec["error"])
            if queue:
                submit_next()
            man.write()
            if progress is not None:
                progress(n_done, n_failed, total, rec)
    finally:
        for rec in man.data["runs"]:
            if rec["status"] == "submitted":  # interrupted before it ended
                rec["status"] = "pending"
        man.write()
        client.close()
        if cluster is not None:
            cluster.close()
    return executed
