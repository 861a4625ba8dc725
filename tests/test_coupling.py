"""CFD-DEM coupling: terminal velocity, Ergun packed bed, momentum conservation of the
exchange, implicit drag in the kicks, inlet schedules, exact restart of a coupled run."""
from __future__ import annotations


import numpy as np
import pytest

from dem_setup import make_system
from granulab.backend import get_backend
from granulab.cfd import GasModel, GasSolver, InletZone, Outlet, StaggeredGrid
from granulab.coupling.coupler import CFDDEMCoupler, CouplingSettings
from granulab.coupling.drag import ergun_pressure_gradient, terminal_velocity
from granulab.dem.insertion import random_pack
from granulab.dem.integrator import drag_half_kick
from granulab.geometry.regions import BoxRegion

RHO_P = 2500.0  # dem_setup's particle density [kg/m^3]


def _coupled(positions, d, grid, boundaries=(), settings=None, dt=2e-4, fixed=False,
             time_scheme="ab2"):
    be = get_backend("cpu")
    gas = GasSolver(GasModel(grid, boundaries=list(boundaries), transport_scalars=False,
                             time_scheme=time_scheme), be)
    model, st, dem = make_system(positions, d / 2, gravity=(0, 0, -9.81), domain=1.0)
    model.domain_lo[:] = grid.origin
    model.domain_hi[:] = grid.upper
    if fixed:
        st.fixed[:] = 1
    cp = CFDDEMCoupler(gas, dem, st, settings or CouplingSettings(), dt)
    dem.initialize(st, dt)
    cp.start()
    return gas, st, dem, cp


@pytest.mark.parametrize("drag, time_scheme", [("schiller_naumann", "ab2"), ("di_felice", "ab2"),
                                               ("di_felice", "semi_implicit")])
def test_single_particle_reaches_the_closures_terminal_velocity(drag, time_scheme):
    # A 100 um glass bead falls from rest through still air in a closed 3 x 3 x 30 cm
    # column of 5 mm cells (V_p / V_cell = 4e-6).  After 0.5 s (8 relaxation times
    # tau_p = rho_p d^2 / (18 mu) = 77 ms) its velocity is the terminal velocity of the
    # closure: weight - buoyancy (from the discrete hydrostatic pressure gradient,
    # -V_p grad p) = beta_p u_t.  The bead's back-coupling accelerates the gas in its cell
    # by ~1e-3 u_t.  DEM dt 1 ms (tau_p / 77; no contacts), a gas step every 4 (4 ms):
    # measured +0.071 % (Schiller-Naumann), +0.087 % (Di Felice), +0.103 % with the
    # semi-implicit gas step (issue 16); with dt 0.2 ms and a gas step every 10 (2 ms),
    # +0.067 / +0.083 / +0.087 %.
    d, H, dt = 1e-4, 0.3, 1e-3
    grid = StaggeredGrid.from_bounds([0, 0, 0], [0.03, 0.03, H], (6, 6, 60))
    gas, st, dem, cp = _coupled([[0.0151, 0.0149, H - 0.01]], d, grid,
                                settings=CouplingSettings(drag=drag, substeps=4), dt=dt,
                                time_scheme=time_scheme)
    for k in range(500):
        if cp.due(k):
            cp.exchange(k)
        dem.step(st, dt)
    v = -float(st.v[0, 2])
    ut = terminal_velocity(drag, d, RHO_P, gas.rho, gas.model.gas.viscosity)
    assert v == pytest.approx(ut, rel=0.02)
    assert abs(v / ut - 1.0) < 3e-3  # what it actually achieves (guards regressions)


def _ergun_bed():
    d, L, bed = 1.5e-3, 0.02, (0.012, 0.06)
    pos = random_pack(BoxRegion([0, 0, bed[0]], [L, L, bed[1]]), np.full(3000, d), rng=1)
    return d, L, bed, pos


@pytest.mark.parametrize("void_fraction, time_scheme", [("divided", "ab2"), ("centre", "ab2"),
                                                        ("divided", "semi_implicit")])
