"""Inlet zones, jets, gas-mass conservation with a moving gas fraction, heat fronts."""
from __future__ import annotations

import numpy as np
import pytest

from granulab.backend import Backend
from granulab.cfd import (GasModel, GasProperties, GasSolver, InletZone, Jet, Outlet,
                          StaggeredGrid)
from granulab.cfd.grid import sampled_fluid_fraction

BE = Backend("cpu", np, 1)
AIR = GasProperties()

# seed 003 table 2, case 1: mass flow through the three distributor zones [kg/s]
TABLE2_CASE1 = {"zone1": 0.0099, "zone2": 0.0011, "zone3": 0.0094}


def _annulus(r_in, r_out):
    def region(p):
        r = np.hypot(p[:, 0], p[:, 1])
        return (r >= r_in) & (r < r_out)
    return region


def _cylinder(radius):
    return lambda p: p[:, 0] ** 2 + p[:, 1] ** 2 <= radius**2


def test_three_zone_distributor_splits_the_mass_flow_as_prescribed():
    # Bottom-spray distributor plate (seed 003 Fig. 4): nozzle in the centre (a wall
    # here), zone 1 around it, the low-velocity annulus zone 2 and the wall zone 3;
    # the radii are illustrative (the seed gives only the mass flows).  The chamber is
    # a cylinder cut out of the Cartesian grid (cut cells keep their open fraction) and
    # a bed of gas fraction 0.5 sits on the plate.
    R = 0.1
    grid = StaggeredGrid.from_bounds((-R, -R, 0.0), (R, R, 0.1), (16, 16, 8))
    zones = [InletZone("zone1", "z-", _annulus(0.012, 0.04), mass_flow=TABLE2_CASE1["zone1"],
                       temperature=333.15),
             InletZone("zone2", "z-", _annulus(0.04, 0.08), mass_flow=TABLE2_CASE1["zone2"]),
             InletZone("zone3", "z-", _annulus(0.08, R + 1e-9),
                       mass_flow=TABLE2_CASE1["zone3"])]
    # open-volume fraction of the cut cells (4³ samples per cell; the geometry
    # module's voxeliser gives the same kind of array)
    frac = sampled_fluid_fraction(grid, _cylinder(R))
    model = GasModel(grid, gas=AIR, geometry=frac, boundaries=[*zones,
                     Outlet("top", "z+")], turbulence="smagorinsky")
    solver = GasSolver(model, BE)
    # cut cells keep their open volume (cells under 1% open are dropped: < 1e-3 of it)
    kept = np.sum(grid.interior(solver.open_fraction)) * grid.cell_volume
    assert kept == pytest.approx(np.sum(frac) * grid.cell_volume, rel=1e-3)
    eps = np.ones(grid.shape)
    eps[:, :, :3] = 0.5
    solver.initialize_gas_fraction(eps)
    for _ in range(5):
        diag = solver.step()
    flows = solver.boundary_mass_flows()
    for name, m_dot in TABLE2_CASE1.items():
        assert flows[name] == pytest.approx(m_dot, rel=1e-3), (name, flows)
    total = sum(TABLE2_CASE1.values())
    assert flows["top"] == pytest.approx(total, rel=1e-6)
    split = np.array([flows[z] for z in TABLE2_CASE1]) / sum(flows[z] for z in TABLE2_CASE1)
    assert np.allclose(split, np.array(list(TABLE2_CASE1.values())) / total, rtol=1e-3)
    assert diag.continuity_residual < 1e-8
    # zone 1 enters faster than zone 2 (same plate, higher mass flow per area)
    w = solver.cell_velocity()[..., 0, 2]
    xc = grid.centres(0)
    r = np.hypot(*np.meshgrid(xc, xc, indexing="ij"))
    assert w[(r > 0.015) & (r < 0.035)].mean() > 3 * w[(r > 0.045) & (r < 0.075)].mean()


def test_counter_current_nozzle_jet_adds_its_mass_flow():
    # Top-spray two-fluid nozzle (seed 004 §2.1): 2 mm gas outlet, 3.6 kg/h, pointing
    # down against the fluidisation gas.
    grid = StaggeredGrid((8, 8, 16), 0.01)
    jet = Jet("nozzle", position=(0.04, 0.04, 0.12), direction=(0, 0, -1),
              mass_flow=3.6 / 3600.0, diameter=0.002, temperature=313.15, humidity=0.01)
    model = GasModel(grid, gas=AIR, jets=[jet],
                     boundaries=[InletZone("plate", "z-", velocity=0.3), Outlet("top", "z+")])
    solver = GasSolver(model, BE)
    for _ in range(20):
        diag = solver.step()
    flows = solver.boundary_mass_flows()
    inflow = 0.3 * AIR.density * 0.08 * 0.08
    assert flows["plate"] == pytest.approx(inflow, rel=1e-9)
    assert flows["top"] == pytest.approx(inflow + 1e-3, rel=1e-6)
    assert diag.continuity_residual < 1e-8
    # the jet blows downward below the nozzle although the bed gas flows upward
    w_axis = solver.cell_velocity()[3:5, 3:5, 9:11, 2]
    assert w_axis.mean() < -0.3
    f = solver.fields()
    assert f["humidity"].max() <= 0.01 + 1e-12 and f["humidity"].min() >= 0.0
    assert f["temperature"].max() <= 313.15 + 1e-9


