"""Run by tests/test_parallel_pressure.py under mpiexec: ``python pressure_ranks.py DIR``
solves each pressure system ``DIR/system_<name>.npz`` (the global G, active, b, grid
and settings the test built with cfd/solver.py) for each cut axis it lists, with the
gas cells split over the ranks (granulab.parallel.pressure), and writes on rank 0
``DIR/result_<name>_<axis>_<ranks>.npz``: the gathered solution, each rank's slab
solution (its halo included), (iterations, residual) of every rank, the wall times of
the solve and of update_coefficients, the preconditioner's symmetry dots and the coarse
operator (the defaults: the coarse correction and blocks overlapping by OVERLAP cells);
before it the same with ``max_iterations = 2`` (``..._capped.npz``: the unconverged
return), with block Jacobi alone (``..._bj.npz``: no coarse correction, no overlap), with
the coarse correction on blocks without overlap (``..._coarse.npz``) and with the
overlapping blocks without the coarse correction (``..._asm.npz``)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from granulab.backend import Backend
from granulab.cfd import PressureSettings, StaggeredGrid
from granulab.parallel.cells import CellSlabs
from granulab.parallel.coarse import COARSE_CELLS
from granulab.parallel.pressure import OVERLAP, DistributedPressureSolver

BE = Backend("cpu", np, 1)


def solve(system: dict, axis: int, comm, max_iterations: int, coarse_cells: int,
          overlap: int):
    """(slabs, solver, slab solution, iterations, residual, wall seconds of the solve and
    of update_coefficients) on this rank."""
    grid = StaggeredGrid(tuple(int(v) for v in system["shape"]), tuple(system["spacing"]),
                         tuple(system["origin"]), tuple(bool(v) for v in system["periodic"]))
    slabs = CellSlabs.even(grid, axis, comm.Get_size())
    r = comm.Get_rank()
    settings = PressureSettings(tolerance=float(system["tolerance"]),
                                max_iterations=max_iterations)
    ps = DistributedPressureSolver(slabs, comm, slabs.scatter(system["active"], r), BE,
                                   settings, slabs.scatter(system["G"], r),
                                   bool(system["singular"]), coarse_cells=coarse_cells,
                                   overlap=overlap)
    comm.Barrier()
    t0 = time.perf_counter()
    ps.update_coefficients()
    t_update = time.perf_counter() - t0
    b = slabs.scatter(system["b"], r)
    x = np.zeros_like(b)
    comm.Barrier()
    t0 = time.perf_counter()
    it, res = ps.solve(b, x)
    wall = time.perf_counter() - t0
    return slabs, ps, x, it, res, (wall, t_update)


def symmetry(system: dict, slabs, ps) -> np.ndarray:
    """[r2·M r1, r1·M r2, r1·M r1, r2·M r2] of the solver's preconditioner M (z = M r of
    its _precondition) for two random vectors on the active cells (the same on every
    rank), the dots over the ranks."""
    rng = np.random.default_rng(3)
    active = system["active"]
    r1, r2 = (slabs.scatter(rng.normal(size=active.size) * active, ps.rank) for _ in range(2))
    z = []
    for v in (r1, r2):
        ps.r[...] = v
        ps._precondition()
        z.append(ps.z.copy())
    return np.array([ps._dot(r2, z[0]), ps._dot(r1, z[1]), ps._dot(r1, z[0]),
                     ps._dot(r2, z[1])])


def main(d: Path) -> None:
    comm = MPI.COMM_WORLD
    size = comm.Get_size()
    for path in sorted(d.glob("system_*.npz")):
        system = dict(np.load(path))
        for axis in system["axes"]:
            # the first one warms the kernels up
            for max_it, coarse, overlap, tag in (
                    (2, COARSE_CELLS, OVERLAP, "_capped"), (300, 0, 0, "_bj"),
                    (300, COARSE_CELLS, 0, "_coarse"), (300, 0, OVERLAP, "_asm"),
                    (300, COARSE_CELLS, OVERLAP, "")):
                slabs, ps, x, it, res, wall = solve(system, int(axis), comm, max_it, coarse,
                                                    overlap)
                extra = {}
                if tag in ("", "_asm"):
                    extra["symmetry"] = symmetry(system, slabs, ps)
                if tag == "":
                    extra.update(coarse_matrix=ps.coarse.matrix, kept=ps.coarse.kept)
                parts = comm.gather(x, root=0)
                stops = comm.gather((it, res), root=0)
                walls = comm.gather(wall, root=0)
                if comm.Get_rank() == 0:
                    out = d / f"result_{path.stem[7:]}_{'xyz'[int(axis)]}_{size}{tag}.npz"
                    np.savez(out, x=slabs.gather(parts), stops=np.array(stops),
                             wall=np.max(walls, axis=0),
                             **{f"part{r}": p for r, p in enumerate(parts)}, **extra)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
