"""Where the test suite's wall time goes: a pytest plugin that logs each test's start and
end (wall clock, the worker) and a sampler of the machine's CPU use, so that the idle
core-seconds can be put against the tests that ran while they were idle.

    PYTHONPATH=benchmarks GRANULAB_TIMELINE=DIR bash scripts/test.sh -p timeline_plugin
    python benchmarks/timeline_plugin.py DIR      # the summary, one JSON object

Each pytest process appends JSON lines to ``DIR/tests.<pid>.jsonl`` (nodeid, worker,
start, end); the controller (the process without an xdist worker id) samples
``/proc/stat`` every second into ``DIR/cpu.jsonl`` (user, nice, system, idle jiffies: a
niced background job shows as nice, not as the tests' use).  The summary gives, per test
file, its wall seconds and the core-seconds the machine left idle (idle + nice) while it
ran, split evenly between the tests running at that second.
"""
from __future__ import annotations

import collections
import json
import os
import sys
import threading
import time
from pathlib import Path

import pytest


def _dir() -> Path:
    return Path(os.environ.get("GRANULAB_TIMELINE", "timeline"))


def _cpu_sample() -> dict:
    with open("/proc/stat") as fh:
        f = fh.readline().split()[1:]
    user, nice, system, idle, iowait = (int(v) for v in f[:5])
    return {"t": time.time(), "user": user, "nice": nice, "system": system, "idle": idle + iowait}


def _sampler(path: Path, stop: threading.Event) -> None:
    with path.open("a") as fh:
        while not stop.wait(1.0):
            fh.write(json.dumps(_cpu_sample()) + "\n")
            fh.flush()


_stop = threading.Event()


def pytest_configure(config):
    d = _dir()
    d.mkdir(parents=True, exist_ok=True)
    config._timeline_file = (d / f"tests.{os.getpid()}.jsonl").open("a")
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        threading.Thread(target=_sampler, args=(d / "cpu.jsonl", _stop), daemon=True).start()


def pytest_unconfigure(config):
    _stop.set()
    fh = getattr(config, "_timeline_file", None)
    if fh is not None:
        fh.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    t0 = time.time()
    yield
    fh = item.config._timeline_file
    fh.write(json.dumps({"nodeid": item.nodeid, "worker": os.environ.get("PYTEST_XDIST_WORKER", "main"),
                         "start": t0, "end": time.time()}) + "\n")
    fh.flush()


def summary(d: Path) -> dict:
    tests = [json.loads(line) for p in d.glob("tests.*.jsonl") for line in p.open()]
    cpu = [json.loads(line) for line in (d / "cpu.jsonl").open()]
    per_s = []
    for a, b in zip(cpu, cpu[1:]):
        tot = sum(b[k] - a[k] for k in ("user", "nice", "system", "idle")) or 1
        cores = os.cpu_count() or 2
        free = (b["idle"] - a["idle"] + b["nice"] - a["nice"]) / tot * cores * (b["t"] - a["t"])
        per_s.append((a["t"], b["t"], free))
    wall = collections.Counter()
    idle = collections.Counter()
    for t in tests:
        wall[t["nodeid"].split("::")[0]] += t["end"] - t["start"]
    for a, b, free in per_s:
        running = [t for t in tests if t["start"] < b and t["end"] > a]
        if not running:
            idle["(no test)"] += free
        for t in running:
            idle[t["nodeid"].split("::")[0]] += free / len(running)
    files = sorted(wall, key=lambda f: -idle[f])
    return {"idle_core_s": round(sum(f for _, _, f in per_s), 1),
            "span_s": round(per_s[-1][1] - per_s[0][0], 1) if per_s else 0.0,
            "by_file": {f: {"wall_s": round(wall[f], 1), "idle_core_s": round(idle[f], 1)} for f in files},
            "outside_tests_idle_core_s": round(idle["(no test)"], 1)}


if __name__ == "__main__":
    print(json.dumps(summary(Path(sys.argv[1] if len(sys.argv) > 1 else "timeline")), indent=1))
