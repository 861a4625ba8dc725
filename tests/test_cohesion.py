"""Van der Waals cohesion (seed 003 eq (28)) as the cohesion slot's first model.

The law against its closed form at several gaps; two spheres that stick and separate by
the maximum cohesive force; a sphere under a plate that hangs or falls by its weight;
interaction range and contact flags; dry bookkeeping unchanged.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from dem_setup import RHO, e_star, make_system, sphere_mass

from granulab.dem.contact.cohesion import (cohesion_force, cohesion_potential, interaction_range,
                                           van_der_waals_force)
from granulab.dem.contact.registry import C_NONE, C_VDW, COHESION_MODELS, history_width, model_id
from granulab.dem.forces import CT_COUNT
from granulab.dem.materials import Interaction, Material, pair_table
from granulab.dem.neighbors import TOUCH_COHESIVE, TOUCH_CONTACT
from granulab.geometry.primitives import Plane

A_003 = 1e-19    # J: seed 003 §3.3 ("Hamaker constant, taken as 10^-19 J")
S_MIN = 4e-10    # m: the usual minimum separation (Israelachvili)
S_CUT = 4e-9     # m


def eq28(A, d_a1, d_a2, delta):
    """Seed 003 eq (28) as printed: F_va = A/(12 delta^2) d_a1 d_a2/(d_a1 + d_a2)."""
    return A / (12.0 * delta ** 2) * d_a1 * d_a2 / (d_a1 + d_a2)


@pytest.mark.parametrize("s", [-2e-7, -1e-9, 0.0, 1e-10, 3.9e-10, 4e-10, 6e-10, 1e-9,
                               2.5e-9, 3.99e-9, 4e-9, 1e-8, 1e-3])
def test_vdw_force_against_eq28(s):
    d1, d2 = 1.0e-3, 3.0e-3
    r_star = (d1 / 2) * (d2 / 2) / (d1 / 2 + d2 / 2)
    if s >= S_CUT:
        expected = 0.0            # beyond the cut-off gap
    else:
        expected = eq28(A_003, d1, d2, max(s, S_MIN))  # capped at s_min (touching pairs)
    got = van_der_waals_force(A_003, r_star, s, S_MIN, S_CUT)
    assert got == pytest.approx(expected, rel=1e-14, abs=0.0)
    # through the slot's dispatch and the pair table, and none = no force
    mats = [Material("a", 2500.0, 1e7, 0.3)]
    pp = pair_table(mats, {(0, 0): Interaction(0.5, 0.3, hamaker=A_003, min_separation=S_MIN,
                                               cutoff_gap=S_CUT)})
    assert cohesion_force(C_VDW, pp, 0, 0, s, r_star) == pytest.approx(expected, rel=1e-14, abs=0.0)
    assert cohesion_force(C_NONE, pp, 0, 0, s, r_star) == 0.0


def test_vdw_numbers_and_sphere_plate_limit():
    # 1.8 mm particles of 003 table 1 at contact: A R*/(6 s_min^2), R* = 0.45 mm
    f = van_der_waals_force(A_003, 0.45e-3, 0.0, S_MIN, S_CUT)
    assert f == pytest.approx(1e-19 * 0.45e-3 / (6 * 0.16e-18), rel=1e-14)
    assert f == pytest.approx(4.6875e-5, rel=1e-12)
    # a plate is the limit d_a2 -> infinity of eq (28): R* -> R_1 (what walls use)
    d1 = 1.8e-3
    for s in (5e-10, 1e-9, 3e-9):
        assert van_der_waals_force(A_003, d1 / 2, s, S_MIN, S_CUT) == pytest.approx(
            eq28(A_003, d1, 1e9, s), rel=1e-11)


def test_vdw_potential_is_the_force_integral():
    # F = dV/ds (attraction magnitude) on both branches, V = 0 beyond s_cut, continuous at s_min
    mats = [Material("a", 2500.0, 1e7, 0.3)]
    pp = pair_table(mats, {(0, 0): Interaction(0.5, 0.3, hamaker=A_003)})
    R = 5e-4
    h = 1e-14
    for s in (-3e-9, -1e-10, 2e-10, 7e-10, 2e-9, 3.5e-9):
        dv = (cohesion_potential(C_VDW, pp, 0, 0, s + h, R)
              - cohesion_potential(C_VDW, pp, 0, 0, s - h, R)) / (2 * h)
        assert float(dv) == pytest.approx(van_der_waals_force(A_003, R, s, S_MIN, S_CUT), rel=1e-5)
    assert float(cohesion_potential(C_VDW, pp, 0, 0, S_CUT, R)) == 0.0
    assert float(cohesion_potential(C_VDW, pp, 0, 0, 1e-6, R)) == 0.0
    assert float(cohesion_potential(C_VDW, pp, 0, 0, S_MIN, R)) == pytest.approx(
        -A_003 * R / 6 * (1 / S_MIN - 1 / S_CUT), rel=1e-14)


def test_registry_declares_range_and_history():
    assert COHESION_MODELS == {"none": C_NONE, "van_der_waals": C_VDW, "liquid_bridge": 2}
    assert model_id("cohesion", "van_der_waals") == C_VDW
    mats = [Material("a", 2500.0, 1e7, 0.3), Material("b", 2500.0, 1e7, 0.3)]
    pp = pair_table(mats, {(0, 0): Interaction(0.5, 0.3, hamaker=A_003, cutoff_gap=3e-9),
                           (0, 1): Interaction(0.5, 0.3, hamaker=A_003, cutoff_gap=7e-9)})
    assert interaction_range(C_VDW, pp) == 7e-9       # the largest cut-off of any pair
    assert interaction_range(C_NONE, pp) == 0.0       # dry: pairs computed while overlapping
    assert history_width((1, 1, 1, C_VDW)) == 3       # van der Waals keeps no history
    assert history_width((1, 1, 2, C_VDW)) == 6       # epsd rolling adds its spring


def _hertz_k(r_star):
    """Hertz F = k delta^1.5, k = 4/3 E* sqrt(R*) (001 eq (11)), the tests' materials."""
    return 4.0 / 3.0 * e_star() * math.sqrt(r_star)


