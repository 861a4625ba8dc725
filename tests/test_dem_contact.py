"""Tier 1-2: single contacts through the full DEM engine against closed forms.

References: restitution by construction (001 eq (13) with alpha(e) calibrated, 003 eq
(19) exact for the linear law); Hertz duration t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5)
(Johnson, Contact Mechanics, 1985, eq 11.24); linear duration pi/omega_d (003 eq (29)
corrected); oblique gross-sliding impact from the impulse equations (Maw, Barber &
Fawcett 1976): v_t' = v_t - mu (1+e) v_n, w' = 5 mu (1+e) v_n / (2R).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from dem_setup import e_star, make_system, sphere_mass

from granulab.dem.contact.normal import hertz_contact_duration, linear_contact_duration
from granulab.geometry.primitives import Plane

R = 1e-3
FLOOR = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def _impact(kind, model, e, v0, steps_per_contact=200, stiffness=2e3):
    """Return (achieved restitution, measured contact duration)."""
    m = sphere_mass(R)
    if kind == "wall":
        m_star, R_star = m, R
    else:
        m_star, R_star = m / 2, R / 2
    if model == "hertz":
        t_c = hertz_contact_duration(m_star, R_star, e_star(), v0)
    else:
        t_c = linear_contact_duration(e, m_star, stiffness)
    dt = t_c / steps_per_contact
    gap = 3 * v0 * dt
    if kind == "wall":
        pos, vel, walls = [[0, 0, R + gap]], [[0, 0, -v0]], [FLOOR]
    else:
        pos = [[-R - gap / 2, 0, 0], [R + gap / 2, 0, 0]]
        vel, walls = [[v0 / 2, 0, 0], [-v0 / 2, 0, 0]], []
    _, st, sol = make_system(pos, R, walls=walls, restitution=e, normal=model,
                             tangential="none", velocities=vel,
                             stiffness=stiffness if model == "linear" else None)
    touching = 0
    for _ in range(int(3 * steps_per_contact + 10)):
        sol.step(st, dt)
        if kind == "wall":
            touching += int(st.touch_w[0, 0])
        else:
            touching += int(st.contacts.touch.max()) if st.contacts.touch.size else 0
    if kind == "wall":
        e_got = st.v[0, 2] / v0
    else:
        e_got = (st.v[1, 0] - st.v[0, 0]) / v0
    return e_got, touching * dt, t_c


@pytest.mark.parametrize("model", ["hertz", "linear"])
@pytest.mark.parametrize("kind", ["wall", "pair"])
@pytest.mark.parametrize("e", [0.3, 0.6, 0.9, 0.99])
def test_restitution_is_the_input(model, kind, e):
    # Tolerance 1% (issue requirement); alpha(e) is calibrated for exactly the integrated
    # law.  Hertz: the force is continuous at first touch, the Verlet error is O(dt^2):
    # 1e-4 at 200 steps per contact.  Linear: the dashpot force jumps from 0 to eta v at
    # first touch and back at separation, an O(dt/t_c) error (0.5-1% at 200 steps for
    # e = 0.3), so it gets 1000 steps per contact.
    steps = 200 if model == "hertz" else 1000
    for v0 in (0.1, 1.0, 5.0):
        e_got, _, _ = _impact(kind, model, e, v0, steps_per_contact=steps)
        assert e_got == pytest.approx(e, rel=0.01), (model, kind, e, v0, e_got)


@pytest.mark.parametrize("v0", [0.1, 1.0, 5.0])
def test_hertz_elastic_contact_duration(v0):
    # Elastic Hertz: t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5) (the prefactor 2.868 is exact to
    # 0.1%); duration counted in steps with dt = t_c/200, so +-1 step = 0.5%: 2% holds.
    for kind in ("wall", "pair"):
        _, t_meas, t_c = _impact(kind, "hertz", 1.0, v0)
        assert t_meas == pytest.approx(t_c, rel=0.02), (kind, v0)


@pytest.mark.parametrize("e", [0.5, 1.0])
def test_linear_contact_duration(e):
    # Linear spring-dashpot: t_c = sqrt(m* (pi^2 + ln^2 e) / k) exactly (unclipped law).
    _, t_meas, t_c = _impact("wall", "linear", e, 1.0)
    assert t_meas == pytest.approx(t_c, rel=0.01)


@pytest.mark.parametrize("model", ["hertz", "linear"])
def test_oblique_impact_gross_sliding(model):
    mu, e, vn, vt = 0.2, 0.9, 1.0, 5.0  # vt/vn = 5 > (7/2) mu (1+e) = 1.33: slides throughout
    m = sphere_mass(R)
    if model == "hertz":
        t_c = hertz_contact_duration(m, R, e_star(), vn)
    else:
        t_c = linear_contact_duration(e, m, 2e3)
    dt = t_c / 300
    _, st, sol = make_system([[0, 0, R + 2 * vn * dt]], R, walls=[FLOOR], restitution=e,
                             friction=mu, normal=model, tangential=model if model == "linear" else "mindlin",
                             velocities=[[vt, 0, -vn]], stiffness=2e3 if model == "linear" else None)
    for _ in range(900):
        sol.step(st, dt)
    assert st.v[0, 2] == pytest.approx(e * vn, rel=0.01)
    assert st.v[0, 0] == pytest.approx(vt - mu * (1 + e) * vn, rel=0.02)
    # rolling direction for motion along +x on a floor below: omega_y > 0
    assert st.w[0, 1] == pytest.approx(5 * mu * (1 + e) * vn / (2 * R), rel=0.02)


def _resting_height(E_star_val, m, g=9.81):
    """Static Hertz overlap under weight: m g = 4/3 E* sqrt(R) delta^(3/2)."""
    delta = (m * g / (4.0 / 3.0 * E_star_val * math.sqrt(R))) ** (2.0 / 3.0)
    return R - delta


def _fit_acceleration(ts, vs):
    return np.polyfit(ts, vs, 1)[0]


def test_constant_torque_rolling_friction_deceleration():
    # Rolling sphere with resistance torque mu_r R F_n: a = -(5/7) mu_r g (derivation in
    # granulab.dem.contact.rolling).  2% tolerance: the static overlap oscillation is damped
    # (e = 0.5) before the fit window starts.
    mu_r, g, v0 = 0.02, 9.81, 0.3
    m = sphere_mass(R)
    z0 = _resting_height(e_star(), m)
    dt = 2e-6
    _, st, sol = make_system([[0, 0, z0]], R, walls=[FLOOR], restitution=0.5, friction=0.5,
                             rolling_friction=mu_r, rolling="constant_torque",
                             gravity=(0, 0, -g), velocities=[[v0, 0, 0]], omegas=[[0, v0 / R, 0]])
    ts, vs = [], []
    for k in range(6000):
        sol.step(st, dt)
        if k > 1000 and k % 50 == 0:
            ts.append(st.time)
            vs.append(st.v[0, 0])
    a = _fit_acceleration(np.array(ts), np.array(vs))
    assert a == pytest.approx(-5.0 / 7.0 * mu_r * g, rel=0.02)


@pytest.mark.parametrize("theta_deg, mu", [(20.0, 0.5), (30.0, 0.1)])
def test_sphere_on_incline_rolls_or_slides(theta_deg, mu):
    # Rolls without slip at (5/7) g sin(theta) if mu >= (2/7) tan(theta) (20 deg: need
    # 0.104 <= 0.5), else slides at g (sin - mu cos) (30 deg: need 0.165 > 0.1).
    th, g = math.radians(theta_deg), 9.81
    m = sphere_mass(R)
    # gravity tilted instead of the plane: identical mechanics
    grav = (g * math.sin(th), 0.0, -g * math.cos(th))
    delta = (m * g * math.cos(th) / (4.0 / 3.0 * e_star() * math.sqrt(R))) ** (2.0 / 3.0)
    dt = 2e-6
    _, st, sol = make_system([[0, 0, R - delta]], R, walls=[FLOOR], restitution=0.5,
                             friction=mu, gravity=grav)
    ts, vs = [], []
    for k in range(5000):
        sol.step(st, dt)
        if k > 1000 and k % 25 == 0:
            ts.append(st.time)
            vs.append(st.v[0, 0])
    a = _fit_acceleration(np.array(ts), np.array(vs))
    if mu >= 2.0 / 7.0 * math.tan(th):
        expected = 5.0 / 7.0 * g * math.sin(th)
    else:
        expected = g * (math.sin(th) - mu * math.cos(th))
    assert a == pytest.approx(expected, rel=0.02)
