"""Wet restitution (seed 000, "collision types for different moisture contents"):
e = e1 (1 - phi)^2 + 2 e2 phi (1 - phi) + e3 phi^2, phi the wetted surface fraction, as an
option of the linear normal contact's dashpot; and its case checks."""
from __future__ import annotations

import math

import numpy as np
import pytest

from granulab.dem.contact.normal import wet_restitution

E1, E2, E3 = 0.9, 0.6, 0.2


@pytest.mark.parametrize("phi,expected", [(0.0, E1), (0.5, 0.25 * E1 + 0.5 * E2 + 0.25 * E3),
                                          (1.0, E3)])
def test_formula_at_0_half_1(phi, expected):
    assert wet_restitution(E1, E2, E3, phi, phi) == pytest.approx(expected, rel=1e-15)
    # the 000 form literally
    assert wet_restitution(E1, E2, E3, phi, phi) == pytest.approx(
        E1 * (1 - phi) ** 2 + E2 * 2 * phi * (1 - phi) + E3 * phi ** 2, rel=1e-15)


def test_two_fractions_and_a_wall():
    # partners with different fractions: probabilities of dry-dry, dry-wet, wet-wet
    e = wet_restitution(E1, E2, E3, 0.2, 0.6)
    assert e == pytest.approx(E1 * 0.8 * 0.4 + E2 * (0.2 * 0.4 + 0.6 * 0.8) + E3 * 0.12, rel=1e-15)
    # a dry wall (phi_j = 0): e1 (1 - phi) + e2 phi
    assert wet_restitution(E1, E2, E3, 0.3, 0.0) == pytest.approx(E1 * 0.7 + E2 * 0.3, rel=1e-15)


def _rebound(phi, restitution, wet):
    """Relative rebound / impact speed of two spheres (linear spring-dashpot, no bridges,
    dt = t_c / 1000); ``wet``: the pair's e(phi) option on with fractions phi."""
    from dem_setup import make_system

    from granulab.dem.materials import P_E_PARTLY_WET, P_E_WET

    r, v0 = 1e-3, 0.2
    _m, st, sol = make_system([[0, 0, 0], [2 * r + 1e-5, 0, 0]], r, restitution=restitution,
                              normal="linear", tangential="none", stiffness=1e5,
                              velocities=[[v0 / 2, 0, 0], [-v0 / 2, 0, 0]])
    if wet:
        st.add_array("wetted_fraction")
        st.wetted_fraction[...] = phi
        pp = sol.pp.copy()
        pp[..., P_E_WET] = E3
        pp[..., P_E_PARTLY_WET] = E2
        sol.pp = pp
    dt = math.pi * math.sqrt(st.mass[0] / 2 / 1e5) / 1000
    for _ in range(10000):
        sol.step(st, dt)
    return float(st.v[1, 0] - st.v[0, 0]) / v0


@pytest.mark.parametrize("phi", [0.0, 0.5, 1.0])
def test_dem_rebound_follows_e_phi(phi):
    """The dashpot of e(phi) (003 eq (19), exact for the linear law): the DEM rebound equals
    a dry run with restitution = e(phi) (the same dashpot: to round-off) and e(phi) itself
    to the Verlet error of a velocity-dependent force at dt = t_c / 1000 (< 0.5 %; 1 % at e = 0.2 with t_c / 300)."""
    e = wet_restitution(E1, E2, E3, phi, phi)
    got = _rebound(phi, E1, True)
    assert got == pytest.approx(_rebound(phi, e, False), rel=1e-12)
    assert got == pytest.approx(e, rel=5e-3)


def test_wet_restitution_needs_the_linear_model(tmp_path):
    from pathlib import Path

    from granulab.config import load_case
    from granulab.dem.build import build_dem
    from granulab.backend import get_backend
    from granulab.errors import CaseError

    path = Path(__file__).resolve().parents[1] / "src/granulab/cases/rotor/rotor_small_wet.toml"
    case = load_case(path)
    case.interactions[0].restitution_wet = 0.5
    with pytest.raises(CaseError) as ei:
        build_dem(case, get_backend("cpu"))
    msg = str(ei.value)
    assert "rotor_small_wet.toml" in msg and "interactions[0].restitution_wet" in msg
    assert "linear" in msg and "0.5" in msg
    assert np.isfinite(1.0)
