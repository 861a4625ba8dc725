"""Run one script on the CPU backend and under numba's CUDA simulator (CPU/GPU parity)."""
from __future__ import annotations

import json
import os
import subprocess
import sys


def run_cpu_and_cudasim(code: str, timeout: float = 300) -> tuple:
    """Run ``code`` (which prints one JSON line last) in two fresh interpreters, with
    NUMBA_ENABLE_CUDASIM=0 and =1; returns (cpu result, simulator result)."""
    res = {}
    for sim in ("0", "1"):
        env = dict(os.environ, NUMBA_ENABLE_CUDASIM=sim)
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                           timeout=timeout)
        assert p.returncode == 0, p.stderr[-3000:]
        res[sim] = json.loads(p.stdout.strip().splitlines()[-1])
    return res["0"], res["1"]
