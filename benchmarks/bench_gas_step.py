"""The gas step alone, its momentum part timed apart (issue 16): the `bench cfd` case
(two inlet zones, a nozzle jet, Smagorinsky, TVD, a packed third of the box with Ergun
drag) with the semi-implicit step at its automatic time step (implicit_cfl).

    python benchmarks/bench_gas_step.py [--cells 262144] [--steps 6] [--threads 1]

Prints one JSON line: seconds per gas step in all, in the momentum predictor (first sweep,
GMRES and its products), the rest (pressure solve, correction, scalars), and the
momentum operator applications per step.  For two builds, run it alternating with each
build's ``src`` on PYTHONPATH (fresh processes, best of N)."""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=64**3)
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--time-scheme", default="semi_implicit")
    a = ap.parse_args()
    from granulab.backend import get_backend
    from granulab.cfd import GasSolver
    from granulab.cfd.bench import benchmark_model

    be = get_backend("cpu", a.threads)
    model = dataclasses.replace(benchmark_model(a.cells), time_scheme=a.time_scheme)
    gas = GasSolver(model, be)
    xc = model.grid.cell_centres()
    eps = np.where(xc[..., 2] < model.grid.upper[2] / 3.0, 0.5, 1.0)
    gas.initialize_gas_fraction(be.asarray(eps))
    d_p, mu, rho = 1.8e-3, model.gas.viscosity, model.gas.density
    gas.beta[...] = np.where(eps < 1.0, 150.0 * mu * (1 - eps) ** 2 / (eps * d_p**2)
                             + 1.75 * rho * (1 - eps) / d_p, 0.0)
    spent = {"momentum": 0.0}
    inner = getattr(gas, "_semi_implicit_predictor", None)
    if inner is not None:
        def timed(kw):
            t0 = time.perf_counter()
            inner(kw)
            spent["momentum"] += time.perf_counter() - t0
        gas._semi_implicit_predictor = timed
    for _ in range(2):
        gas.step()
    spent["momentum"] = 0.0
    sweeps = 0
    t0 = time.perf_counter()
    for _ in range(a.steps):
        d = gas.step()
        sweeps += getattr(gas, "momentum_sweeps", 0)
    total = time.perf_counter() - t0
    print(json.dumps({"benchmark": "gas_step", "cells": model.grid.n_cells,
                      "threads": be.describe().get("threads"), "steps": a.steps, "dt": d.dt,
                      "cfl": d.max_cfl, "s_per_step": total / a.steps,
                      "momentum_s_per_step": spent["momentum"] / a.steps,
                      "rest_s_per_step": (total - spent["momentum"]) / a.steps,
                      "operator_applications_per_step": sweeps / a.steps,
                      "pressure_iterations": d.pressure_iterations,
                      "load": round(os.getloadavg()[0], 2)}))


if __name__ == "__main__":
    main()
