"""Iterations and wall time of the distributed pressure solve (issue 17,
parallel/pressure.py) on the gas systems of shipped cases, over 1 .. N ranks: block
Jacobi, with the coarse correction, with overlapping blocks (symmetric additive
Schwarz, parallel/schwarz.py), and the coarse_cells cap.

    python benchmarks/bench_pressure_ranks.py [CASE ...] [--ranks 1 2 3 4]
        [--configs 0:0 512:0 512:1 512:2 4096:0 4096:1] [--repeat 3] [--axis z]
        [--tolerance T]

Each CASE (default ``top_spray/borner_top_spray`` and ``default``) is built as
``bench_gas_bandwidth.py`` builds it (the case's gas model, a packed bed of its particles
in the lowest fluid cells, Ergun β, two gas steps), and the pressure system of its last
step (G, b, the active cells; the case's pressure settings, its tolerance unless
``--tolerance``) is solved by the one-process MG-PCG (``PressureSolver``) and, under
``mpiexec -n N`` for each N of ``--ranks``, by ``DistributedPressureSolver`` with even slabs
along ``--axis`` for each ``coarse_cells:overlap`` of ``--configs``.  Wall times: the
fastest of ``--repeat`` solves (the slowest rank's), one numba thread per rank (and for the
one-process solve); ``update`` is one ``update_coefficients`` (the coarse operator's
probing and factorisation included).  More ranks than cores oversubscribe them: the
load is printed.

Prints one JSON line per case: the grid, the one-process solve, and per rank count and
configuration the iterations, the residual, the solve's and the update's wall seconds,
the coarse cells kept and the solution's difference from the one-process one,
||x_N - x_1|| / ||x_1|| (zero-mean parts if singular).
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

import numpy as np

HERE = Path(__file__).resolve().parent


def _system(case_name: str, d: Path, tolerance) -> dict:
    """Build ``case_name``'s pressure system, save it to ``d``/system.npz, solve it on one
    process; returns the grid and the one-process solve's numbers."""
    from bench_gas_bandwidth import build

    from granulab.backend import Backend
    from granulab.cfd import PressureSolver
    from granulab.cfd.stencil import FLUID

    be = Backend("cpu", np, 1)
    gas = build(case_name, be, None)[0]
    ps = gas.pressure_solver
    settings = ps.settings
    if tolerance is not None:
        settings.tolerance = float(tolerance)
    grid = gas.grid
    active = (np.asarray(gas.flags) == FLUID).astype(np.int8)
    G, b = np.array(gas.conductance), np.array(gas.rhs)
    one = PressureSolver(grid, active, be, settings, G.copy(), ps.singular)
    one.update_coefficients()
    walls, x = [], np.zeros_like(b)
    for _ in range(3):
        t0 = time.perf_counter()
        it, res = one.solve(b, x)
        walls.append(time.perf_counter() - t0)
    np.savez(d / "system.npz", G=G, active=active, b=b, x=x, shape=grid.shape,
             spacing=grid.spacing, origin=grid.origin, periodic=grid.periodic,
             singular=ps.singular, tolerance=settings.tolerance, sweeps=settings.sweeps,
             coarsest_sweeps=settings.coarsest_sweeps, max_levels=settings.max_levels)
    return {"grid": list(grid.shape), "cells": grid.n_cells, "active": int(active.sum()),
            "singular": bool(ps.singular), "tolerance": settings.tolerance,
            "one_process": {"iterations": it, "residual": res, "solve_s": min(walls),
                            "levels": [list(s) for s in one.level_shapes]}}


