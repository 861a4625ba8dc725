"""Where a DEM force pass goes, on a run's own state (issue 16; benchmarks/README.md
"Session 16"): the force pass and gather (``DEMSolver.compute_forces``) on the latest
checkpoint of a results directory, then with the radii halved (the same neighbour pairs,
none touching) and with an empty neighbour list.  The differences give the cost per
particle, per listed pair and per contact.  Best of ``--reps`` calls; one JSON line.

    python benchmarks/bench_force_split.py RESULTS_DIR [--reps 12]

RESULTS_DIR is copied (case and latest checkpoint) into a temporary directory; it is not
written.
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("results", type=Path)
    ap.add_argument("--reps", type=int, default=12)
    a = ap.parse_args()
    from granulab.config import load_case
    from granulab.simulation import Simulation

    src = a.results
    latest = (src / "checkpoints" / "latest").read_text().strip()
    with tempfile.TemporaryDirectory(prefix="granulab-fsplit-") as tmp:
        wd = Path(tmp)
        (wd / "checkpoints").mkdir()
        shutil.copy(src / "checkpoints" / latest, wd / "checkpoints")
        (wd / "checkpoints" / "latest").write_text(latest + "\n")
        shutil.copy(src / "case.toml", wd / "case.toml")
        case = load_case(wd / "case.toml")
        case.output.hdf5 = False
        case.output.report = False
        sim = Simulation(case, device="cpu", resume=wd)
        sim._open_outputs()  # restores the checkpoint
        st, dem = sim.state, sim.solver
        nl = st.contacts

        def best() -> float:
            ts = []
            for _ in range(a.reps):
                t0 = time.perf_counter()
                dem.compute_forces(st, sim.dt)
                ts.append(time.perf_counter() - t0)
            return min(ts)

        pairs, touching = nl.pairs, int(nl.touching().sum())
        full = best()
        r0 = st.radius.copy()
        st.radius[...] = 0.5 * r0
        apart = best()
        st.radius[...] = r0
        nl.start = np.zeros_like(nl.start)
        nl.j = np.zeros(0, np.int32)
        nl.build_incoming()
        empty = best()
        sim._close_outputs()
    n = st.n
    print(json.dumps({"benchmark": "force_split", "results": str(src), "checkpoint": latest,
                      "particles": n, "pairs": pairs, "touching": touching, "threads": sim.backend.threads,
                      "full_ms": 1e3 * full, "pairs_no_contact_ms": 1e3 * apart, "no_pairs_ms": 1e3 * empty,
                      "ns_per_particle": 1e9 * empty / n,
                      "ns_per_pair": 1e9 * (apart - empty) / max(pairs, 1),
                      "ns_per_contact": 1e9 * (full - apart) / max(touching, 1)}))


if __name__ == "__main__":
    main()
