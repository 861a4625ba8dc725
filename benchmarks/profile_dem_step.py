"""Per-phase profile of one DEM step on the ``granulab bench dem`` bed (issue 16 item 3).

Usage (prints one JSON object)::

    python benchmarks/profile_dem_step.py [--particles 20000] [--steps 1000] [--threads 2]
        [--warmup 20] [--repeat 1]

Times every part of :meth:`DEMSolver.step` with ``time.perf_counter`` around the calls
(the kernels are wrapped at module level; nothing in the library changes): the drift kick
(with the fused displacement), the rebuild check, the rebuild and its parts (bounds and
blow-up check, binning = cell keys + argsort, re-sort of the particle arrays, cell ranges,
count pass, scan + allocation, fill pass, incoming list, wall mask), the force pass, the
gather, the second kick.  Reported per step in ms (amortised: total / steps) and, for the
rebuild parts, per rebuild; with ``--rebuild-reps N`` also the minimum of each part over N
forced rebuilds at the final positions (the figure least disturbed by a loaded machine;
the re-sort runs on every 10th rebuild only).  A CPU kernel returns when its work is done, so the
wall-clock intervals are exact there; the wrappers add about 1 us per call.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--rebuild-reps", type=int, default=0,
                    help="then force this many rebuilds and report each part's minimum [ms]")
    args = ap.parse_args()

    from granulab.bench.dem import BedSpec, make_bed
    from granulab.dem import neighbors, solver as solver_mod, state as state_mod

    spec = BedSpec()
    model, state, solver, _ = make_bed(args.particles, spec, "cpu", args.threads)
    acc: dict[str, float] = defaultdict(float)
    calls: dict[str, int] = defaultdict(int)
    each: dict[str, list] = defaultdict(list)
    on = [False]

    def timed(name, fn):
        def wrapped(*a, **k):
            if not on[0]:
                return fn(*a, **k)
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                dt = time.perf_counter() - t0
                acc[name] += dt
                calls[name] += 1
                each[name].append(dt)
        return wrapped

    for mod, names in ((solver_mod, ("kick_drift_body", "kick_body", "dem_force_body",
                                     "dem_gather_body", "wall_near_body")),
                       (neighbors, ("cell_key_body", "neighbor_pass_body"))):
        for nm in names:
            if hasattr(mod, nm):
                setattr(mod, nm, timed(nm, getattr(mod, nm)))
    NL = neighbors.NeighborList
    NL.build = timed("rebuild.binning(build)", NL.build)
    NL.finish_build = timed("rebuild.finish_build", NL.finish_build)
    NL.build_incoming = timed("rebuild.build_incoming", NL.build_incoming)
    state_mod.ParticleState.permute = timed("rebuild.resort(permute)", state_mod.ParticleState.permute)
    S = solver_mod.DEMSolver
    S.rebuild_neighbors = timed("rebuild.total", S.rebuild_neighbors)
    S.update_wall_mask = timed("rebuild.wall_mask", S.update_wall_mask)
    S.needs_rebuild = timed("rebuild_check", S.needs_rebuild)
    S.step = timed("step.total", S.step)

    for _ in range(args.warmup):
        solver.step(state, spec.dt)
    r0 = state.contacts.rebuilds
    on[0] = True
    c0 = time.process_time()
    t0 = time.perf_counter()
    for _ in range(args.steps):
        solver.step(state, spec.dt)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    on[0] = False
    rebuilds = state.contacts.rebuilds - r0
    per_step = {k: 1e3 * v / args.steps for k, v in sorted(acc.items())}
    per_rebuild = {k: 1e3 * v / max(rebuilds, 1) for k, v in sorted(acc.items())
                   if k.startswith("rebuild.") or k in ("cell_key_body", "neighbor_pass_body",
                                                         "wall_near_body")}
    forced = {}
    if args.rebuild_reps:  # forced rebuilds at the final positions: each part's minimum
        each.clear()
        on[0] = True
        for _ in range(args.rebuild_reps):
            solver.rebuild_neighbors(state)
        on[0] = False
        forced = {k: 1e3 * min(v) for k, v in sorted(each.items())}
    print(json.dumps({
        "particles": args.particles, "steps": args.steps, "threads": solver.be.threads,
        "threading_layer": os.environ.get("NUMBA_THREADING_LAYER", ""),
        "rebuilds": rebuilds, "wall_s": wall, "process_cpu_s": cpu,
        "particle_steps_per_s": args.particles * args.steps / wall,
        "ms_per_step": per_step, "ms_per_rebuild": per_rebuild, "calls": dict(calls),
        "forced_rebuild_min_ms": forced,
        "loadavg": os.getloadavg(),
    }))


if __name__ == "__main__":
    main()
