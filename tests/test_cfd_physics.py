"""CFD building blocks against closed forms; bad input raises named, ranged errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from granulab.backend import Backend
from granulab.cfd import (CFDDivergenceError, CFDInputError, GasModel, GasProperties,
                          GasSolver, GridResolutionError, InletZone, Jet, Outlet,
                          PressureSettings, PressureSolveError, StaggeredGrid)
from granulab.cfd.boundary import build_boundary_arrays
from granulab.cfd.momentum import predicted_velocity, projection_coefficient
from granulab.cfd.scalars import effective_diffusivity
from granulab.cfd.stencil import _quotient, decode_cell, decode_face, face_value, van_leer
from granulab.cfd.turbulence import smagorinsky_viscosity
from granulab.errors import CaseError

BE = Backend("cpu", np, 1)
AIR = GasProperties()


# ----------------------------------------------------------------- closed forms
def test_van_leer_limiter_closed_form():
    # ψ(r) = (r + |r|)/(1 + |r|): 0 for r <= 0, ψ(1) = 1, ψ(3) = 1.5, ψ -> 2
    assert van_leer(-2.0) == 0.0 and van_leer(0.0) == 0.0
    assert van_leer(1.0) == 1.0
    assert van_leer(3.0) == pytest.approx(1.5)
    assert van_leer(1e9) == pytest.approx(2.0, rel=1e-8)


def test_face_value_schemes():
    assert face_value(0.0, 1.0, 3.0, 0) == 2.0           # central
    assert face_value(0.0, 1.0, 3.0, 1) == 1.0           # upwind
    # TVD on a linear profile (r = 1): exact midpoint value
    assert face_value(0.0, 1.0, 2.0, 2) == pytest.approx(1.5)
    # TVD at an extremum (r < 0): first-order upwind, no new extremum
    assert face_value(2.0, 1.0, 3.0, 2) == 1.0
    # monotone data: the face value stays between upwind and downwind values
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b, c = np.sort(rng.uniform(-1, 1, 3))
        q = face_value(a, b, c, 2)
        assert b - 1e-15 <= q <= c + 1e-15


def test_predicted_velocity_and_projection_coefficient():
    # (ε + Δt β/ρ) u* = ε u + Δt X; K = φ ε²/(ε + Δt β/ρ)
    eps, u, dt, X, b = 0.45, 0.3, 1e-3, 2.0, 5e3
    assert predicted_velocity(eps, u, dt, X, b) == pytest.approx(
        (eps * u + dt * X) / (eps + dt * b))
    assert predicted_velocity(1.0, u, dt, X, 0.0) == pytest.approx(u + dt * X)
    # very strong coupling: u* -> X/β (drag-dominated terminal state)
    assert predicted_velocity(eps, u, 1.0, X, 1e12) == pytest.approx(X / 1e12, rel=1e-6)
    assert projection_coefficient(0.7, eps, dt, b, eps) == pytest.approx(0.7 * eps**2 / (eps + dt * b))
    assert projection_coefficient(1.0, eps, dt, 0.0, eps) == pytest.approx(eps)


def test_smagorinsky_and_effective_diffusivity():
    # ν_t = (C_s Δ)² |S|: (0.17 * 0.01)² * 100 = 2.89e-4 m²/s
    assert smagorinsky_viscosity(0.17, 0.01, 100.0) == pytest.approx(2.89e-4)
    # κ_eff = κ + (ν_eff - ν)/Pr_t
    assert effective_diffusivity(2e-5, 1.5e-5 + 8.5e-5, 1.5e-5, 1 / 0.85) == pytest.approx(1.2e-4)


def test_index_helpers_are_exact():
    for b in (1, 3, 7, 66, 4097):
        for a in (0, 1, b - 1, b, b + 1, 12345 * b + b - 1, 2**36 + 17):
            assert _quotient(a, b) == a // b
    nx, ny, nz = 5, 3, 4
    faces = {decode_face(t, nx, ny, nz)
             for t in range((nx + 1) * ny * nz + nx * (ny + 1) * nz + nx * ny * (nz + 1))}
    expected = {(c, i, j, k) for c in range(3)
                for i in range(0 if c == 0 else 1, nx + 1)
                for j in range(0 if c == 1 else 1, ny + 1)
                for k in range(0 if c == 2 else 1, nz + 1)
                if (i >= 1 or c == 0) and (j >= 1 or c == 1) and (k >= 1 or c == 2)}
    assert faces == expected
    assert decode_cell(nx * ny * nz - 1, ny, nz) == (nx, ny, nz)


def test_smagorinsky_viscosity_of_a_uniform_shear():
    # u = S y: |S| = S everywhere away from the walls, ν_t = (C_s Δ)² S
    S, h = 50.0, 1e-3
    grid = StaggeredGrid((2, 8, 2), h, periodic=(True, False, True))
    model = GasModel(grid, gas=AIR, turbulence="smagorinsky",
                     turbulence_params={"constant": 0.2})
    solver = GasSolver(model, BE)
    y = grid.face_centres(0)[..., 1]
    solver.set_face_velocity(0, S * y)
    solver.turbulence.update(BE, grid, solver.nu_eff, solver.vel, solver.flags, solver.dims,
                             solver.h, solver.nu)
    nu_t = grid.interior(solver.nu_eff)[:, 1:-1, :] - AIR.kinematic_viscosity
    assert np.allclose(nu_t, (0.2 * h) ** 2 * S, rtol=1e-12)


def test_disk_inlet_covers_the_disk_area_and_delivers_its_mass_flow():
    R, m_dot = 0.05, 0.01
    grid = StaggeredGrid.from_bounds((-0.06, -0.06, 0), (0.06, 0.06, 0.02), (48, 48, 2))
    disk = InletZone("disk", "z-", lambda p: np.hypot(p[:, 0], p[:, 1]) < R,
                     mass_flow=m_dot, temperature=330.0)
    arr = build_boundary_arrays(grid, np.ones(grid.shape), [disk, Outlet("o", "z+")], [],
                                AIR.density, 293.15, 0.0)
    faces, share = arr.zones["disk"]
    flux = arr.inlet_flux[faces] * share * grid.face_area(2)
    assert AIR.density * flux.sum() == pytest.approx(m_dot, rel=1e-12)
    covered = np.count_nonzero(arr.inlet_flux) * grid.face_area(2)
    # covered face area >= disk area; the per-face coverage integrates the disk to 1%
    U = m_dot / (AIR.density * math.pi * R**2)
    assert arr.inlet_flux.max() == pytest.approx(U, rel=0.01)
    assert covered >= math.pi * R**2


# ----------------------------------------------------------------- bad input
def _box(**kw):
    return StaggeredGrid((8, 8, 8), 0.01, **kw)


def test_negative_mass_flow_names_key_and_range():
    with pytest.raises(CFDInputError) as e:
        GasModel(_box(), boundaries=[InletZone("zone1", "z-", mass_flow=-0.0099),
                                     Outlet("top", "z+")])
    assert e.value.key == "boundaries.zone1.mass_flow"
    assert ">= 0 kg/s" in str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, CaseError)


def test_inlet_or_jet_outside_the_domain():
    outside = InletZone("zone1", "z-", lambda p: np.hypot(p[:, 0] - 1.0, p[:, 1]) < 0.01,
                        velocity=1.0)
    with pytest.raises(CFDInputError, match=r"boundaries\.zone1\.region.*outside the domain"):
        GasModel(_box(), boundaries=[outside, Outlet("top", "z+")])
    jet = Jet("nozzle", (0.04, 0.04, 0.5), (0, 0, -1), mass_flow=1e-3, diameter=2e-3)
    with pytest.raises(CFDInputError, match=r"jets\.nozzle\.position.*inside the domain"):
        GasModel(_box(), jets=[jet], boundaries=[Outlet("top", "z+")])
    with pytest.raises(CFDInputError, match="x-, x\\+, y-, y\\+, z-, z\\+"):
        GasModel(_box(), boundaries=[InletZone("a", "bottom", velocity=1.0)])


def test_grid_too_coarse_for_the_rotor_annular_gap():
    # seed 001 §3.1: gas enters through a 2 mm annular gap at the wall of a 295 mm
    # chamber; 5 mm cells cannot carry it, 1 mm cells can.
    R = 0.1475

    def gap(p):
        r = np.hypot(p[:, 0], p[:, 1])
        return (r >= R - 0.002) & (r < R)

    def model(h):
        n = int(round(2 * R / h))
        grid = StaggeredGrid.from_bounds((-R, -R, 0), (R, R, h), (n, n, 1))
        return build_boundary_arrays(grid, np.ones(grid.shape),
                                     [InletZone("gap", "z-", gap, mass_flow=0.067),
                                      Outlet("top", "z+")], [], AIR.density, 293.15, 0.0)

    with pytest.raises(GridResolutionError) as e:
        model(0.005)
    assert e.value.key == "grid.spacing" and "<= " in e.value.allowed
    assert "too coarse" in str(e.value) and isinstance(e.value, ValueError)
    arr = model(0.001)
    assert arr.prescribed_inflow == pytest.approx(0.067 / AIR.density)


def test_geometry_too_coarse_and_other_bad_values():
    frac = np.zeros((8, 8, 8))
    frac[3:5, 3:5, 3] = 0.6  # a feature narrower than a cell: no fully open cell
    with pytest.raises(GridResolutionError, match="too coarse for the geometry"):
        GasModel(_box(), geometry=frac)
    with pytest.raises(CFDInputError, match=r"geometry\.fluid_fraction.*\[0, 1\]"):
        GasModel(_box(), geometry=np.full((8, 8, 8), 1.5))
    with pytest.raises(CFDInputError, match="laminar, smagorinsky"):
        GasModel(_box(), turbulence="k-epsilon")
    with pytest.raises(CFDInputError, match="central, upwind, tvd"):
        GasModel(_box(), momentum_scheme="quick")
    with pytest.raises(CFDInputError, match=r"grid\.shape\.x.*even"):
        GasModel(StaggeredGrid((7, 8, 8), 0.01, periodic=(True, False, False)))
    with pytest.raises(CFDInputError, match="an Outlet"):
        GasModel(_box(), boundaries=[InletZone("in", "z-", velocity=1.0)])
    with pytest.raises(CFDInputError, match=r"grid\.spacing\.y"):
        StaggeredGrid((4, 4, 4), (0.01, -1.0, 0.01))


def test_divergence_and_pressure_failures_carry_numbers():
    grid = StaggeredGrid((4, 4, 8), 0.01)
    model = GasModel(grid, gas=AIR, boundaries=[InletZone("in", "z-", velocity=2.0),
                                                Outlet("top", "z+")])
    with pytest.raises(CFDDivergenceError) as e:
        GasSolver(model, BE).step(0.05)  # Courant number 10 with 2 m/s in 1 cm cells
    assert e.value.max_cfl > 2.0 and e.value.step == 1
    nan = GasSolver(model, BE)
    nan.beta[1, 1, 1] = np.nan
    with pytest.raises(CFDDivergenceError, match="NaN"):
        nan.step(1e-3)
    tight = GasModel(grid, gas=AIR, boundaries=[InletZone("in", "z-", velocity=2.0),
                                                Outlet("top", "z+")],
                     pressure=PressureSettings(tolerance=1e-12, max_iterations=1))
    with pytest.raises(PressureSolveError) as e:
        GasSolver(tight, BE).step(1e-3)
    assert e.value.iterations == 1 and e.value.residual > 1e-12
    assert "1 iterations" in str(e.value)
