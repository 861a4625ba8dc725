"""First-compile seconds of one shipped case's kernels, from an empty kernel cache.

    python benchmarks/cold_compile.py dem/settling [--steps 5]

Builds the case (no VTK, HDF5 or report) on the CPU, runs ``--steps`` steps with every
kernel launched through its parallel wrapper (``SERIAL_BELOW = 0``), then ``--steps``
more through the serial one, and prints one JSON line: the seconds of each part (the
compiles dominate both; a warm cache runs them in well under a second).  Each call uses
a fresh temporary kernel cache, removed afterwards, so old and new builds compare cold
(``PYTHONPATH=OLD/src python benchmarks/cold_compile.py CASE`` then ``NEW/src``).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("case", help="shipped case name, e.g. dem/settling")
    ap.add_argument("--steps", type=int, default=5)
    a = ap.parse_args()
    cache = tempfile.mkdtemp(prefix="granulab-cold-")
    os.environ["GRANULAB_KERNEL_CACHE"] = cache  # before granulab is imported
    try:
        import granulab
        import granulab.backend.launcher as launcher
        from granulab.cli import CASES_DIR
        from granulab.config import load_case
        from granulab.simulation import Simulation

        case = load_case(CASES_DIR / f"{a.case}.toml")
        case.output.vtk = case.output.hdf5 = case.output.report = False
        t0 = time.perf_counter()
        sim = Simulation(case, out_dir=os.path.join(cache, "out"), device="cpu")
        t1 = time.perf_counter()
        launcher.SERIAL_BELOW = launcher.LIGHT_SERIAL_BELOW = 0
        sim.run(until=a.steps * sim.dt)
        t2 = time.perf_counter()
        launcher.SERIAL_BELOW = launcher.LIGHT_SERIAL_BELOW = 10 ** 12
        sim.run(until=2 * a.steps * sim.dt)
        t3 = time.perf_counter()
        print(json.dumps({"src": os.path.dirname(granulab.__file__), "case": a.case,
                          "particles": int(sim.state.n), "threads": sim.backend.threads,
                          "build_s": round(t1 - t0, 1), "parallel_s": round(t2 - t1, 1),
                          "then_serial_s": round(t3 - t2, 1), "both_s": round(t3 - t1, 1),
                          "loadavg": os.getloadavg()}))
    finally:
        shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
