"""CPU and CUDA-simulator runs of the same small gas case agree to round-off.

The simulator run happens in a subprocess because numba reads NUMBA_ENABLE_CUDASIM at
import.  The case exercises every kernel: two inlet zones with their own temperature
and humidity, an outlet, a moving wall, a nozzle jet, Smagorinsky, TVD advection, an
interphase β, explicit momentum, heat and vapour sources and a changing gas fraction.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

STEPS = 2
DT = 2e-4


def run_case(backend) -> dict[str, np.ndarray]:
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
        initial_temperature=295.0, initial_humidity=0.005)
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


def test_cpu_and_cuda_simulator_agree(tmp_path):
    from granulab.backend import Backend

    cpu = run_case(Backend("cpu", np, 1))
    out = tmp_path / "cudasim.npz"
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), str(out)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    sim = dict(np.load(out))
    for name in ("face_velocity", "velocity", "pressure", "temperature", "humidity", "nu_eff"):
        a, b = cpu[name], sim[name]
        scale = np.max(np.abs(a))
        assert scale > 0.0, name
        assert np.max(np.abs(a - b)) <= 1e-10 * scale, (name, np.max(np.abs(a - b)) / scale)
    # the case is not trivial: gas moves, heats and humidifies
    assert np.max(np.abs(cpu["velocity"])) > 0.1
    assert cpu["temperature"].max() > 295.0 + 1e-3


if __name__ == "__main__":
    from granulab.backend import get_backend

    result = run_case(get_backend("cudasim"))
    np.savez(sys.argv[1], **result)
