"""CPU and CUDA-simulator runs of a small wet system agree to round-off.

Through the ``on_backends`` fixture (tests/cudasim_setup.py: :func:`case` in a fresh
interpreter on the CPU and under numba's CUDA simulator).  Liquid bridges forming,
acting and rupturing between particles (approaching, touching, separating) and with a
wetted plate, the film-bridge exchange pass, and the wet tallies.
"""
from __future__ import annotations

import numpy as np
import pytest

STEPS = 30
DT = 2e-6


def case(be) -> dict:
    from wet_setup import RHO_L, wet_system

    from granulab.geometry.primitives import Plane

    rng = np.random.default_rng(11)
    r = 5e-4
    L = 0.05 * 4 / 3 * np.pi * r ** 3 * RHO_L
    pos, vel = [], []
    for k, (g, v) in enumerate([(-2e-6, 0.0), (1.5e-5, 0.3), (3e-5, -0.4), (5e-5, 1.0)]):
        c = np.array([0.004 * k, 0.0, 0.002])
        pos += [c, c + [2 * r + g, 0, 0]]
        vel += [[v / 2, 0, 0], [-v / 2, 0, 0]]
    pos += [[0.0, 0.004, r + 1e-5], [0.004, 0.004, r - 1e-6]]  # plate: film in reach, touching
    vel += [[0, 0, -0.5], [0, 0, 0.3]]
    pos, vel = np.array(pos), np.array(vel) + rng.normal(0, 0.02, (len(pos), 3))
    _m, st, sol = wet_system(pos, r, liquid=L * rng.uniform(0.5, 1.5, len(pos)),
                             walls=[Plane([0, 0, 0], [0, 0, 1])], restitution=0.7, friction=0.3,
                             tangential="linear", stiffness=1e4, velocities=vel,
                             omegas=rng.normal(0, 20.0, (len(pos), 3)), contact_angle=30.0,
                             liquid_viscosity=5e-3, max_bridge_length=2e-4,
                             wall_film_thickness=1e-5, device=be.name)
    for _ in range(STEPS):
        sol.step(st, DT)
    o = np.argsort(be.to_host(st.pid))
    out = {k: be.to_host(getattr(st, k))[o].tolist()
           for k in ("x", "v", "w", "force", "liquid", "bridge_liquid", "wet_tally")}
    return out


@pytest.mark.cudasim
def test_cpu_and_cuda_simulator_agree_with_liquid_bridges(on_backends):
    cpu, sim = on_backends(case, timeout=600)
    for k in ("x", "v", "w", "force", "liquid", "bridge_liquid", "wet_tally"):
        a, b = np.array(cpu[k]), np.array(sim[k])
        scale = np.abs(a).max()
        assert scale > 0.0, k
        assert np.abs(a - b).max() <= 1e-10 * scale, (k, np.abs(a - b).max() / scale)
    # not trivial: bridges formed between particles and at the plate, some intact now
    from granulab.dem.bridges import WET_FORM_PP, WET_FORM_PW, WET_NOW_PP

    t = np.array(cpu["wet_tally"])
    assert t[:, WET_FORM_PP].sum() >= 3 and t[:, WET_FORM_PW].sum() >= 2
    assert t[:, WET_NOW_PP].sum() >= 1
