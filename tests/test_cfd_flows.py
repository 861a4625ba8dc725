"""Gas solver against analytic flows: Poiseuille, Couette, Taylor-Green, Ergun.

All on a one-thread CPU backend (serial kernel wrappers: tiny grids, less compile time).
"""
from __future__ import annotations

import numpy as np
import pytest

from granulab.backend import Backend
from granulab.cfd import GasModel, GasProperties, GasSolver, InletZone, MovingWall, Outlet
from granulab.cfd import StaggeredGrid

BE = Backend("cpu", np, 1)
AIR = GasProperties()


def _channel(n=32, H=0.032, **kw):
    grid = StaggeredGrid((1, n, 1), H / n, periodic=(True, False, True))
    return grid, GasModel(grid, gas=AIR, transport_scalars=False, time_scheme="euler", **kw)


def _run_to_steady(solver, H, n):
    """Forward Euler at 90% of its diffusion limit for 6 decay times of the slowest
    mode, τ = H²/(π² ν): the start-up transient is then e^-6 ≈ 0.25% of its start."""
    nu = AIR.kinematic_viscosity
    dt = 0.9 * (H / n) ** 2 / (2.0 * nu)
    tau = H**2 / (np.pi**2 * nu)
    for _ in range(int(6.0 * tau / dt)):
        diag = solver.step(dt)
    return diag


def test_plane_poiseuille_matches_parabola():
    # u(y) = g y (H - y) / (2 ν) for a body force g between no-slip walls at y = 0, H.
    # Discretisation error of the mirrored-ghost wall for this parabola: a uniform shift
    # g h²/(8 ν) = (h/H)² u_max = 0.1% at 32 cells; transient left: < 0.3%.
    H, n = 0.032, 32
    nu = AIR.kinematic_viscosity
    u_max = 0.01
    g = 8.0 * nu * u_max / H**2
    grid, model = _channel(n, H, gravity=(g, 0.0, 0.0), momentum_scheme="central")
    solver = GasSolver(model, BE)
    diag = _run_to_steady(solver, H, n)
    y = grid.centres(1)
    exact = g / (2.0 * nu) * y * (H - y)
    u = solver.face_velocity(0)[0, :, 0]
    err = np.max(np.abs(u - exact)) / u_max
    assert err < 0.005, err
    assert diag.pressure_iterations == 0 and diag.continuity_residual < 1e-12


def test_couette_flow_under_a_moving_wall_is_linear():
    # u(y) = U y / H between a fixed wall and a wall sliding at U: exact for the scheme,
    # up to the transient left after 6 decay times (amplitude 2/π e^-6 ≈ 0.16%).
    H, n, U = 0.032, 32, 0.02
    grid, model = _channel(n, H, gravity=(0.0, 0.0, 0.0),
                           boundaries=[MovingWall("lid", "y+", velocity=(U, 0.0, 0.0))])
    solver = GasSolver(model, BE)
    _run_to_steady(solver, H, n)
    y = grid.centres(1)
    u = solver.face_velocity(0)[0, :, 0]
    assert np.max(np.abs(u - U * y / H)) / U < 0.003


def _taylor_green_error(n, nu=0.01, T=0.4, dt=0.004):
    """Relative L2 error of (u, v) at T for the decaying 2-D Taylor-Green vortex
    u = sin(kx) cos(ky) F, v = -cos(kx) sin(ky) F, F = exp(-2 ν k² t), k = 2π (L = 1)."""
    k = 2.0 * np.pi
    grid = StaggeredGrid((n, n, 1), 1.0 / n, periodic=(True, True, True))
    gas = GasProperties(density=1.0, viscosity=nu)
    model = GasModel(grid, gas=gas, gravity=(0.0, 0.0, 0.0), transport_scalars=False,
                     momentum_scheme="central", time_scheme="ab2")
    solver = GasSolver(model, BE)
    fx = grid.face_centres(0)
    fy = grid.face_centres(1)
    solver.set_face_velocity(0, np.sin(k * fx[..., 0]) * np.cos(k * fx[..., 1]))
    solver.set_face_velocity(1, -np.cos(k * fy[..., 0]) * np.sin(k * fy[..., 1]))
    xc = grid.cell_centres()
    p0 = -0.25 * (np.cos(2 * k * xc[..., 0]) + np.cos(2 * k * xc[..., 1]))
    grid.interior(solver.pressure)[...] = p0
    steps = int(round(T / dt))
    for _ in range(steps):
        diag = solver.step(dt)
        assert diag.continuity_residual < 1e-8
    F = np.exp(-2.0 * nu * k**2 * steps * dt)
    u = solver.face_velocity(0)
    v = solver.face_velocity(1)
    ue = np.sin(k * fx[..., 0]) * np.cos(k * fx[..., 1]) * F
    ve = -np.cos(k * fy[..., 0]) * np.sin(k * fy[..., 1]) * F
    num = np.sum((u - ue) ** 2) + np.sum((v - ve) ** 2)
    return float(np.sqrt(num / (np.sum(ue**2) + np.sum(ve**2))))


def test_taylor_green_second_order_in_space():
    # Same dt on every grid (CFL <= 0.26, AB2 time error ~1e-5, far below the spatial
    # error): the error ratio per halving of h must approach 4 (order 2).
    errors = [_taylor_green_error(n) for n in (8, 16, 32)]
    orders = [np.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert errors[2] < 0.01, errors
    assert min(orders) > 1.8, (errors, orders)


def ergun_beta(eps, u_interstitial, d_p, mu, rho):
    """Model-A interphase coefficient that makes the momentum balance reproduce Ergun:
    dp/dz = β u / ε = 150 μ (1-ε)² U/(ε³ d²) + 1.75 ρ (1-ε) U²/(ε³ d), U = ε u
    (Ergun 1952; the dense branch of Gidaspow's drag, 003 eqs (7)-(8))."""
    return 150.0 * mu * (1 - eps) ** 2 / (eps * d_p**2) + 1.75 * rho * (1 - eps) * abs(
        u_interstitial) / d_p


def test_porous_plug_reproduces_ergun_pressure_drop():
    U, eps_b, d_p = 0.1, 0.4, 1e-3
    nz, dz = 48, 2e-3
    grid = StaggeredGrid((2, 2, nz), (dz, dz, dz), periodic=(True, True, False))
    model = GasModel(grid, gas=AIR, gravity=(0.0, 0.0, 0.0), transport_scalars=False,
                     boundaries=[InletZone("in", "z-", velocity=U), Outlet("out", "z+")])
    solver = GasSolver(model, BE)
    eps = np.ones(grid.shape)
    eps[:, :, 12:36] = eps_b
    solver.initialize_gas_fraction(eps)
    for _ in range(30):
        w = solver.cell_velocity()[..., 2]
        solver.beta[...] = np.where(eps < 1.0, ergun_beta(eps, w, d_p, AIR.viscosity,
                                                          AIR.density), 0.0)
        diag = solver.step()
    p = solver.fields()["pressure"][0, 0, :]
    z = grid.centres(2)
    measured = (p[16] - p[31]) / (z[31] - z[16])
    ergun = (150 * AIR.viscosity * (1 - eps_b) ** 2 * U / (eps_b**3 * d_p**2)
             + 1.75 * AIR.density * (1 - eps_b) * U**2 / (eps_b**3 * d_p))
    assert measured == pytest.approx(ergun, rel=0.01)
    assert abs(measured / ergun - 1.0) < 1e-6  # steady and exact in the uniform bed
    assert diag.continuity_residual < 1e-8
