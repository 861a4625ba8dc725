"""CPU and CUDA-simulator runs of the thermal kernels agree to round-off (issue 14).

:func:`_thermal_case` (run by the ``on_backends`` fixture in two fresh interpreters, on the
CPU and under numba's simulator) sprays suspension on four particles, two of them touching,
and advances film drying, gas exchange, conduction and layering growth for 15 intervals.
"""
from __future__ import annotations

import numpy as np
import pytest

STEPS = 15


def _thermal_case(be) -> dict:
    from thermal_setup import Particles, conduction_rates

    r = np.array([1e-3, 1e-3, 0.8e-3, 1.2e-3])
    part = Particles(be, r, x_w=0.75, rho_s=1300.0, transfer_id=2, saturation_id=2)
    x = np.array([[0, 0, 0], [2e-3 - 3e-6, 0, 0], [0.01, 0, 0], [0.02, 0, 0]], float)
    xp = be.xp
    part["t_gas"][...] = xp.asarray(np.array([333.15, 340.0, 320.0, 350.0]))
    part["y_gas"][...] = xp.asarray(np.array([0.005, 0.01, 0.0, 0.002]))
    part["u_gas"][:, 2] = xp.asarray(np.array([1.0, 0.5, 2.0, 0.1]))
    part["eps_p"][...] = xp.asarray(np.array([0.5, 0.6, 0.9, 1.0]))
    m = xp.asarray(np.array([2e-8, 5e-8, 1e-8, 0.0]))
    part["liquid"][...] += m
    part["spray"][:, 0] += m
    part["spray"][:, 2] = xp.asarray(np.array([0.2, 0.5, 0.0, 0.0]))
    for _ in range(STEPS):
        t = part.host("temperature")
        part["q_cond"][...] = xp.asarray(conduction_rates(be, [0, 1, 1, 1, 1], [1], [1], [0, 0, 1, 1, 1],
                                                          [0], x, r, t, 0.5))
        part.step(0.05)
    return {k: part.host(k).tolist() for k in ("temperature", "film_temperature", "liquid",
                                               "film_solids", "layer", "radius", "out")}


@pytest.mark.cudasim
def test_cpu_and_cuda_simulator_agree_on_the_thermal_kernels(on_backends):
    cpu, sim = on_backends(_thermal_case, timeout=600)
    for k in cpu:
        a, b = np.array(cpu[k]), np.array(sim[k])
        scale = np.abs(a).max()
        assert scale > 0.0, k
        assert np.abs(a - b).max() <= 1e-10 * scale, (k, np.abs(a - b).max() / scale)
    # not trivial: the particles warmed, dried partly and grew
    assert max(cpu["layer"]) > 0.0 and min(cpu["temperature"]) > 293.15
    assert cpu["liquid"][1] > 0.0  # still wet at the end
