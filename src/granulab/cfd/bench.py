"""Gas-solver throughput benchmark (``granulab bench cfd``).

A cubic fluidised-bed-like box: a two-zone distributor (disk + annulus) at the bottom,
a pressure outlet on top, a bed of gas fraction 0.5 with an Ergun interphase β in the
lower third, a counter-current nozzle jet, Smagorinsky LES, TVD advection and both
scalars.  Full time steps (predictor, pressure solve, correction, scalars, diagnostics)
are timed after two warm-up steps that absorb compilation; dt is the CFL-limited one.
"""
from __future__ import annotations

import math
import time

import numpy as np

from granulab.backend import get_backend

from .boundary import InletZone, Jet, Outlet
from .grid import StaggeredGrid
from .model import GasModel, GasProperties
from .solver import GasSolver


def benchmark_model(cells: int, cell_size: float = 5e-3) -> GasModel:
    """The benchmark case with about ``cells`` cells (cube of side round(cells^(1/3)))."""
    n = max(4, int(round(cells ** (1.0 / 3.0))))
    n += n % 2
    L = n * cell_size
    grid = StaggeredGrid((n, n, n), cell_size)
    c = 0.5 * L

    def radius(p):
        return np.hypot(p[:, 0] - c, p[:, 1] - c)

    gas = GasProperties()
    zones = [InletZone("centre", "z-", lambda p: radius(p) < 0.25 * L, velocity=2.0,
                       temperature=333.15),
             InletZone("ring", "z-", lambda p: radius(p) >= 0.25 * L, velocity=0.8,
                       temperature=313.15, humidity=0.005)]
    jet = Jet("nozzle", (c, c, 0.8 * L), (0.0, 0.0, -1.0), mass_flow=3.6 / 3600.0,
              diameter=2e-3, temperature=303.15, humidity=0.01, radius=cell_size)
    return GasModel(grid, gas=gas, boundaries=[*zones, Outlet("top", "z+")], jets=[jet],
                    turbulence="smagorinsky", momentum_scheme="tvd", scalar_scheme="tvd")


def run_cfd_benchmark(cells: int = 64**3, steps: int = 10, device: str = "auto",
                      threads: int | None = None) -> dict:
    """Time ``steps`` full gas steps on about ``cells`` cells; returns a JSON-able dict
    with cells, device, threads, cell_updates_per_s, pressure_iterations (mean per step)
    and bytes_per_cell (device memory of the solver state per cell)."""
    backend = get_backend(device, threads)
    model = benchmark_model(cells)
    grid = model.grid
    solver = GasSolver(model, backend)
    xc = grid.cell_centres()
    eps = np.where(xc[..., 2] < grid.upper[2] / 3.0, 0.5, 1.0)
    solver.initialize_gas_fraction(backend.asarray(eps))
    d_p, mu, rho = 1.8e-3, model.gas.viscosity, model.gas.density
    beta = np.where(eps < 1.0, 150.0 * mu * (1 - eps) ** 2 / (eps * d_p**2)
                    + 1.75 * rho * (1 - eps) * 1.0 / d_p, 0.0)
    solver.beta[...] = backend.asarray(beta)
    for _ in range(2):  # compile and settle
        solver.step()
    backend.synchronize()
    iterations = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        diag = solver.step()  # CFL-limited dt, as in a run
        iterations += diag.pressure_iterations
    backend.synchronize()
    seconds = time.perf_counter() - t0
    info = backend.describe()
    result = {
        "benchmark": "cfd",
        "cells": grid.n_cells,
        "grid": list(grid.shape),
        "device": info.pop("device"),
        "threads": info.pop("threads"),
        "steps": steps,
        "dt": diag.dt,
        "seconds": seconds,
        "cell_updates_per_s": grid.n_cells * steps / seconds,
        "pressure_iterations": iterations / steps,
        "bytes_per_cell": solver.nbytes() / grid.n_cells,
        "continuity_residual": diag.continuity_residual,
        "max_cfl": diag.max_cfl,
    }
    result.update(info)
    if not math.isfinite(result["cell_updates_per_s"]):
        result["cell_updates_per_s"] = 0.0
    return result