def test_fixed_packed_bed_reproduces_ergun(void_fraction, time_scheme):
    # Air through a fixed random bed (3000 beads of 1.5 mm, eps ~ 0.72) in a 2 x 2 x 8 cm
    # column, 4 mm cells, Gidaspow drag (its Ergun branch, 003 eq (7)).  Steady state:
    # the pressure gradient in the bed (least squares over the cells 6 mm from its ends,
    # minus the gas's own rho_g g) against Ergun (1952) at the mean eps_g of those cells.
    # Measured: +1.746, +1.450, +1.109 % (divided) at 0.1, 0.3, 0.6 m/s.  'centre' puts each
    # bead wholly in one 4 mm cell (about 10 beads a cell): eps scatters by 0.043 from
    # cell to cell and, with the cells' resistances now added in series along the flow
    # at every jump of eps (cfd/momentum.py jump_pressure_fraction), the bed's gradient
    # is that of the scatter, not Ergun at the mean eps: +3.08, +2.42, +1.63 % measured,
    # against +3.5, +3.0, +2.7 % for the cells' Ergun gradients in series along z and the
    # 25 columns in parallel (Ergun's (1 - eps)^2/eps^3 is convex).  The semi-implicit
    # gas step (issue 16) has the explicit scheme's steady state: the same numbers
    # (+1.746 / +1.450 / +1.109 % both, equal to 1e-9).
    d, L, bed, pos = _ergun_bed()
    for U in (0.1, 0.3, 0.6):
        grid = StaggeredGrid.from_bounds([0, 0, 0], [L, L, 0.08], (5, 5, 20))
        gas, st, dem, cp = _coupled(pos, d, grid, [InletZone("in", "z-", velocity=U),
                                                   Outlet("out", "z+")],
                                    CouplingSettings(drag="gidaspow", void_fraction=void_fraction,
                                                     substeps=20), dt=1e-4, fixed=True,
                                    time_scheme=time_scheme)
        k = 0
        for _ in range(100):  # 0.2 s of gas time: steady (in every variant the deviation
            # from Ergun after 30, 60, 100 and 300 gas steps agrees to 0.0002 % points)
            cp.exchange(k)
            k = cp.next_gas_step
        p = grid.interior(gas.pressure)
        eps = grid.interior(gas.eps_old)
        zc = grid.centres(2)
        sel = (zc > bed[0] + 0.006) & (zc < bed[1] - 0.006)
        slope = -np.polyfit(zc[sel], p[:, :, sel].mean(axis=(0, 1)), 1)[0] - gas.rho * 9.81
        ergun = ergun_pressure_gradient(U, float(eps[:, :, sel].mean()), d,
                                        gas.model.gas.viscosity, gas.rho)
        assert slope == pytest.approx(ergun, rel=0.05), (U, slope, ergun)
        assert abs(slope / ergun - 1.0) < (0.02 if void_fraction == "divided" else 0.035)


@pytest.mark.parametrize("void_fraction", ["centre", "divided", "smoothed"])
def test_drag_on_particles_equals_minus_gas_source(void_fraction):
    # Random particles and velocities in a gas with a random velocity field: the sum of
    # beta_i (u_i - v_i) over the particles and the sum of phi V (s - beta u) over the
    # cells are equal and opposite to round-off (001 eq (4), same weights both ways).
    rng = np.random.default_rng(4)
    grid = StaggeredGrid.from_bounds([0, 0, 0], [0.02, 0.02, 0.04], (4, 4, 8))
    pos = random_pack(BoxRegion([0, 0, 0], [0.02, 0.02, 0.04]), np.full(400, 1e-3), rng=2)
    gas, st, dem, cp = _coupled(pos, 1e-3, grid, settings=CouplingSettings(
        drag="di_felice", void_fraction=void_fraction))
    for c in range(3):
        shape = grid.face_values(gas.vel, c).shape
        gas.set_face_velocity(c, rng.normal(0.0, 0.5, shape))
    st.v[...] = rng.normal(0.0, 0.3, (st.n, 3))
    on_particles, on_gas = cp.momentum_balance()
    scale = float(np.sum(np.abs(st.drag_beta[:, None] * (st.u_gas - st.v))))
    assert scale > 0.0 and np.all(np.abs(on_particles) > 1e-6 * scale)
    np.testing.assert_allclose(on_particles + on_gas, 0.0, atol=1e-13 * scale)


