"""Alternating best-of-N series: granulab vs LIGGGHTS on the identical dense bed.

    python benchmarks/bench_dem_series.py --particles 20000 --steps 1000 --repeats 3 [--threads 1]

Prints one JSON line per run and a final summary line with the best of each and the
ratio, plus the load average before and after (timings on a loaded machine mean little).
"""
from __future__ import annotations

import argparse
import json
import os
from granulab.bench.dem import BedSpec, run_dem_benchmark, run_liggghts_bed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=0,
                    help="granulab threads = LIGGGHTS MPI ranks (default: all cores)")
    a = ap.parse_args()
    spec = BedSpec()
    procs = a.threads or os.cpu_count() or 1
    best_g, best_l = 0.0, 0.0
    load0 = os.getloadavg()
    for rep in range(a.repeats):
        g = run_dem_benchmark(a.particles, a.steps, a.device, threads=procs, spec=spec)
        best_g = max(best_g, g["particle_steps_per_s"])
        print(json.dumps({"run": rep, "code": "granulab", **g}), flush=True)
        r = run_liggghts_bed(a.particles, a.steps, spec, procs)
        best_l = max(best_l, r.get("liggghts_particle_steps_per_s") or 0.0)
        print(json.dumps({"run": rep, "code": "liggghts", **r}), flush=True)
    print(json.dumps({"summary": True, "particles": a.particles, "steps": a.steps, "cores": procs,
                      "granulab_best_particle_steps_per_s": best_g,
                      "liggghts_best_particle_steps_per_s": best_l,
                      "ratio": best_g / best_l if best_l else None,
                      "loadavg_before": load0, "loadavg_after": os.getloadavg()}))


if __name__ == "__main__":
    main()
