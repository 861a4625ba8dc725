"""One run of a study, as executed on a dask worker, and the outputs read from its
results directory.

:func:`execute_run` is the task: a pure function of (case TOML, results directory) ->
summary dict.  A run is *finished* only when its directory holds :data:`MARKER`, written
atomically as the very last step; a directory without it is redone: continued from its
last checkpoint when it holds the same case (as ``granulab run --resume DIR`` does),
else started again from scratch.  Each start is recorded in :data:`ATTEMPTS` (pid, host,
time, whether it resumed), so that the study's manifest can count executions.
"""
from __future__ import annotations

import json
import logging
import math
import os
import shutil
import socket
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..io.atomic import atomic_write_text
from .schema import parse_output

log = logging.getLogger(__name__)

#: completion marker of a finished run (JSON: id, case hash, outputs, wall time)
MARKER = "study-done.json"
#: one entry per start of the run (JSON list)
ATTEMPTS = "study-attempts.json"


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def read_json(path: Path, default=None):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return default


def read_marker(run_dir: str | Path) -> dict | None:
    """The completion marker of ``run_dir`` (None when the run is not finished)."""
    return read_json(Path(run_dir) / MARKER)


def attempts(run_dir: str | Path) -> list[dict]:
    """The recorded starts of the run in ``run_dir`` (oldest first)."""
    return read_json(Path(run_dir) / ATTEMPTS, []) or []


def _json_number(v) -> float | int | str | bool | None:
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, int):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _nan_reduce(fn, values):
    """``fn`` over the finite values (NaN when there are none, without a warning)."""
    import numpy as np

    v = values[np.isfinite(values)]
    return fn(v) if v.size else math.nan


def collect_outputs(run_dir: str | Path, outputs: list[str]) -> tuple[dict[str, Any], list[str]]:
    """The values of ``outputs`` (see :mod:`granulab.study.schema`) in ``run_dir``, and a
    message for each one that the run does not have (its value is None)."""
    import numpy as np

    from ..results import Results

    d = Path(run_dir)
    values: dict[str, Any] = {}
    problems: list[str] = []
    stats = summary = analysis = None
    for spec in outputs:
        source, name, stat = parse_output(spec)
        value = None
        if source == "stats":
            if stats is None:  # the stats.csv series (from results.h5 at full precision when there)
                stats = Results(d).series_arrays("dem")
            col = stats.get(name)
            t = stats["time"]
            if col is None or not len(col):
                problems.append(f"{spec}: no column {name!r} in stats.csv; it has: {', '.join(stats)}")
                col = None
            else:
                late = t >= t[0] + 0.5 * (t[-1] - t[0]) - 1e-12
                pick = {"final": lambda c: c[-1], "initial": lambda c: c[0],
                        "mean": lambda c, late=late: _nan_reduce(np.mean, c[late]),
                        "min": lambda c: _nan_reduce(np.min, c), "max": lambda c: _nan_reduce(np.max, c)}[stat]
                value = float(pick(col))
        elif source == "summary":
            if summary is None:
                summary = Results(d).summary()
            if name not in summary:
                problems.append(f"{spec}: not a key of Results.summary(); it has: {', '.join(summary)}")
            else:
                value = summary[name]
        else:
            if analysis is None:
                analysis = read_json(d / "analysis.json", {})
            node: Any = analysis
            for part in name.split("."):
                try:
                    node = node[int(part)] if isinstance(node, list) else node[part]
                except (KeyError, IndexError, ValueError, TypeError):
                    node = KeyError
                    break
            if node is KeyError or isinstance(node, (dict, list)):
                problems.append(f"{spec}: not a number in analysis.json")
            else:
                value = node
        values[spec] = _json_number(value)
    return values, problems


def _can_resume(d: Path, case_toml: str) -> bool:
    from ..io.checkpoint import CheckpointNotFoundError, load_latest_checkpoint

    stored = d / "case.toml"
    if not stored.is_file() or stored.read_text() != case_toml:
        return False
    try:
        load_latest_checkpoint(d)
    except (CheckpointNotFoundError, OSError, ValueError, KeyError):
        return False
    return True


def _clear(d: Path, keep: tuple[str, ...]) -> None:
    for p in d.iterdir():
        if p.name in keep:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def execute_run(run_id: str, case_toml: str, run_dir: str, outputs: list[str]) -> dict[str, Any]:
    """Run one point of a study in ``run_dir`` and return its summary: ``id``, ``status``
    (``done`` or ``failed``: the run diverged), ``outputs``, ``wall_time`` [s] of this
    attempt, ``resumed_from`` [s] (None: from scratch), ``error``, ``problems`` (outputs
    the run lacks).  Already finished (marker present): returns the marker's summary and
    runs nothing.  Other exceptions propagate (dask retries them)."""
    import tomllib

    from ..config import case_from_dict, dump_case
    from ..errors import SimulationDiverged
    from ..simulation import Simulation, latest_checkpoint_time

    t0 = time.perf_counter()
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    done = read_marker(d)
    if done is not None:
        return {**done, "skipped": True}
    case = case_from_dict(tomllib.loads(case_toml))
    case_toml = dump_case(case)  # what Simulation stores as case.toml
    resume = _can_resume(d, case_toml)
    t_resume = latest_checkpoint_time(d) if resume else None
    history = attempts(d) + [{"pid": os.getpid(), "host": socket.gethostname(), "started": _now(),
                              "resumed_from": t_resume}]
    atomic_write_text(d / ATTEMPTS, json.dumps(history, indent=1))
    if not resume:
        _clear(d, keep=(ATTEMPTS,))
    log.info("study run %s: %s in %s", run_id, f"resuming at t = {t_resume:g} s" if resume else "starting", d)
    try:
        if resume:
            try:
                sim = Simulation(d / "case.toml", resume=d)
                summary = sim.run()
            except (OSError, KeyError, ValueError) as err:  # e.g. results.h5 left unreadable by a killed worker
                log.warning("study run %s: cannot resume (%s); starting again", run_id, err)
                _clear(d, keep=(ATTEMPTS,))
                t_resume = None
                sim = Simulation(case, out_dir=d)
                summary = sim.run()
        else:
            sim = Simulation(case, out_dir=d)
            summary = sim.run()
    except SimulationDiverged as err:
        return {"id": run_id, "status": "failed", "error": f"the run diverged: {err}", "outputs": {},
                "wall_time": time.perf_counter() - t0, "resumed_from": t_resume, "problems": []}
    if summary.interrupted:
        raise RuntimeError(f"run {run_id} was interrupted at t = {summary.time:g} s")
    if case.output.hdf5 and not (d / "analysis.json").is_file():
        from ..analysis.run_analysis import write_analysis

        write_analysis(d)  # the report was off, or the run resumed after its end
    values, problems = collect_outputs(d, outputs)
    result = {"id": run_id, "status": "done", "outputs": values, "problems": problems,
              "wall_time": time.perf_counter() - t0, "resumed_from": t_resume, "error": None,
              "sim_time": summary.time, "steps": summary.steps,
              "case_sha256": _sha(case_toml), "finished": _now()}
    atomic_write_text(d / MARKER, json.dumps(result, indent=1))  # the very last write
    return result


def _sha(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()
