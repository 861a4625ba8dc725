"""CPU and CUDA-simulator runs of the same small gas case agree to round-off.

Both run in fresh interpreters (the ``on_backends`` fixture) because numba reads
NUMBA_ENABLE_CUDASIM at import.  The case exercises every kernel: two inlet zones with their own temperature
and humidity, an outlet, a moving wall, a nozzle jet, Smagorinsky, TVD advection, an
interphase β, explicit momentum, heat and vapour sources and a changing gas fraction; and once more with the semi-implicit
step (its first sweep in coefficient form, the GMRES products on the stencil).
"""
from __future__ import annotations

import numpy as np
import pytest

STEPS = 2
DT = 2e-4


def run_case(backend, time_scheme="ab2") -> dict[str, np.ndarray]:
    from granulab.cfd import (GasModel, GasSolver, InletZone, Jet, MovingWall, Outlet,
                              PressureSettings, StaggeredGrid)

    grid = StaggeredGrid((4, 3, 5), 0.01)
    model = GasModel(
        grid,
        boundaries=[
            InletZone("core", "z-", lambda p: p[:, 0] < 0.02, mass_flow=2e-4,
                      temperature=340.0, humidity=0.002),
            InletZone("ring", "z-", lambda p: p[:, 0] >= 0.02, velocity=0.3,
                      temperature=300.0, humidity=0.01),
            Outlet("top", "z+"),
            MovingWall("plate", "x-", velocity=(0.0, 0.2, 0.1)),
        ],
        jets=[Jet("nozzle", (0.02, 0.015, 0.035), (0, 0, -1), mass_flow=2e-5,
                  diameter=2e-3, temperature=320.0, humidity=0.02)],
        turbulence="smagorinsky", momentum_scheme="tvd", scalar_scheme="tvd",
        pressure=PressureSettings(tolerance=1e-7, sweeps=1, coarsest_sweeps=1, max_levels=2),
        initial_temperature=295.0, initial_humidity=0.005, time_scheme=time_scheme,
        implicit_tolerance=1e-10)
    solver = GasSolver(model, backend)
    xc = grid.cell_centres()
    solver.beta[...] = 500.0 * np.exp(-((xc[..., 2] - 0.02) / 0.01) ** 2)
    solver.momentum_source[0][...] = 3.0 * xc[..., 1]
    solver.heat_source[...] = 2e4 * xc[..., 0]
    solver.vapour_source[...] = 1e-3
    for n in range(STEPS):
        solver.set_gas_fraction(1.0 - 0.2 * np.exp(-((xc[..., 2] - 0.02 - 0.01 * n) / 0.01) ** 2))
        solver.step(DT)
    out = solver.fields()
    out["face_velocity"] = backend.to_host(solver.vel).copy()
    return out


def _gas_case(be):
    return {k: np.asarray(v).tolist() for k, v in run_case(be).items()}


def _gas_case_semi_implicit(be):
    return {k: np.asarray(v).tolist() for k, v in run_case(be, "semi_implicit").items()}


@pytest.mark.parametrize("case", [_gas_case, _gas_case_semi_implicit], ids=["ab2", "semi_implicit"])
def test_cpu_and_cuda_simulator_agree(on_backends, case):
    cpu, sim = ({k: np.asarray(v) for k, v in r.items()} for r in on_backends(case, timeout=600))
    for name in ("face_velocity", "velocity", "pressure", "temperature", "humidity", "nu_eff"):
        a, b = cpu[name], sim[name]
        scale = np.max(np.abs(a))
        assert scale > 0.0, name
        assert np.max(np.abs(a - b)) <= 1e-10 * scale, (name, np.max(np.abs(a - b)) / scale)
    # the case is not trivial: gas moves, heats and humidifies
    assert np.max(np.abs(cpu["velocity"])) > 0.1
    assert cpu["temperature"].max() > 295.0 + 1e-3
