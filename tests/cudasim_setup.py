"""CPU/GPU parity: run one test function on the CPU backend and under numba's CUDA
simulator, each in a fresh interpreter (the simulator is chosen when numba is imported).

A parity test is real test code: a module-level function ``case(be, *args)`` in the test
file that takes the backend (``get_backend("auto")``: the CPU in one interpreter, the
simulator in the other) and returns JSON-serialisable numbers.  The ``on_backends``
fixture (tests/conftest.py) is :func:`run_on_backends`.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
_RUNNER = """
import importlib, json, sys
sys.path.insert(0, sys.argv[1])
from granulab.backend import get_backend
fn = getattr(importlib.import_module(sys.argv[2]), sys.argv[3])
print(json.dumps(fn(get_backend("auto"), *json.loads(sys.argv[4]))))
"""


def run_on_backends(fn, *args, timeout: float = 300) -> tuple:
    """(CPU result, simulator result) of ``fn(be, *args)``; ``fn`` is a module-level
    function of a test module, ``args`` JSON-serialisable.

    The two interpreters run at the same time (the simulator is one Python thread, the
    CPU side mostly loads compiled kernels: on 2 cores this halves the wall time)."""
    procs = {}
    for sim in ("0", "1"):
        env = dict(os.environ, NUMBA_ENABLE_CUDASIM=sim)
        procs[sim] = subprocess.Popen([sys.executable, "-c", _RUNNER, _TESTS, fn.__module__, fn.__name__,
                                       json.dumps(list(args))], env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
    res = {}
    try:
        for sim, p in procs.items():
            out, err = p.communicate(timeout=timeout)
            assert p.returncode == 0, err[-3000:]
            res[sim] = json.loads(out.strip().splitlines()[-1])
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    return res["0"], res["1"]