def test_gas_mass_is_conserved_with_a_moving_gas_fraction():
    # ε_g(x, t): a particle cluster (Gaussian hole in ε_g) rising through the box and
    # breathing; each step ∇·(ε_g u) + ∂ε_g/∂t = 0 to 1e-8 relative.
    grid = StaggeredGrid((6, 6, 10), 0.01)
    model = GasModel(grid, gas=AIR, transport_scalars=False,
                     boundaries=[InletZone("in", "z-", velocity=0.2), Outlet("out", "z+")])
    solver = GasSolver(model, BE)
    xc = grid.cell_centres()

    def eps(t):
        zc = 0.03 + 0.5 * t
        r2 = (xc[..., 0] - 0.03) ** 2 + (xc[..., 1] - 0.03) ** 2 + (xc[..., 2] - zc) ** 2
        return 1.0 - (0.4 + 0.1 * np.sin(60.0 * t)) * np.exp(-r2 / 0.015**2)

    solver.initialize_gas_fraction(eps(0.0))
    dt = 2e-3
    V = grid.cell_volume
    for n in range(6):
        before = eps(n * dt)
        after = eps((n + 1) * dt)
        solver.set_gas_fraction(after)
        diag = solver.step(dt)
        assert diag.continuity_residual < 1e-8, diag
        flows = solver.boundary_mass_flows()
        storage = AIR.density * V * np.sum(after - before) / dt
        # global balance: in - out = storage (outflow through the outlet face)
        assert flows["in"] - flows["out"] == pytest.approx(storage, rel=1e-8, abs=1e-12)


def _duct(eps_g=None, T_in=350.0, T0=300.0, U=1.0):
    grid = StaggeredGrid((64, 2, 2), 1e-3, periodic=(False, True, True))
    model = GasModel(grid, gas=AIR, gravity=(0, 0, 0), initial_temperature=T0,
                     boundaries=[InletZone("in", "x-", velocity=U, temperature=T_in),
                                 Outlet("out", "x+")])
    solver = GasSolver(model, BE)
    if eps_g is not None:
        solver.initialize_gas_fraction(eps_g)
    return grid, solver


def _front(grid, T, level):
    x = grid.centres(0)
    k = int(np.argmax(T < level))
    return x[k - 1] + (T[k - 1] - level) / (T[k - 1] - T[k]) * (x[k] - x[k - 1])


@pytest.mark.parametrize("porous", [False, True])
def test_temperature_step_advects_with_the_gas_without_overshoot(porous):
    # A hot inlet (350 K) into a duct at 300 K, U = 1 m/s superficial.  The 325 K level
    # travels at the interstitial speed U/ε (twice as fast in a ε = 0.5 bed filling the
    # second half of the duct); TVD keeps T within [300, 350] K to 1% of the step.
    # dt: Courant number 0.5 in the bed (the AB2/TVD limit), 0.25 before it.
    U, dt, steps = 1.0, 2.5e-4, 96
    eps = None
    if porous:
        eps = np.ones((64, 2, 2))
        eps[16:] = 0.5
    grid, solver = _duct(eps, U=U)
    for _ in range(steps):
        solver.step(dt)
    t = steps * dt
    T = solver.fields()["temperature"][:, 0, 0]
    if porous:
        expected = 0.016 + (t - 0.016 / U) * U / 0.5
    else:
        expected = U * t
    assert abs(_front(grid, T, 325.0) - expected) < 0.75e-3  # < 0.75 cell
    assert T.max() <= 350.0 + 0.5 and T.min() >= 300.0 - 0.5


def test_restart_continues_bit_identically():
    grid = StaggeredGrid((4, 4, 6), 0.01)

    def solver():
        model = GasModel(grid, gas=AIR, turbulence="smagorinsky",
                         boundaries=[InletZone("in", "z-", velocity=0.5, temperature=320.0),
                                     Outlet("top", "z+")])
        return GasSolver(model, BE)

    a = solver()
    for _ in range(4):
        a.step(1e-3)
    b = solver()
    for _ in range(2):
        b.step(1e-3)
    saved = b.state_dict()
    c = solver()
    c.load_state_dict(saved)
    for _ in range(2):
        c.step(1e-3)
    for name, arr in a.state_dict().items():
        assert np.array_equal(np.asarray(arr), np.asarray(c.state_dict()[name])), name
    assert c.time == a.time and c.step_count == 4
