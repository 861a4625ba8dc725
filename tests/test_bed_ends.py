"""The bed ends: the whole-bed pressure drop of dense fixed beds against Ergun (1952),
as ``bed_pressure_drop`` reports it (issue 16, Build item 5).

The gas fraction jumps from 1 to the bed value ε_b across one face at each end of a
bed.  The arithmetic face means of ε and β there lost a large part of the end cells'
drop (measured before the fix: -10.7 % on 6 cells, -16 % on 4 cells for 2 mm beads at
ε 0.5), the cell-centred gas velocity handed to the first bed layer was
(U/ε_f + U/ε_b)/2 instead of U/ε_b, and its pressure gradient the face mean of bed and
free board.  Now each half cell carries its own drag in series
(cfd/momentum.py ``jump_pressure_fraction``; coupling/gas_fields.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from dem_setup import make_system
from granulab.backend import get_backend
from granulab.cfd import GasModel, GasSolver, InletZone, Outlet, StaggeredGrid
from granulab.cfd.momentum import jump_pressure_fraction
from granulab.coupling.coupler import CFDDEMCoupler, CouplingSettings
from granulab.coupling.drag import ergun_pressure_gradient

LAYERS, FREE = 12, 6  # bed layers; free-board layers below and above the bed


def _fixed_lattice_bed(d, eps_b, U, per_cell, below=FREE, above=FREE, steps=300):
    """A simple-cubic lattice of fixed beads (spacing s from eps_b, LAYERS layers) in a
    laterally periodic column of 2 x 2 cells of side per_cell * s, FREE * s of empty
    column below and above, Gidaspow drag (its Ergun branch, 003 eq (7)), 'divided' void
    fraction.  The bed's ends lie on cell faces, so every bed cell holds eps_b exactly
    (at eps_b = 0.4 the lattice beads overlap by 6 % of d: the gas sees only eps and
    beta, which is what is tested).  Returns (gas, coupler, state, s, column height)."""
    s = (math.pi / (6.0 * (1.0 - eps_b))) ** (1.0 / 3.0) * d
    n_lat = 2 * per_cell
    ii = (np.arange(n_lat) + 0.5) * s
    kk = below * s + (np.arange(LAYERS) + 0.5) * s
    pos = np.stack(np.meshgrid(ii, ii, kk, indexing="ij"), axis=-1).reshape(-1, 3)
    L, H = n_lat * s, (below + LAYERS + above) * s
    grid = StaggeredGrid.from_bounds([0, 0, 0], [L, L, H],
                                     (2, 2, (below + LAYERS + above) // per_cell),
                                     periodic=(True, True, False))
    be = get_backend("cpu")
    gas = GasSolver(GasModel(grid, boundaries=[InletZone("in", "z-", velocity=U),
                                               Outlet("out", "z+")],
                             transport_scalars=False), be)
    model, st, dem = make_system(pos, d / 2, gravity=(0, 0, -9.81), domain=1.0)
    st.fixed[:] = 1
    dt = 1e-4
    cp = CFDDEMCoupler(gas, dem, st, CouplingSettings(drag="gidaspow", void_fraction="divided",
                                                      substeps=20), dt)
    dem.initialize(st, dt)
    cp.start()
    k = 0
    for _ in range(steps):  # >= 0.3 s of gas time: steady
        cp.exchange(k)
        k = cp.next_gas_step
    return gas, cp, st, s, H


# (d [m], eps_b, U [m/s]): Re_p = rho U d / mu from 3 (viscous: the 150 term is 95 %
# of Ergun) to 133 (inertial: the 1.75 term is 76 %)
BEDS = [(1e-3, 0.4, 0.05), (1e-3, 0.6, 0.3), (2e-3, 0.5, 0.2), (2e-3, 0.4, 1.0)]


@pytest.mark.parametrize("per_cell", [2, 3])  # 6 and 4 cells over the bed height
@pytest.mark.parametrize("d, eps_b, U", BEDS)
def test_whole_bed_pressure_drop_is_ergun(d, eps_b, U, per_cell):
    # bed_pressure_drop (GasSolver.pressure_drop, what stats.csv reports: boundary face
    # to boundary face, the gas's own hydrostatic part removed) against Ergun over the
    # bed height LAYERS * s at eps_b.  The bed ends lie in the gas, so the reversible
    # momentum-flux change of the gas entering (rho U^2 (1/eps^2 - 1)/2) is recovered at
    # its exit.  Measured: within 0.3 % at every point (was -6 ... -16 % before).
    gas, cp, st, s, H = _fixed_lattice_bed(d, eps_b, U, per_cell)
    mu = gas.model.gas.viscosity
    eps = 1.0 - st.n * math.pi * d ** 3 / 6.0 / ((2 * per_cell * s) ** 2 * LAYERS * s)
    assert eps == pytest.approx(eps_b, rel=1e-12)
    dp, hydro = gas.pressure_drop()
    ergun = ergun_pressure_gradient(U, eps, d, mu, gas.rho) * LAYERS * s
    assert dp - hydro == pytest.approx(ergun, rel=0.02), (dp - hydro, ergun)
    # the particles carry the bed's whole drop: sum of drag and -V_p grad p (less the
    # gas's hydrostatic buoyancy) per column area equals the same Ergun drop
    vp = math.pi * d ** 3 / 6.0
    area = (2 * per_cell * s) ** 2
    drag = float(np.sum(st.drag_beta * (st.u_gas[:, 2] - st.v[:, 2])))
    press = float(np.sum(st.f_ext[:, 2])) - st.n * vp * gas.rho * 9.81
    assert (drag + press) / area == pytest.approx(ergun, rel=0.02)
    # the drag alone is eps times it (001 eq (9): the gas-side pressure force is eps grad p)
    assert drag / area == pytest.approx(eps * ergun, rel=0.02)


def test_bed_on_the_distributor_differs_by_the_exit_momentum_flux_only():
    # A bed resting on the inlet face (no entrance into it): its drop is Ergun minus
    # the pressure the gas regains leaving the bed, the model-A (advective form)
    # Bernoulli term rho U^2 (1/eps^2 - 1)/2 (0.07 Pa of 10.7 here); the old
    # weighting charged the inlet-side half cell's drag to the inner face as well
    # (+0.75 cell: +12 % on 6 cells).  Tolerance: 0.3 % of Ergun.
    d, eps_b, U = 2e-3, 0.5, 0.2
    gas, cp, st, s, H = _fixed_lattice_bed(d, eps_b, U, 2, below=0)
    dp, hydro = gas.pressure_drop()
    ergun = ergun_pressure_gradient(U, eps_b, d, gas.model.gas.viscosity, gas.rho) * LAYERS * s
    bernoulli = 0.5 * gas.rho * U ** 2 * (1.0 / eps_b ** 2 - 1.0)
    assert dp - hydro == pytest.approx(ergun - bernoulli, abs=3e-3 * ergun)


def test_jump_pressure_fraction_closed_form():
    # two half cells in series: eps_p = sum(b/e) / sum(b/e^2); the face equation
    # eps_p dp/h = -beta_f u_f with beta_f = e_f sum(b/e), u_f = U/e_f gives
    # dp/h = -U sum(b/e^2) (the half cells' drops added)
    bP, bE, eP, eE = 2.0e5, 0.0, 0.45, 1.0
    assert jump_pressure_fraction(bP, bE, eP, eE, 0.725) == pytest.approx(eP, rel=1e-15)
    bP, bE, eP, eE = 3.0e4, 1.0e5, 0.7, 0.5
    ep = jump_pressure_fraction(bP, bE, eP, eE, 0.6)
    assert ep == pytest.approx((bP / eP + bE / eE) / (bP / eP**2 + bE / eE**2), rel=1e-15)
    U, ef = 0.3, 0.5 * (eP + eE)
    beta_f = ef * (bP / eP + bE / eE)
    assert -beta_f * (U / ef) / ep == pytest.approx(-U * (bP / eP**2 + bE / eE**2), rel=1e-14)
    # no drag on either side: the arithmetic mean
    assert jump_pressure_fraction(0.0, 0.0, 0.7, 0.5, 0.6) == 0.6
