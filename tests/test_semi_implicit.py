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
