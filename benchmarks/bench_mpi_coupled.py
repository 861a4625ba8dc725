"""Weak scaling of a coupled CFD-DEM run over MPI ranks (issue 17): the gas replicated
(every rank steps the whole grid) against the gas cells split into slabs
(``[parallel] gas = "slabs"``).

A packed bed of 1 mm glass beads with gas flowing up through it below minimum
fluidisation, ``--per-rank`` layers of a 24 x 6 lattice per rank (the bed and the gas
column growing in height with the ranks, the footprint fixed), ``--cells`` gas cells
along z per rank (16 x 4 across; ``--scale`` multiplies the footprint and the cells
across), one gas step every ``substeps`` DEM steps, z slabs;
one numba thread per rank.  The case runs through ``ParallelSimulation.run`` itself; the
timed part is the steps after ``--warmup`` (the DEM step and the coupling exchange with
its gas step, each timed; the ghost exchange and rebuilds from the DEM layer's timers).

    python benchmarks/bench_mpi_coupled.py [--ranks 1 2] [--gas replicated slabs]

prints one JSON object: per (gas mode, rank count) the slowest rank's wall seconds of the
timed steps, particle-steps/s, weak efficiency t(1) / t(n) of the same gas mode, the
busiest rank's CPU seconds, and the shares of the gas exchange (gas step + coupling
kernels), the ghost exchange and the rebuilds, mean over ranks.  More ranks than cores
run oversubscribed (stated).  Runs itself under mpiexec for each case.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_mpi_weak import SRC, launcher  # noqa: E402

NX, NY = 24, 6          # lattice columns (1.05 mm pitch)
PITCH, D = 1.05e-3, 1.0e-3

CASE = """
[case]
name = "mpi_coupled_bench"
[run]
end_time = {end}
dt = 1.25e-5
device = "cpu"
seed = 1
max_impact_velocity = 1.0
output_interval = 1.0
checkpoint_interval = 1.0
[domain]
lo = [0.0, 0.0, 0.0]
hi = [{lx}, {ly}, {lz}]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1.0e6
poisson_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.9
friction = 0.3
[[walls]]
name = "column"
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [{lx}, {ly}, {lz}]
material = "glass"
[[particles]]
name = "bed"
material = "glass"
file = "{csv}"
[gas]
cells = [{cx}, {cy}, {nz}]
[[gas.boundaries]]
type = "inlet"
name = "bottom"
face = "z-"
velocity = 0.2
[[gas.boundaries]]
type = "outlet"
name = "top"
face = "z+"
[coupling]
substeps = {substeps}
[output]
vtk = false
hdf5 = false
report = false
[parallel]
axis = "z"
gas = "{gas}"
"""


def write_case(d: Path, ranks: int, layers: int, cells: int, substeps: int, steps: int,
               gas: str, scale: int = 1) -> Path:
    """The case of ``ranks`` ranks: ``scale`` times the footprint (lattice and cells
    across) in x and y."""
    import numpy as np

    nz = layers * ranks
    nx, ny = NX * scale, NY * scale
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    pos = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1) * PITCH + 0.5 * PITCH
    pos[:, 0] += 0.5 * PITCH * (k.ravel() % 2)  # staggered layers
    lines = ["x,y,z,diameter"] + [",".join(repr(float(a)) for a in (*p, D)) for p in pos]
    csv = d / "bed.csv"
    csv.write_text("\n".join(lines) + "\n")
    lz = (layers + 4) * PITCH * ranks
    case = d / "case.toml"
    case.write_text(CASE.format(end=repr((steps + 1) * 1.25e-5), lx=repr((nx + 0.6) * PITCH),
                                ly=repr(ny * PITCH), lz=repr(lz), csv=csv, nz=cells * ranks,
                                cx=16 * scale, cy=4 * scale, substeps=substeps, gas=gas))
    return case


def worker(case: str, warmup: int, gas: str | None = None, steps: int = 0,
           out_dir: str | None = None) -> None:
    """One run under mpiexec: ``case`` a TOML path (the generated bed) or a shipped case
    name with ``gas`` (the gas mode) and ``steps`` (timed steps after ``warmup``)."""
    from mpi4py import MPI

    from granulab.config import load_case
    from granulab.config.schema import ParallelSettings
    from granulab.parallel.simulation import ParallelSimulation

    comm = MPI.COMM_WORLD
    rank, size = comm.Get_rank(), comm.Get_size()
    c = load_case(case if Path(case).exists() else SRC / "granulab" / "cases" / f"{case}.toml")
    if gas is not None:
        c.parallel = ParallelSettings(gas=gas)
        c.run.end_time = (warmup + steps + 0.5) * c.run.dt
        c.run.output_interval = c.run.checkpoint_interval = 1e3
        c.output.vtk = c.output.report = False
    sim = ParallelSimulation(c, out_dir=Path(out_dir or Path(case).parent) / "out", comm=comm)
    t = {"dem": 0.0, "gas": 0.0, "cpu": 0.0}
    advance, cp = sim.dem.advance, sim.coupler
    exchange = cp.exchange

    timers0 = {}

    def timed(fn, key):
        def run(*a):
            if sim.local.step_count == warmup and not timers0:
                timers0.update(sim.solver.timers)
            c0, t0 = time.process_time(), time.perf_counter()
            fn(*a)
            if sim.local.step_count > warmup:
                t[key] += time.perf_counter() - t0
                t["cpu"] += time.process_time() - c0
        return run

    sim.dem.advance = timed(advance, "dem")
    cp.exchange = timed(exchange, "gas")
    sim.run()
    s = sim.solver
    mine = {"seconds": t["dem"] + t["gas"], "cpu": t["cpu"], "gas": t["gas"],
            "halo": s.timers["halo"] - timers0.get("halo", 0.0),
            "rebuild": s.timers["migration"] - timers0.get("migration", 0.0),
            "owned": s.n_own, "ghosts": sim.local.n - s.n_own,
            "gas_steps": cp.gas_steps}
    allr = comm.gather(mine, root=0)
    if rank:
        return
    el = max(a["seconds"] for a in allr)
    steps = sim.local.step_count - warmup
    n = sum(a["owned"] for a in allr)
    res = {"ranks": size, "particles": n, "steps": steps, "seconds": el,
           "particle_steps_per_s": n * steps / el, "cpu_seconds": max(a["cpu"] for a in allr),
           "gas_share": sum(a["gas"] / a["seconds"] for a in allr) / size,
           "halo_share": sum(a["halo"] / a["seconds"] for a in allr) / size,
           "rebuild_share": sum(a["rebuild"] / a["seconds"] for a in allr) / size,
           "gas_steps": allr[0]["gas_steps"], "owned": [a["owned"] for a in allr],
           "gas_bounds": list(cp.slabs.bounds) if getattr(cp, "slabs", None) else None}
    print("RESULT " + json.dumps(res), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--layers", type=int, default=20, help="lattice layers per rank")
    ap.add_argument("--cells", type=int, default=16, help="gas cells along z per rank")
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--scale", type=int, default=1, help="footprint (lattice, cells across) x this")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--warmup", type=int, default=40)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--gas", nargs="+", default=["replicated", "slabs"])
    ap.add_argument("--rounds", type=int, default=1, help="series repeated, modes alternating")
    ap.add_argument("--case", help="a shipped case (e.g. top_spray/borner_top_spray) instead of "
                    "the generated bed: the same case on every rank count (strong scaling)")
    ap.add_argument("--worker", metavar="CASE")
    ap.add_argument("--worker-gas")
    ap.add_argument("--worker-out")
    a = ap.parse_args()
    if a.worker:
        worker(a.worker, a.warmup, a.worker_gas, a.steps, a.worker_out)
        return
    env = dict(os.environ, NUMBA_NUM_THREADS="1", GRANULAB_THREADS="1",
               OMPI_MCA_mpi_yield_when_idle="1",
               PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cores = os.cpu_count() or 1
    out = {"benchmark": f"mpi_strong_scaling_{a.case}" if a.case else "mpi_weak_scaling_coupled_bed",
           "layers_per_rank": a.layers,
           "scale": a.scale, "particles_per_rank": NX * NY * a.scale ** 2 * a.layers,
           "gas_cells_per_rank": 64 * a.scale ** 2 * a.cells,
           "gas_cells_z_per_rank": a.cells, "substeps": a.substeps, "steps": a.steps,
           "warmup": a.warmup, "cores": cores, "load_average_before": os.getloadavg()[0],
           "runs": []}
    for rnd in range(a.rounds):
        for n in a.ranks:
            modes = a.gas if rnd % 2 == 0 else a.gas[::-1]
            for gas in modes:
                with tempfile.TemporaryDirectory() as tmp:
                    if a.case:
                        cmd = [*launcher(), "-n", str(n), sys.executable, __file__, "--worker",
                               a.case, "--worker-gas", gas, "--worker-out", tmp,
                               "--warmup", str(a.warmup), "--steps", str(a.steps)]
                    else:
                        case = write_case(Path(tmp), n, a.layers, a.cells, a.substeps,
                                          a.steps + a.warmup, gas, a.scale)
                        cmd = [*launcher(), "-n", str(n), sys.executable, __file__, "--worker",
                               str(case), "--warmup", str(a.warmup)]
                    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tmp)
                line = next((ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")), None)
                if line is None:
                    out["runs"].append({"ranks": n, "gas": gas, "error": (p.stdout + p.stderr)[-3000:]})
                    continue
                r = json.loads(line[7:])
                r.update(gas=gas, round=rnd, oversubscribed=n > cores)
                out["runs"].append(r)
    best = {}
    for r in out["runs"]:
        if "seconds" in r:
            key = (r["gas"], r["ranks"])
            if key not in best or r["seconds"] < best[key]["seconds"]:
                best[key] = r
    out["best"] = []
    for (gas, n), r in sorted(best.items()):
        b = best.get((gas, 1))
        row = dict(r)
        if b is not None and a.case:  # the same case: speed-up t(1) / t(n), efficiency / n
            row["speedup"] = b["seconds"] / r["seconds"]
            row["strong_efficiency"] = row["speedup"] / n
        elif b is not None:           # n times the case: t(1) / t(n)
            row["weak_efficiency"] = b["seconds"] / r["seconds"]
            row["weak_efficiency_cpu"] = b["cpu_seconds"] / r["cpu_seconds"]
        out["best"].append(row)
    out["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
