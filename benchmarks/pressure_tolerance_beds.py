"""The validation beds at several pressure-solve tolerances (issue 16, Build item 2):
the whole-bed pressure drop and the force on the beads of the dense fixed beds of
``tests/test_bed_ends.py`` against Ergun (1952), each at every tolerance.

    PYTHONPATH=src:tests python benchmarks/pressure_tolerance_beds.py [--tolerances ...]

Every pressure solve of the process runs at the tolerance (``PressureSolver`` is
patched for the run).  Prints one JSON line per tolerance: per bed (d, eps, U, cells
per bed) the relative error of ``bed_pressure_drop`` and of (drag + pressure force) /
area against Ergun, and the mean pressure iterations per gas step.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from granulab.cfd import pressure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tolerances", type=float, nargs="*", default=[1e-5, 1e-6, 1e-8, 1e-10])
    a = ap.parse_args()
    import test_bed_ends as T
    from granulab.coupling.drag import ergun_pressure_gradient

    init = pressure.PressureSolver.__init__
    solve = pressure.PressureSolver.solve
    count = {"solves": 0, "iterations": 0}

    def counted(self, b, x):
        it, res = solve(self, b, x)
        count["solves"] += 1
        count["iterations"] += it
        return it, res

    pressure.PressureSolver.solve = counted
    for tol in a.tolerances:
        def patched(self, grid, active, backend, settings, conductance, singular, tol=tol):
            settings.tolerance = tol
            init(self, grid, active, backend, settings, conductance, singular)

        pressure.PressureSolver.__init__ = patched
        count.update(solves=0, iterations=0)
        t0 = time.perf_counter()
        beds = []
        for d, eps_b, U in T.BEDS:
            for per_cell in (2, 3):
                gas, cp, st, s, H = T._fixed_lattice_bed(d, eps_b, U, per_cell)
                mu = gas.model.gas.viscosity
                dp, hydro = gas.pressure_drop()
                ergun = ergun_pressure_gradient(U, eps_b, d, mu, gas.rho) * T.LAYERS * s
                vp = math.pi * d ** 3 / 6.0
                area = (2 * per_cell * s) ** 2
                drag = float(np.sum(st.drag_beta * (st.u_gas[:, 2] - st.v[:, 2])))
                press = float(np.sum(st.f_ext[:, 2])) - st.n * vp * gas.rho * 9.81
                beds.append({"d": d, "eps": eps_b, "U": U, "cells_over_bed": 12 // per_cell,
                             "bed_pressure_drop_error": (dp - hydro) / ergun - 1.0,
                             "force_error": (drag + press) / area / ergun - 1.0,
                             "continuity_residual": gas.last.continuity_residual})
        print(json.dumps({"tolerance": tol, "wall_s": round(time.perf_counter() - t0, 1),
                          "mean_iterations": count["iterations"] / max(count["solves"], 1),
                          "load_average": os.getloadavg()[0], "beds": beds}), flush=True)


if __name__ == "__main__":
    main()