def test_implicit_drag_kick_relaxes_without_overshoot():
    # One particle, no other force, gas at u = 1 m/s: v(t) = u (1 - exp(-t/tau)),
    # tau = m / beta.  With tau = 100 dt the semi-implicit kicks follow it to 0.1 %;
    # with tau = dt / 100 (stiff) they approach u monotonically and never pass it.
    for tau_over_dt, tol in ((100.0, 1e-3), (0.01, None)):
        m, dt = 1e-6, 1e-4
        beta = m / (tau_over_dt * dt)
        h = 0.5 * dt / m
        v, vs = 0.0, []
        for _ in range(300):
            v = drag_half_kick(v, 0.0, beta, 1.0, h)
            v = drag_half_kick(v, 0.0, beta, 1.0, h)
            vs.append(v)
        vs = np.array(vs)
        assert np.all(np.diff(vs) >= 0.0) and np.all(vs <= 1.0)
        if tol is not None:
            t = dt * np.arange(1, 301)
            exact = 1.0 - np.exp(-t / (tau_over_dt * dt))
            assert np.max(np.abs(vs - exact)) < tol
    assert drag_half_kick(0.3, 2.0, 0.0, 5.0, 0.25) == 0.3 + 0.25 * 2.0  # beta = 0: plain kick


def test_inlet_schedule_sets_the_zone_flow_in_time():
    grid = StaggeredGrid.from_bounds([0, 0, 0], [0.02, 0.02, 0.04], (4, 4, 8))
    zone = InletZone("in", "z-", velocity=0.1, schedule=((0.01, 0.4), (0.02, 0.0)))
    gas = GasSolver(GasModel(grid, boundaries=[zone, Outlet("out", "z+")],
                             transport_scalars=False), get_backend("cpu"))
    area = 0.02 * 0.02
    flows = []
    for _ in range(30):
        gas.step(1e-3)
        flows.append(gas.boundary_mass_flows()["in"] / (gas.rho * area))
    # step k (0-based) starts at t = k ms: 0.1 m/s before 10 ms, 0.4 until 20 ms, then 0
    np.testing.assert_allclose(flows[:10], 0.1, rtol=1e-9)
    np.testing.assert_allclose(flows[10:20], 0.4, rtol=1e-9)
    np.testing.assert_allclose(flows[20:], 0.0, atol=1e-12)


def _small_coupled_case(tmp_path):
    from granulab.config import load_case
    from granulab.cli import CASES_DIR

    case = load_case(CASES_DIR / "fluidisation" / "umf_sweep.toml")
    case.particles[0].count = 300
    case.gas.boundaries[0].schedule = [[0.0, 0.8]]
    case.coupling.substeps = 7
    case.run.output_interval = 50 * case.run.dt
    case.run.checkpoint_interval = 100 * case.run.dt
    return case


def test_coupled_run_resumes_bit_identically(tmp_path):
    # Gas + particles + contact history: a run stopped after 333 steps (mid coupling
    # interval: 333 = 47 x 7 + 4) and resumed continues exactly as the uninterrupted one.
    from granulab.io import load_latest_checkpoint
    from granulab.simulation import Simulation

    case = _small_coupled_case(tmp_path)
    dt = case.run.dt
    Simulation(case, out_dir=tmp_path / "ref", device="cpu").run(until=600 * dt)
    Simulation(case, out_dir=tmp_path / "cut", device="cpu").run(until=333 * dt)
    Simulation(case, resume=tmp_path / "cut", device="cpu").run(until=600 * dt)
    a, b = (load_latest_checkpoint(tmp_path / d) for d in ("ref", "cut"))
    assert a.step == b.step == 600
    oa, ob = np.argsort(a.arrays["pid"]), np.argsort(b.arrays["pid"])
    for k in ("x", "v", "w", "drag_beta", "u_gas", "f_ext"):
        assert np.array_equal(a.arrays[k][oa], b.arrays[k][ob]), k
    for k in ("gas_vel", "gas_pressure", "gas_eps_old"):
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    assert np.max(np.abs(a.arrays["gas_vel"])) > 0.1  # the gas did flow


