"""Pressure-solve iterations against the tolerance, cold and warm started, on the
systems a coupled seed-size run produces (issue 16, Build item 2: warm starts and the
tolerance).

    python benchmarks/pressure_tolerance.py [CASE] [--gas-steps 100] [--warmup 40]
        [--tolerances 1e-6 1e-7 1e-8 1e-9 1e-10] [--threads 2]

The case (default ``top_spray/borner_top_spray``) runs coupled, as
``granulab bench coupled`` runs it, at its own tolerance.  At each gas step after
``--warmup`` DEM steps, the pressure system the step assembled (A, b) is also solved
at every tolerance of the list, from zero (the solver's start: the predictor already
holds the previous pressure, so the unknown is the increment φ) and from the previous
step's increment φ_{n-1} (a warm start; counted as the cold solve where φ_{n-1} is
no better a start than zero), before the run's own solve goes on unchanged.
Recorded per solve: iterations, the relative residual, and the continuity error that
residual leaves, max|Δt r| over the flux scale of the step (the ``continuity_residual``
of the step's diagnostics scaled by max|r_tol| / max|r_case|).

Prints one JSON line: per tolerance the mean/min/max iterations (cold, warm) and the
median and max of the continuity error, and the run's own continuity residuals.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default="top_spray/borner_top_spray")
    ap.add_argument("--gas-steps", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=40)
    ap.add_argument("--tolerances", type=float, nargs="*",
                    default=[1e-6, 1e-7, 1e-8, 1e-9, 1e-10])
    ap.add_argument("--threads", type=int, default=None)
    a = ap.parse_args()

    from granulab.backend import get_backend
    from granulab.backend.device import prefer_threading_layer
    from granulab.cli import CASES_DIR
    from granulab.config import load_case
    from granulab.dem.particle_source import planned_particle_count
    from granulab.simulation import Simulation

    case = load_case(CASES_DIR / f"{a.case}.toml")
    prefer_threading_layer(planned_particle_count(case))
    get_backend("cpu", a.threads)
    case.output.vtk = False
    case.output.hdf5 = False
    case.output.report = False
    case.run.output_interval = 1e6
    case.run.checkpoint_interval = 1e6
    rows = []
    with tempfile.TemporaryDirectory(prefix="granulab-ptol-") as wd:
        sim = Simulation(case, out_dir=wd, device="cpu")
        st, dt, cp, dem, be = sim.state, sim.dt, sim.coupler, sim.solver, sim.backend
        gas = sim.gas
        ps = gas.pressure_solver
        xp = be.xp
        own_solve = ps.solve
        case_tol = ps.settings.tolerance
        prev_phi = xp.zeros_like(gas.correction)
        x_try = xp.zeros_like(gas.correction)
        r0 = xp.zeros_like(gas.correction)
        record = {"on": False}

        def solve_all(b, x):
            if record["on"]:
                row = {"norm_b": math.sqrt(float(xp.dot(b, b)))}
                for tol in a.tolerances:
                    ps.settings.tolerance = tol
                    it, res = own_solve(b.copy(), x_try)
                    rmax = float(xp.max(xp.abs(ps.r)))
                    # warm: A e = b - A φ_{n-1}, to the same ||b - A x|| <= tol ||b||
                    ps.apply_operator(prev_phi, r0)
                    r0[...] = b - r0
                    n0 = math.sqrt(float(xp.dot(r0, r0)))
                    if n0 <= tol * row["norm_b"]:
                        itw = 0
                    elif n0 >= row["norm_b"]:
                        itw = it  # no better than zero: a warm start would start from zero
                    else:
                        ps.settings.tolerance = tol * row["norm_b"] / n0
                        itw, _ = own_solve(r0.copy(), x_try)
                    row[f"{tol:g}"] = {"it": it, "res": res, "rmax": rmax, "warm_it": itw,
                                       "warm_start_res": n0 / row["norm_b"]}
                ps.settings.tolerance = case_tol
            out = own_solve(b, x)
            if record["on"]:
                row["case_rmax"] = float(xp.max(xp.abs(ps.r)))
                rows.append(row)
            return out

        ps.solve = solve_all
        dem.initialize(st, dt)
        cp.start()
        k = 0
        t0 = time.perf_counter()
        while True:
            if cp.due(k):
                record["on"] = k >= a.warmup
                cp.exchange(k)
                if record["on"]:
                    rows[-1]["continuity_residual"] = gas.last.continuity_residual
                    rows[-1]["dt_gas"] = gas.last.dt
                prev_phi[...] = gas.correction
                if len(rows) >= a.gas_steps:
                    break
            dem.step(st, dt)
            k += 1
        wall = time.perf_counter() - t0
    out = {"bench": "pressure_tolerance", "case": a.case, "case_tolerance": case_tol,
           "gas_steps": len(rows), "dem_steps": k, "wall_s": round(wall, 1),
           "load_average": os.getloadavg()[0],
           "case_continuity_residual": {
               "median": float(np.median([r["continuity_residual"] for r in rows])),
               "max": float(np.max([r["continuity_residual"] for r in rows]))}}
    for tol in a.tolerances:
        key = f"{tol:g}"
        it = np.array([r[key]["it"] for r in rows])
        itw = np.array([r[key]["warm_it"] for r in rows])
        cont = np.array([r["continuity_residual"] * r[key]["rmax"] / max(r["case_rmax"], 1e-300)
                         for r in rows])
        ws = np.array([r[key]["warm_start_res"] for r in rows])
        out[key] = {"iterations_mean": round(float(it.mean()), 2), "min": int(it.min()),
                    "max": int(it.max()), "warm_mean": round(float(itw.mean()), 2),
                    "warm_min": int(itw.min()), "warm_max": int(itw.max()),
                    "warm_start_relative_residual_median": float(np.median(ws)),
                    "continuity_error_median": float(np.median(cont)),
                    "continuity_error_max": float(cont.max())}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