def _ranks(d: Path, axis: int, configs, repeat: int) -> None:
    """Under mpiexec: solve d/system.npz for each configuration; rank 0 writes
    d/ranks_<N>.json."""
    from mpi4py import MPI

    from granulab.backend import Backend
    from granulab.cfd import PressureSettings, StaggeredGrid
    from granulab.parallel.cells import CellSlabs
    from granulab.parallel.pressure import DistributedPressureSolver

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    s = dict(np.load(d / "system.npz"))
    grid = StaggeredGrid(tuple(int(v) for v in s["shape"]), tuple(s["spacing"]),
                         tuple(s["origin"]), tuple(bool(v) for v in s["periodic"]))
    settings = PressureSettings(tolerance=float(s["tolerance"]), sweeps=int(s["sweeps"]),
                                coarsest_sweeps=int(s["coarsest_sweeps"]),
                                max_levels=int(s["max_levels"]), max_iterations=1000)
    slabs = CellSlabs.even(grid, axis, comm.Get_size())
    be = Backend("cpu", np, 1)
    b = slabs.scatter(s["b"], rank)
    x1, active = s["x"], s["active"] != 0
    singular = bool(s["singular"])
    rows = []
    # the first configuration of each rank count is a warm-up (the kernels loaded from
    # the cache on first call): a small coarse space on overlapping blocks, not recorded
    for k, (coarse, overlap) in enumerate([(64, 1 if comm.Get_size() > 1 else 0), *configs]):
        ps = DistributedPressureSolver(slabs, comm, slabs.scatter(s["active"], rank), be,
                                       settings, slabs.scatter(s["G"], rank), singular,
                                       coarse_cells=coarse, overlap=overlap)
        comm.Barrier()
        t0 = time.perf_counter()
        ps.update_coefficients()
        update = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        walls, x = [], np.zeros_like(b)
        for _ in range(repeat):
            comm.Barrier()
            t0 = time.perf_counter()
            it, res = ps.solve(b.copy(), x)
            walls.append(comm.allreduce(time.perf_counter() - t0, op=MPI.MAX))
        parts = comm.gather(x, root=0)
        if rank == 0 and k > 0:
            xn = slabs.gather(parts)
            a, c = xn, x1
            if singular:
                a = np.where(active, xn - xn[active].mean(), 0.0)
                c = np.where(active, x1 - x1[active].mean(), 0.0)
            rows.append({"coarse_cells": coarse, "overlap": overlap, "iterations": it,
                         "residual": res, "solve_s": min(walls), "update_s": update,
                         "coarse_kept": ps.coarse.n if ps.coarse else 0,
                         "difference": float(np.linalg.norm(a - c) / np.linalg.norm(c))})
    if rank == 0:
        (d / f"ranks_{comm.Get_size()}.json").write_text(json.dumps(
            {"slabs": list(slabs.bounds), "rows": rows}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=["top_spray/borner_top_spray", "default"])
    ap.add_argument("--ranks", type=int, nargs="*", default=[1, 2, 3, 4])
    ap.add_argument("--configs", nargs="*", default=["0:0", "512:0", "512:1", "512:2",
                                                     "4096:0", "4096:1"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--axis", default="z", choices=["x", "y", "z"])
    ap.add_argument("--tolerance", type=float, default=None)
    ap.add_argument("--mpi-worker", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    axis = "xyz".index(a.axis)
    configs = [tuple(int(v) for v in c.split(":")) for c in a.configs]
    if a.mpi_worker:
        _ranks(Path(a.mpi_worker), axis, configs, a.repeat)
        return
    sys.path.insert(0, str(HERE.parent / "tests"))
    from mpi_setup import _env, _launcher

    for case in a.cases:
        with tempfile.TemporaryDirectory(prefix="granulab-pranks-") as wd:
            d = Path(wd)
            out = {"bench": "pressure_ranks", "case": case, "axis": a.axis,
                   **_system(case, d, a.tolerance), "ranks": {}}
            for n in a.ranks:
                cmd = [*_launcher(), "-n", str(n), sys.executable, str(Path(__file__).resolve()),
                       "--mpi-worker", wd, "--axis", a.axis, "--repeat", str(a.repeat),
                       "--configs", *a.configs]
                r = subprocess.run(cmd, env=_env(), capture_output=True, text=True)
                if r.returncode != 0:
                    raise SystemExit(r.stdout + r.stderr)
                out["ranks"][n] = {**json.loads((d / f"ranks_{n}.json").read_text()),
                                   "load_average": os.getloadavg()[0]}
            print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