def _pull(force_factor, steps_ramp=6000, steps_hold=3000, dt=2e-6):
    """Two 1 mm spheres at rest, touching (gap 0), gravity-free, A = 1e-17 J; an external
    force +-F along the line of centres ramped from 0 to force_factor * F_max (the
    maximum cohesive force) over ~11 contact periods, then held.  Returns (overlap [m],
    F_max [N], state)."""
    r = 1e-3
    A = 1e-17
    _m, st, sol = make_system([[0, 0, 0], [2 * r, 0, 0]], r, restitution=0.3, friction=0.3,
                              cohesion="van_der_waals", hamaker=A)
    f_max = A * (r / 2) / (6 * S_MIN ** 2)
    st.f_ext = np.zeros((2, 3))
    for k in range(steps_ramp + steps_hold):
        f = force_factor * f_max * min(k / steps_ramp, 1.0)
        st.f_ext[0, 0] = -f
        st.f_ext[1, 0] = f
        sol.step(st, dt)
    gap = st.x[1, 0] - st.x[0, 0] - 2 * r
    return -gap, f_max, st


def test_touching_pair_at_rest_stays_at_the_hertz_equilibrium():
    overlap, f_max, st = _pull(0.0)
    # pulled into contact until the Hertz repulsion balances the capped attraction:
    # k delta^1.5 = F_max (damped oscillation, e = 0.3, decayed over ~17 periods)
    r_star = 0.5e-3
    assert overlap == pytest.approx((f_max / _hertz_k(r_star)) ** (2 / 3), rel=1e-3)
    assert np.abs(st.v).max() < 1e-6
    # momentum: the pair's forces are equal and opposite (third law to the bit)
    assert np.abs(st.v[0] + st.v[1]).max() <= 1e-18
    assert int(st.contacts.touch[0]) == TOUCH_CONTACT
    assert float(st.coll[:, CT_COUNT].sum()) == 2.0   # one contact, counted by both


@pytest.mark.parametrize("factor", [0.95, 1.05])
def test_pulled_pair_separates_above_the_maximum_cohesive_force(factor):
    overlap, f_max, st = _pull(factor)
    if factor < 1.0:
        # below F_max the contact holds: Hertz repulsion F_max - F at the new overlap
        assert overlap == pytest.approx(((1 - factor) * f_max / _hertz_k(0.5e-3)) ** (2 / 3),
                                        rel=2e-2)
        assert int(st.contacts.touch[0]) == TOUCH_CONTACT
    else:
        # above it nothing holds the pair: far beyond the cut-off, moving apart
        assert -overlap > 1e-6
        assert st.v[1, 0] - st.v[0, 0] > 0.0


def _hang(weight_ratio, steps=6000, dt=2e-6):
    """A 1 mm sphere released at rest touching the underside of a plate, gravity 9.81
    m/s^2 away from it; the Hamaker constant set so that the maximum cohesive force (the
    sphere-plate limit of eq (28), R* = R) is ``weight_ratio`` times its weight."""
    r = 1e-3
    w = sphere_mass(r) * 9.81
    A = weight_ratio * w * 6 * S_MIN ** 2 / r
    plate = Plane([0, 0, 0], [0, 0, -1])  # particles below
    _m, st, sol = make_system([[0, 0, -r]], r, walls=[plate], restitution=0.3, friction=0.3,
                              gravity=(0, 0, -9.81), cohesion="van_der_waals", hamaker=A)
    v_half = 0.0
    for k in range(steps):
        sol.step(st, dt)
        if k == steps // 2 - 1:
            v_half = float(st.v[0, 2])
    return st, w, r, steps * dt, v_half


def test_sphere_under_plate_stays_when_cohesion_exceeds_its_weight():
    st, w, r, _t, _v = _hang(1.1)
    overlap = st.x[0, 2] + r  # pressed into the plate by F_max - W
    assert overlap == pytest.approx((0.1 * w / _hertz_k(r)) ** (2 / 3), rel=1e-2)
    assert abs(st.v[0, 2]) < 1e-6
    assert float(st.wall_tally[0, 0, 0]) == 1.0  # one wall impact (the first touch)


