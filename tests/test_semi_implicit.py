"""The semi-implicit gas momentum step (issue 16, Build item 1): backward Euler for upwind
advection, diffusion and drag, the TVD part deferred, a Jacobi-preconditioned GMRES
solve (cfd/momentum.py, cfd/solver.py ``time_scheme = "semi_implicit"``)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from granulab.backend import get_backend
from granulab.cfd import GasModel, GasSolver, InletZone, Jet, Outlet, StaggeredGrid
from granulab.cfd.errors import CFDInputError
from granulab.config.gas_schema import GasNumerics

BE = get_backend("cpu")


@pytest.mark.parametrize("courant", [0.5, 4.0])
def test_sheared_wave_follows_the_discrete_amplification_factor(courant):
    # u = (U0, A sin(k x), 0) in a periodic box, the particles moving with U0 along x
    # (s = beta U0) so u_x stays U0: u_y is advected at U0, diffused by nu and relaxed by
    # the drag.  Backward Euler with first-order upwind advection multiplies each Fourier
    # mode per step by exactly (von Neumann)
    #   G = 1 / (1 + dt beta/rho + C (1 - exp(-i k h)) + 2 D (1 - cos k h)),
    # C = U0 dt/h, D = nu dt/h^2, |G| < 1 for every C (unconditionally stable).  The
    # complex amplitude after 10 steps matches A G^10 to 1e-6 of itself (the GMRES
    # residual, implicit_tolerance 1e-8 here, of the whole field, which U0 = 10 A
    # dominates): measured 5e-15 at
    # C = 4, where the explicit step would abort (cfl_abort 2), and 2e-8 at C = 0.5.
    nx, L, U0, A, beta, steps = 32, 0.064, 0.5, 0.05, 5.0, 10
    grid = StaggeredGrid.from_bounds([0, 0, 0], [L, 0.004, 0.002], (nx, 2, 1),
                                     periodic=(True, True, True))
    model = GasModel(grid, gravity=(0, 0, 0), transport_scalars=False,
                     time_scheme="semi_implicit", momentum_scheme="upwind",
                     implicit_tolerance=1e-8)
    gas = GasSolver(model, BE)
    h, k = grid.spacing[0], 2.0 * math.pi / L
    x = grid.centres(0)
    gas.set_face_velocity(0, np.full(grid.face_values(gas.vel, 0).shape, U0))
    shape = grid.face_values(gas.vel, 1).shape
    gas.set_face_velocity(1, np.broadcast_to((A * np.sin(k * x))[:, None, None], shape).copy())
    gas.beta[...] = beta
    gas.momentum_source[0][...] = beta * U0
    dt = courant * h / U0
    for _ in range(steps):
        diag = gas.step(dt)
    u = grid.face_values(gas.vel, 1)
    assert diag.max_cfl == pytest.approx(courant + np.abs(u).max() * dt / grid.spacing[1],
                                         rel=1e-9)
    np.testing.assert_allclose(grid.face_values(gas.vel, 0), U0, rtol=1e-12)
    assert np.ptp(u, axis=(1, 2)).max() < 1e-15  # still a function of x alone
    amp = 2.0 / nx * np.sum(u[:, 0, 0] * np.exp(-1j * k * x))
    nu = model.gas.viscosity / model.gas.density
    G = 1.0 / (1.0 + dt * beta / model.gas.density + courant * (1.0 - np.exp(-1j * k * h))
               + 2.0 * nu * dt / h**2 * (1.0 - math.cos(k * h)))
    expected = -1j * A * G**steps
    assert abs(G) < 1.0
    assert abs(amp - expected) < 1e-6 * abs(expected)


def _jet(time_scheme, T, **kw):
    # seed 004 §2.1 counter-current top-spray nozzle: 2 mm outlet, 3.6 kg/h down
    # against the 0.3 m/s fluidisation gas, 8 x 8 x 16 cells of 1 cm
    grid = StaggeredGrid((8, 8, 16), 0.01)
    jet = Jet("nozzle", position=(0.04, 0.04, 0.12), direction=(0, 0, -1),
              mass_flow=3.6 / 3600.0, diameter=0.002)
    model = GasModel(grid, jets=[jet], transport_scalars=False, time_scheme=time_scheme,
                     boundaries=[InletZone("plate", "z-", velocity=0.3), Outlet("top", "z+")],
                     **kw)
    gas = GasSolver(model, BE)
    steps, cfl = 0, 0.0
    gas.sweeps_total = 0  # momentum sweeps of all steps (semi_implicit)
    while gas.time < T * (1.0 - 1e-12):
        d = gas.step(min(gas.stable_dt(), T - gas.time))
        gas.sweeps_total += getattr(gas, "momentum_sweeps", 0)
        steps += 1
        cfl = max(cfl, d.max_cfl)
        assert d.continuity_residual < 1e-8
    return gas, steps, cfl


def test_jet_against_the_explicit_step_at_the_chosen_time_step():
    # The jet starting up, 20 ms: the semi-implicit step at its default Courant number
    # (implicit_cfl = 2) against the explicit AB2 step at its own (cfl = 0.5).  The
    # relative L2 difference of the cell velocities is the new step's (first-order) time
    # error: measured 5.2 % with 58 instead of 236 gas steps.  For scale, the explicit
    # step's own options differ from AB2 by more: forward Euler 6.7 %, upwind instead of
    # TVD advection 14.7 %.  The jet's axis velocity 2-3 cells below the nozzle agrees
    # to 0.8 %.  Measured at other times and Courant numbers: C = 2: 24 % at 10 ms (the
    # jet front's arrival, resolved by 28 steps), 6.4 % at 50 ms; at 20 ms C = 4 gives
    # 10.4 % (34 steps); at 50 ms C = 1 / 4 / 8 give 3.6 / 11.4 / 14 %.  The steady state
    # is the explicit TVD scheme's own (the deferred correction makes the fixed points
    # equal), so the difference is the transient's.
    T = 0.02
    ref, n_ref, _ = _jet("ab2", T)
    new, n_new, cfl = _jet("semi_implicit", T)
    u_ref, u_new = ref.cell_velocity(), new.cell_velocity()
    err = np.linalg.norm(u_new - u_ref) / np.linalg.norm(u_ref)
    assert err < 0.08, err
    assert n_new * 3.5 < n_ref, (n_new, n_ref)
    assert 1.5 < cfl < 3.0  # the step is set by implicit_cfl, not by stability
    axis = (slice(3, 5), slice(3, 5), slice(9, 11), 2)
    assert u_new[axis].mean() == pytest.approx(u_ref[axis].mean(), rel=0.02)
    # the jet's and the plate's mass leave through the outlet in both
    assert new.boundary_mass_flows()["top"] == pytest.approx(
        ref.boundary_mass_flows()["top"], rel=1e-6)


def test_momentum_solve_tolerance_is_far_below_the_time_error():
    # implicit_tolerance (default 1e-4) against a 1e-8 solve on the same jet: the field
    # moves by 7.2e-4 relative (measured), 1.4 % of the scheme's 5.2 % time error against
    # AB2, with less than half the momentum sweeps (5.8 instead of 13.7 a step); 1e-2
    # would move it by 6.1e-2, more than the time error itself.
    T = 0.02
    tight, n_tight, _ = _jet("semi_implicit", T, implicit_tolerance=1e-8)
    loose, n_loose, _ = _jet("semi_implicit", T)
    assert loose.model.implicit_tolerance == 1e-4 == GasNumerics().implicit_tolerance
    assert n_loose == n_tight
    u_t, u_l = tight.cell_velocity(), loose.cell_velocity()
    assert np.linalg.norm(u_l - u_t) / np.linalg.norm(u_t) < 1e-3
    assert loose.sweeps_total < 0.6 * tight.sweeps_total, (loose.sweeps_total, tight.sweeps_total)


def _rich_gas(periodic):
    # every kind of face the predictor knows: a partial inlet and an outlet (whose side
    # faces see outlet ghosts), a moving wall (wall-ghost values), fixed walls, a jet,
    # solid cells (geometry), a periodic axis, ε and β varying from cell to cell, an
    # eddy viscosity and a swirling velocity field
    from granulab.cfd import MovingWall

    grid = StaggeredGrid((7, 6, 9), 0.01, periodic=(False, periodic, False))
    jet = Jet("nozzle", position=(0.035, 0.03, 0.07), direction=(0, 0, -1),
              mass_flow=1e-3, diameter=0.004)

    def open_space(pts):
        return np.linalg.norm(pts[:, :2] - 0.035, axis=1) > 0.004  # a solid post (z axis)

    bounds = [InletZone("plate", "z-", velocity=0.3, region=lambda pts: pts[:, 0] < 0.05),
              Outlet("top", "z+")]
    if not periodic:
        bounds.append(MovingWall("lid", "y+", velocity=(0.2, 0.0, 0.1)))
    model = GasModel(grid, jets=[jet], transport_scalars=False, time_scheme="semi_implicit",
                     boundaries=bounds, geometry=open_space)
    gas = GasSolver(model, BE)
    rng = np.random.default_rng(7)
    N = grid.n_padded
    gas.vel[:] = rng.normal(0.0, 0.4, 3 * N)
    gas.eps_old[:] = rng.uniform(0.4, 1.0, N)
    gas.eps_new[:] = rng.uniform(0.4, 1.0, N)
    gas.beta_array[:] = rng.uniform(0.0, 3e3, N)
    gas.source[:] = rng.normal(0.0, 50.0, 3 * N)
    gas.nu_eff[:] = gas.nu * rng.uniform(1.0, 20.0, N)
    gas.pressure[:] = rng.normal(0.0, 5.0, N)
    return gas, rng


@pytest.mark.parametrize("periodic", [False, True])
def test_coefficient_form_is_the_sweep(periodic):
    # The GMRES products of the semi-implicit solve use the sweep's affine map in
    # coefficient form, J(w) = const + C w (momentum.py mode 3, a 7-point stencil per face,
    # upwind_product); the reference is the sweep itself (mode 2), evaluated from the
    # face values w.  For random w they agree to round-off (1e-13 of |J|), on every face
    # the predictor visits, for every boundary kind, solid cells, a jet and a periodic axis.
    from granulab.cfd.momentum import momentum_predictor, upwind_product

    gas, rng = _rich_gas(periodic)
    grid = gas.grid
    n, N, dt = grid.n_face_threads, grid.n_padded, 2e-3
    kw = dict(vel=gas.vel, hist=gas.history, G=gas.conductance, pressure=gas.pressure,
              eps_old=gas.eps_old, eps_new=gas.eps_new, open_frac=gas.open_fraction,
              beta=gas.beta_array, source=gas.source, jet_momentum=gas.jet_momentum,
              mass_source=gas.mass_source, nu_eff=gas.nu_eff, flags=gas.flags,
              face_bc=gas.face_bc, coef=gas._coef, const=gas._const, dims=gas.dims, h=gas.h,
              dt=dt, inv_rho=1.0 / gas.rho, gx=0.0, gy=0.0, gz=-9.81, c_new=1.0, c_old=0.0,
              scheme=gas.momentum_scheme)
    u1 = np.full(3 * N, np.nan)
    momentum_predictor(BE, n, w=gas.vel, vel_star=u1, mode=3, **kw)
    visited = np.isfinite(u1)
    assert visited.sum() > 0.9 * n
    assert np.any(gas._coef[6] != 0.0) and np.count_nonzero(gas._coef[:6]) > 4 * n
    y = np.zeros(3 * N)
    for trial in range(3):
        w = gas.vel.copy() if trial == 0 else rng.normal(0.0, 0.5, 3 * N)
        ref = np.full(3 * N, np.nan)
        momentum_predictor(BE, n, w=w, vel_star=ref, mode=2, **kw)
        assert np.array_equal(np.isfinite(ref), visited)
        upwind_product(BE, n, coef=gas._coef, x=w, y=y, dims=gas.dims)
        got = gas._const + w - y
        err = np.abs(got[visited] - ref[visited]).max() / np.abs(ref[visited]).max()
        assert err < 1e-13, (trial, err)
        if trial == 0:  # J(u) is the first sweep's u1
            assert np.abs(u1[visited] - ref[visited]).max() < 1e-13 * np.abs(ref[visited]).max()


def test_semi_implicit_settings_are_checked():
    assert GasNumerics(time_scheme="semi_implicit").implicit_cfl == 2.0
    grid = StaggeredGrid((2, 2, 4), 0.01)
    with pytest.raises(CFDInputError, match="implicit_sweeps"):
        GasModel(grid, time_scheme="semi_implicit", implicit_sweeps=0)
    with pytest.raises(CFDInputError, match="implicit_cfl"):
        GasModel(grid, time_scheme="semi_implicit", implicit_cfl=80.0)
    m = GasModel(grid, time_scheme="semi_implicit", implicit_cfl=3.0)
    assert m.target_cfl == 3.0 and m.abort_cfl == pytest.approx(2.0 * 3.0 / 0.5)
    assert GasModel(grid).abort_cfl == 2.0 and GasModel(grid).target_cfl == 0.5