def _exchange_kernel_case(be):
    from granulab.coupling.exchange import gas_to_particle_body

    rng = np.random.default_rng(3)
    n, S, nc = 30, 8, 20
    cell = rng.integers(0, nc, (n, S))
    w = rng.uniform(0.1, 1.0, (n, S))
    eps = rng.uniform(0.4, 1.0, nc)
    u = rng.normal(size=(nc, 3))
    gp = rng.normal(size=(nc, 3))
    v = rng.normal(size=(n, 3))
    r = rng.uniform(2e-4, 6e-4, n)
    outs = [be.asarray(a) for a in (np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n))]
    ins = dict(zip(("cell", "weight", "eps_cell", "u_cell", "gradp_cell", "v", "radius"),
                   (be.asarray(a) for a in (cell, w, eps, u, gp, v, r))))
    gas_to_particle_body(be, n, **ins, drag_id=2, rho_g=1.2, mu_g=1.8e-5, d_mean=8e-4,
                         pressure_force=1, update_beta=1, beta_p=outs[0], u_gas=outs[1],
                         f_ext=outs[2], eps_p=outs[3])
    return [np.asarray(be.to_host(a)).tolist() for a in outs]


@pytest.mark.cudasim
def test_exchange_kernel_cpu_and_cuda_simulator_agree(on_backends):
    res = dict(zip(("0", "1"), on_backends(_exchange_kernel_case)))
    for a, b in zip(res["0"], res["1"]):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)
    assert np.all(np.asarray(res["0"][0]) > 0.0)


def _coupled_steps_case(be, out_dir):
    import os

    from granulab.cli import CASES_DIR
    from granulab.config import load_case
    from granulab.simulation import Simulation

    case = load_case(CASES_DIR / "fluidisation" / "umf_sweep.toml")
    case.particles[0].count = 40
    case.gas.cells = [3, 3, 6]
    case.gas.boundaries[0].schedule = [[0.0, 0.8]]
    case.coupling.substeps = 7  # gas steps at DEM steps 0 and 7 (AB2 from the second)
    case.output.vtk = False
    case.output.hdf5 = False
    case.output.report = False
    sim = Simulation(case, out_dir=f"{out_dir}/{os.getpid()}", device="auto")
    sim.run(until=14 * case.run.dt)
    be = sim.backend
    o = np.argsort(be.to_host(sim.state.pid))
    out = {k: be.to_host(getattr(sim.state, k))[o].tolist() for k in ("x", "v", "u_gas", "drag_beta")}
    out["gas_vel"] = be.to_host(sim.gas.vel).tolist()
    return out


@pytest.mark.cudasim
def test_coupled_steps_cpu_and_cuda_simulator_agree(tmp_path, on_backends):
    # 40 particles in a 3 x 3 x 6 gas grid, 14 DEM steps with 2 gas steps: every coupling
    # kernel and array operation on the CUDA path (simulator) gives the CPU's numbers.
    res = dict(zip(("0", "1"), on_backends(_coupled_steps_case, str(tmp_path), timeout=600)))
    for k in ("x", "v", "u_gas", "drag_beta", "gas_vel"):
        a, b = np.asarray(res["0"][k]), np.asarray(res["1"][k])
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * max(np.abs(a).max(), 1e-30)), k
    assert np.abs(np.asarray(res["0"]["gas_vel"])).max() > 0.1
