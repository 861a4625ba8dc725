"""Weak scaling of the MPI decomposition (granulab.parallel): the dense settling bed of
``granulab bench dem`` (Hertz + Mindlin + constant-torque rolling, FCC at 1.001 d) with
``--per-rank`` particles per rank, the bed growing in height with the ranks (fixed
footprint: ``COLUMNS``), cut in z slabs at the count quantiles; one numba thread per rank.

    python benchmarks/bench_mpi_weak.py [--per-rank 5000] [--steps 500] [--ranks 1 2 4]

prints one JSON object: per rank count the wall seconds of the timed steps (slowest
rank), particle-steps/s, weak-scaling efficiency t(1) / t(n) (and the same from the
busiest rank's CPU seconds, which on a loaded machine leaves out the time a rank waits
for the core), and the share of the step
spent in the ghost exchange (halo) and in rebuilds (migration, ghost selection and the
neighbour-list build: the list build is also in a single-process rebuild), mean over
ranks; plus the plain single-process DEMSolver at 1 thread on the 1-rank bed (the
layer's own overhead at 1 rank).  More ranks than cores run oversubscribed (stated in
the output).  Runs itself under mpiexec/mpirun for each rank count.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
#: bed footprint (lattice columns): 12 x 14 beads of 2 mm, so 5000 beads per rank are a
#: slab of ~30 layers and the ghost layers (cutoff 2.2 d) are ~1/10 of it
COLUMNS = 12


def launcher() -> list[str]:
    here = Path(sys.executable).parent
    path = next((str(p) for p in (here / "mpiexec", here / "mpirun") if p.exists()), None)
    path = path or shutil.which("mpiexec") or shutil.which("mpirun")
    if path is None:
        raise SystemExit("no MPI launcher (pip install mpich, or a system MPI)")
    v = subprocess.run([path, "--version"], capture_output=True, text=True).stdout
    return [path, "--oversubscribe", "--allow-run-as-root"] if "Open MPI" in v or "OpenRTE" in v else [path]


def worker(per_rank: int, steps: int, warmup: int) -> None:
    from mpi4py import MPI

    from granulab.bench.dem import BedSpec, make_bed
    from granulab.parallel.domain import DecomposedDEMSolver

    comm = MPI.COMM_WORLD
    size, rank = comm.Get_size(), comm.Get_rank()
    spec = BedSpec(columns=COLUMNS)
    n = per_rank * size
    model, full, _plain, _ = make_bed(n, spec, "cpu", threads=1)
    solver = DecomposedDEMSolver(model, _plain.be, comm, axis=2)
    local = solver.localize(full)
    for _ in range(warmup):
        solver.step(local, spec.dt)
    for k in solver.timers:
        solver.timers[k] = 0.0
    r0 = local.contacts.rebuilds
    comm.Barrier()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        solver.step(local, spec.dt)
    el, cpu = time.perf_counter() - t0, time.process_time() - c0
    mine = {"seconds": el, "cpu": cpu, "halo": solver.timers["halo"],
            "rebuild": solver.timers["migration"], "owned": solver.n_own,
            "ghosts": local.n - solver.n_own}
    allr = comm.gather(mine, root=0)
    if rank:
        return
    t = max(a["seconds"] for a in allr)
    res = {"ranks": size, "particles": n, "steps": steps, "seconds": t,
           "particle_steps_per_s": n * steps / t,
           "halo_share": sum(a["halo"] / a["seconds"] for a in allr) / size,
           "rebuild_share": sum(a["rebuild"] / a["seconds"] for a in allr) / size,
           # CPU seconds of the busiest rank (waiting ranks yield: mostly the work itself)
           "cpu_seconds": max(a["cpu"] for a in allr),
           "rebuilds": local.contacts.rebuilds - r0,
           "owned": [a["owned"] for a in allr], "ghosts": [a["ghosts"] for a in allr]}
    if size == 1:  # the undecomposed solver on the same bed, same thread count
        model, st, plain, _ = make_bed(n, spec, "cpu", threads=1)
        for _ in range(warmup):
            plain.step(st, spec.dt)
        t0 = time.perf_counter()
        for _ in range(steps):
            plain.step(st, spec.dt)
        res["plain_solver_seconds"] = time.perf_counter() - t0
    print("RESULT " + json.dumps(res), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--per-rank", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--worker", action="store_true")
    a = ap.parse_args()
    if a.worker:
        worker(a.per_rank, a.steps, a.warmup)
        return
    # Open MPI ranks busy-poll while they wait unless told to yield: on a shared machine
    # (other processes on the cores) yielding is much faster (measured 17.3 s -> 11.3 s)
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMPI_MCA_mpi_yield_when_idle="1",
               PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cores = os.cpu_count() or 1
    out = {"benchmark": "mpi_weak_scaling_dem_bed", "per_rank": a.per_rank, "steps": a.steps,
           "cores": cores, "load_average_before": os.getloadavg()[0], "runs": []}
    for n in a.ranks:
        cmd = [*launcher(), "-n", str(n), sys.executable, __file__, "--worker",
               "--per-rank", str(a.per_rank), "--steps", str(a.steps), "--warmup", str(a.warmup)]
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        line = next((ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")), None)
        if line is None:
            out["runs"].append({"ranks": n, "error": (p.stdout + p.stderr)[-2000:]})
            continue
        r = json.loads(line[7:])
        r["oversubscribed"] = n > cores
        out["runs"].append(r)
    base = next((r for r in out["runs"] if r.get("ranks") == 1 and "seconds" in r), None)
    for r in out["runs"]:
        if base and "seconds" in r:
            r["weak_efficiency"] = base["seconds"] / r["seconds"]
            r["weak_efficiency_cpu"] = base["cpu_seconds"] / r["cpu_seconds"]
    out["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
