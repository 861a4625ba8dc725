"""Two builds of granulab alternating on the ``bench dem`` bed, best of N, wall and CPU time.

    python benchmarks/bench_dem_builds.py OLD/src NEW/src [--particles 20000] [--steps 1000]
        [--threads 1 2] [--repeats 3] [--cache-old DIR] [--cache-new DIR]

Each run is a fresh process with ``PYTHONPATH=<tree>`` calling ``run_dem_benchmark`` (the
code of ``granulab bench dem``) after its warm-up; it also reports the process CPU seconds
of the timed steps (``time.process_time``), the better measure on a shared machine: a
thread waiting for a core costs wall time, not CPU time.  Order per repeat: for each
thread count, old then new.  Prints one JSON line per run and a summary line (best
particle-steps/s per build and thread count, the 2/1-thread ratio of each build, the
best CPU seconds, the load average before and after).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_CHILD = r"""
import json, sys, time
from granulab.bench import dem as d
import granulab
n, steps, threads = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
# run_dem_benchmark's sequence (make_bed, 20 warm-up steps, timed steps), CPU clock added
spec = d.BedSpec()
model, state, solver, _ = d.make_bed(n, spec, "cpu", threads)
for _ in range(20):
    solver.step(state, spec.dt)
c0 = time.process_time(); t0 = time.perf_counter()
for _ in range(steps):
    solver.step(state, spec.dt)
el = time.perf_counter() - t0; cpu = time.process_time() - c0
print(json.dumps({"src": granulab.__file__, "threads": solver.be.threads, "seconds": el,
                  "cpu_seconds": cpu, "particle_steps_per_s": n * steps / el,
                  "rebuilds": state.contacts.rebuilds}))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cache-old", default=None)
    ap.add_argument("--cache-new", default=None)
    a = ap.parse_args()
    builds = {"old": (a.old, a.cache_old), "new": (a.new, a.cache_new)}
    runs: dict = {}
    load0 = os.getloadavg()
    for rep in range(a.repeats):
        for t in a.threads:
            for name, (src, cache) in builds.items():
                env = dict(os.environ, PYTHONPATH=src)
                if cache:
                    env["GRANULAB_KERNEL_CACHE"] = cache
                out = subprocess.run([sys.executable, "-c", _CHILD, str(a.particles), str(a.steps), str(t)],
                                     env=env, capture_output=True, text=True, check=True).stdout
                r = json.loads(out.strip().splitlines()[-1])
                r.update(build=name, repeat=rep, loadavg=os.getloadavg())
                runs.setdefault((name, t), []).append(r)
                print(json.dumps(r), flush=True)
    summary = {"summary": True, "particles": a.particles, "steps": a.steps,
               "loadavg_before": load0, "loadavg_after": os.getloadavg()}
    for name in builds:
        for t in a.threads:
            rs = runs[(name, t)]
            summary[f"{name}_{t}t_best_M"] = max(r["particle_steps_per_s"] for r in rs) / 1e6
            summary[f"{name}_{t}t_all_M"] = [round(r["particle_steps_per_s"] / 1e6, 3) for r in rs]
            summary[f"{name}_{t}t_best_cpu_s"] = min(r["cpu_seconds"] for r in rs)
        if len(a.threads) >= 2:
            t1, t2 = a.threads[0], a.threads[1]
            summary[f"{name}_ratio_{t2}t_{t1}t"] = summary[f"{name}_{t2}t_best_M"] / summary[f"{name}_{t1}t_best_M"]
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