def test_sphere_under_plate_falls_when_cohesion_is_below_its_weight():
    st, w, r, t, v_half = _hang(0.9)
    # it leaves the plate at once (net force 0.1 W away while the gap is below s_min)
    # and falls freely past the few-nm cut-off: over the second half dv = -g t/2 (round-off)
    assert st.x[0, 2] < -r - 1e-4
    assert float(st.v[0, 2]) - v_half == pytest.approx(-9.81 * t / 2, rel=1e-9)
    # delayed only by the cohesive start (~sqrt(2 s_min / (0.1 g)) = 29 us of 12 ms)
    assert 0.0 < float(st.v[0, 2]) + 9.81 * t < 9.81 * 1e-4
    assert float(st.wall_tally[0, 0, 0]) == 0.0  # never touched: no impact


def test_pair_inside_the_range_attracts_without_a_collision():
    # a gap of 0.5 s_cut: attraction A R*/(6 s^2) on both, equal and opposite, flagged
    # cohesive, no collision counted and no contact tallied
    r = 1e-3
    s_cut = 2e-6
    gap = 1e-6
    A = 1e-19
    _m, st, sol = make_system([[0, 0, 0], [2 * r + gap, 0, 0]], r, cohesion="van_der_waals",
                              hamaker=A, cutoff_gap=s_cut,
                              velocities=[[1e-4, 0, 0], [-1e-4, 0, 0]])  # closing slowly
    sol.initialize(st, 1e-6)
    f = A * (r / 2) / (6 * gap ** 2)
    assert st.force[0, 0] == pytest.approx(f, rel=1e-12)    # towards +x (the partner)
    assert st.force[1, 0] == -st.force[0, 0]
    assert int(st.contacts.touch[0]) == TOUCH_COHESIVE
    assert float(st.coll[:, CT_COUNT].sum()) == 0.0
    assert int(st.contacts.partners().sum()) == 0
    # the neighbour list holds the pair: cutoff = r_i + r_j + range + skin
    assert st.contacts.reach == s_cut and st.contacts.pairs == 1
    # it comes into contact (after 5 ms): that touch is one collision of each particle
    for _ in range(6000):
        sol.step(st, 1e-6)
    assert int(st.contacts.touch[0]) in (1, 2)
    assert float(st.coll[:, CT_COUNT].sum()) == 2.0


def test_wall_inside_the_range_attracts_without_an_impact():
    r = 1e-3
    s_cut = 2e-6
    gap = 1e-6
    A = 1e-19
    plate = Plane([0, 0, 0], [0, 0, 1])
    _m, st, sol = make_system([[0, 0, r + gap]], r, walls=[plate], cohesion="van_der_waals",
                              hamaker=A, cutoff_gap=s_cut)
    sol.initialize(st, 1e-6)
    assert st.force[0, 2] == pytest.approx(-A * r / (6 * gap ** 2), rel=1e-12)
    assert float(st.wall_tally[0, 0, 0]) == 0.0
    assert int(st.slot_wall[0, 0]) == -1  # no history slot taken


def test_dry_pair_out_of_contact_feels_nothing():
    # cohesion "none": a gap of 1 nm is no interaction (range 0), even with A > 0 set
    r = 1e-3
    _m, st, sol = make_system([[0, 0, 0], [2 * r + 1e-9, 0, 0]], r, hamaker=1e-19)
    sol.initialize(st, 1e-6)
    assert st.contacts.reach == 0.0
    assert np.all(st.force == 0.0)
    assert int(st.contacts.touch[0]) == 0


def test_case_cohesion_settings_are_checked():
    from pydantic import ValidationError

    from granulab.config.schema import DEMSettings, InteractionSpec

    assert DEMSettings(cohesion="van_der_waals").cohesion == "van_der_waals"
    # names are checked by the builder (config checks types and ranges): file, key, value,
    # allowed names
    from pathlib import Path

    from granulab.config import load_case
    from granulab.dem.build import check_contact_models
    from granulab.errors import CaseError

    path = Path(__file__).resolve().parents[1] / "src/granulab/cases/bottom_spray/bottom_spray_small_cohesive.toml"
    case = load_case(path)
    assert check_contact_models(case)[-1] == C_VDW
    case.dem.cohesion = "capillary"
    with pytest.raises(CaseError) as ei:
        check_contact_models(case)
    msg = str(ei.value)
    assert "bottom_spray_small_cohesive.toml" in msg and "dem.cohesion" in msg
    assert "'capillary'" in msg and "allowed: liquid_bridge, none, van_der_waals" in msg
    with pytest.raises(ValidationError, match="cutoff_gap = 4e-10 m must exceed min_separation"):
        InteractionSpec(materials=["a", "a"], restitution=0.5, friction=0.3, hamaker=1e-19,
                        cutoff_gap=4e-10)
    with pytest.raises(ValidationError, match="hamaker"):
        InteractionSpec(materials=["a", "a"], restitution=0.5, friction=0.3, hamaker=-1.0)
    assert RHO > 0
