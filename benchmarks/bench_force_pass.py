"""The DEM force pass alone, timed call by call (issue 16 item 6: the model ids as
compile-time constants): min and median ms per call and the process CPU seconds.

    python benchmarks/bench_force_pass.py [--particles 20000] [--settle 200] [--calls 300]
        [--threads 1]

Builds the ``bench dem`` bed, runs ``--settle`` steps (the bed closes its contacts), then
calls ``DEMSolver.compute_forces`` (force pass + gather) ``--calls`` times at the same
positions and times each call.  The minimum over many calls is the number least
disturbed by other processes on a shared machine.  Prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--settle", type=int, default=200)
    ap.add_argument("--calls", type=int, default=300)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    import granulab
    from granulab.bench.dem import BedSpec, make_bed

    spec = BedSpec()
    _, state, solver, _ = make_bed(a.particles, spec, "cpu", a.threads)
    for _ in range(a.settle):
        solver.step(state, spec.dt)
    ts = np.empty(a.calls)
    c0 = time.process_time()
    for k in range(a.calls):
        t0 = time.perf_counter()
        solver.compute_forces(state, spec.dt)
        ts[k] = time.perf_counter() - t0
    cpu = time.process_time() - c0
    print(json.dumps({"src": os.path.dirname(granulab.__file__), "threads": solver.be.threads,
                      "particles": a.particles, "calls": a.calls,
                      "contacts_per_particle": 2.0 * float(np.count_nonzero(state.contacts.touch)) / a.particles,
                      "min_ms": 1e3 * ts.min(), "median_ms": 1e3 * float(np.median(ts)),
                      "cpu_ms_per_call": 1e3 * cpu / a.calls, "loadavg": os.getloadavg()}))


if __name__ == "__main__":
    main()
