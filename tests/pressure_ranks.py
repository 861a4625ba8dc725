"""Run by tests/test_parallel_pressure.py under mpiexec: ``python pressure_ranks.py DIR``
solves each pressure system ``DIR/system_<name>.npz`` (the global G, active, b, grid
and settings the test built with cfd/solver.py) for each cut axis it lists, with the
gas cells split over the ranks (granulab.parallel.pressure), and writes on rank 0
``DIR/result_<name>_<axis>_<ranks>.npz``: the gathered solution, each rank's slab
solution (its halo included) and (iterations, residual) of every rank, and the solve's wall time;
before it the same with ``max_iterations = 2`` (``..._capped.npz``: the unconverged
return)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from granulab.backend import Backend
from granulab.cfd import PressureSettings, StaggeredGrid
from granulab.parallel.cells import CellSlabs
from granulab.parallel.pressure import DistributedPressureSolver

BE = Backend("cpu", np, 1)


def solve(system: dict, axis: int, comm, max_iterations: int):
    """(slabs, slab solution, iterations, residual, wall seconds) on this rank."""
    grid = StaggeredGrid(tuple(int(v) for v in system["shape"]), tuple(system["spacing"]),
                         tuple(system["origin"]), tuple(bool(v) for v in system["periodic"]))
    slabs = CellSlabs.even(grid, axis, comm.Get_size())
    r = comm.Get_rank()
    settings = PressureSettings(tolerance=float(system["tolerance"]),
                                max_iterations=max_iterations)
    ps = DistributedPressureSolver(slabs, comm, slabs.scatter(system["active"], r), BE,
                                   settings, slabs.scatter(system["G"], r),
                                   bool(system["singular"]))
    ps.update_coefficients()
    b = slabs.scatter(system["b"], r)
    x = np.zeros_like(b)
    comm.Barrier()
    t0 = time.perf_counter()
    it, res = ps.solve(b, x)
    wall = time.perf_counter() - t0
    return slabs, x, it, res, wall


def main(d: Path) -> None:
    comm = MPI.COMM_WORLD
    size = comm.Get_size()
    for path in sorted(d.glob("system_*.npz")):
        system = dict(np.load(path))
        for axis in system["axes"]:
            for max_it, tag in ((2, "_capped"), (300, "")):  # the first one warms the kernels up
                slabs, x, it, res, wall = solve(system, int(axis), comm, max_it)
                parts = comm.gather(x, root=0)
                stops = comm.gather((it, res), root=0)
                walls = comm.gather(wall, root=0)
                if comm.Get_rank() == 0:
                    out = d / f"result_{path.stem[7:]}_{'xyz'[int(axis)]}_{size}{tag}.npz"
                    np.savez(out, x=slabs.gather(parts), stops=np.array(stops),
                             wall=max(walls), **{f"part{r}": p for r, p in enumerate(parts)})


if __name__ == "__main__":
    main(Path(sys.argv[1]))
