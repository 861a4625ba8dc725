"""Where the test suite's first compiles go: a pytest plugin that logs every top-level
numba compile (the wrapper or function compiled, wall seconds, the test that caused it).

    PYTHONPATH=benchmarks GRANULAB_KERNEL_CACHE=$(mktemp -d) \\
        bash scripts/test.sh -p compile_times_plugin       # a cold cache: every compile
    python benchmarks/compile_times_plugin.py [LOG_DIR]     # the summary, one JSON line

Each pytest process (an xdist worker too) appends JSON lines to
``$GRANULAB_COMPILE_LOG`` (default ``compile-times``) ``/compiles.<pid>.jsonl``.
Compiles nested in another (the physics functions a wrapper inlines) count in their
caller.  Compiles in subprocesses (CLI runs, MPI ranks, study workers, the CPU side of a
CPU/simulator parity test) are not seen: their test's duration shows them.  Loads from
the kernel cache are not compiles and are not logged (numba's ``numba:compile`` event).
"""
from __future__ import annotations

import collections
import json
import os
import sys
import threading
import time
from pathlib import Path

_local = threading.local()
_out = None


def _log_dir() -> Path:
    return Path(os.environ.get("GRANULAB_COMPILE_LOG", "compile-times"))


def _listener():
    import numba.core.event as ev

    class _Compiles(ev.Listener):
        def on_start(self, event):
            depth = getattr(_local, "depth", 0)
            if depth == 0:
                fn = event.data["dispatcher"].py_func
                _local.name = f"{fn.__module__}.{fn.__name__}"
                _local.t0 = time.perf_counter()
            _local.depth = depth + 1

        def on_end(self, event):
            _local.depth -= 1
            if _local.depth == 0:
                _out.write(json.dumps({"fn": _local.name,
                                       "s": round(time.perf_counter() - _local.t0, 3),
                                       "test": os.environ.get("PYTEST_CURRENT_TEST", "")}) + "\n")
                _out.flush()

    return _Compiles()


def pytest_configure(config):
    global _out
    import numba.core.event as ev

    folder = _log_dir()
    folder.mkdir(parents=True, exist_ok=True)
    _out = open(folder / f"compiles.{os.getpid()}.jsonl", "a")
    ev.register("numba:compile", _listener())


def summary(folder: Path, top: int = 25) -> dict:
    """Total compile seconds, by wrapper variant (``launch``: parallel, ``launch_range``:
    serial), the ``top`` wrappers and the ``top`` tests."""
    rows = [json.loads(line) for p in sorted(folder.glob("compiles.*.jsonl"))
            for line in p.read_text().splitlines() if line.strip()]
    by_fn, by_test, by_kind = collections.Counter(), collections.Counter(), collections.Counter()
    for r in rows:
        by_fn[r["fn"]] += r["s"]
        by_test[r["test"].split(" ")[0]] += r["s"]
        by_kind[r["fn"].rsplit(".", 1)[-1] if r["fn"].startswith("granulab_kernel_") else "other"] += r["s"]
    return {"compiles": len(rows), "total_s": round(sum(by_fn.values()), 1),
            "by_wrapper": {k: round(v, 1) for k, v in by_kind.most_common()},
            "top_functions": {k: round(v, 1) for k, v in by_fn.most_common(top)},
            "top_tests": {k: round(v, 1) for k, v in by_test.most_common(top)}}


if __name__ == "__main__":
    print(json.dumps(summary(Path(sys.argv[1]) if len(sys.argv) > 1 else _log_dir())))
