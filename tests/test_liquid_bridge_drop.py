"""A wet sphere dropped on a wetted plate (liquid bridge, viscous forces only): the rebound
against the lubrication force integrated analytically, the Stokes-number restitution, and
sticking below the critical Stokes number.

Analytic solution (001 eq (24) with R* = R for a plate, h = max(s, h_min), h_min = 2 h_a
(000 viscous-force slide); capillary force off (gamma = 0), no gravity, linear normal
spring-dashpot (003 eqs (18)-(19)) so every phase is closed-form):

* approach, from the film touch s = h_f (particle film + wall film) to contact:
  m dv = c ds / max(s, h_min), c = 6 pi eta R^2, so v_1 = v_0 - (c/m) (1 + ln(h_f/h_min));
* contact: a linear oscillator with the dry dashpot plus c / h_min, restitution
  e_c = exp(-pi zeta / sqrt(1 - zeta^2)), zeta = (eta_d + c/h_min) / (2 sqrt(m k)):
  v_2 = e_c v_1;
* departure, from contact to the rupture gap l_max (001 eq (22), u_im = v_0):
  v_3 = v_2 - (c/m) (1 + ln(l_max/h_min)).

So e_wet = v_3 / v_0 = e_c (1 - a/St) - b/St with St = m v_0 / c (the Stokes number),
a = 1 + ln(h_f/h_min), b = 1 + ln(l_max/h_min): the Stokes-number form
e_wet = e_c (1 - St_c/St) with St_c = a + b/e_c, and the sphere sticks for St <= St_c.
The DEM (velocity Verlet, dt = 1e-7 s against a viscous time m h_min / c >= 1e-4 s and a
contact time of 1e-5 s) is compared with it to 0.5 % of v_0 (first-order error of the
velocity-dependent force in dt: ~ dt / (m h_min / c) ~ 1e-3).
"""
from __future__ import annotations

import math

import pytest
from wet_setup import RHO, RHO_L, wet_system

from granulab.dem.bridges import WET_FORM_PW, WET_RUPT_PW
from granulab.dem.contact.liquid_bridge import (film_thickness, rupture_length,
                                                stokes_restitution, wall_film_share)
from granulab.geometry.primitives import Plane

R = 1e-3
M = RHO * 4 / 3 * math.pi * R ** 3
K = 1e6          # N/m
E_DRY = 0.9
H_A = 1e-6       # roughness: h_min = 2 h_a (000)
THETA = 45.0     # 001 table 2 particle-wall
DT = 1e-7


def analytic(v0, eta, L, hw):
    """(v_3 [m/s] (<= 0: sticks), St, St_c) of the module docstring."""
    c = 6 * math.pi * eta * R ** 2
    h_min = 2 * H_A
    h_f = film_thickness(L / RHO_L, R) + hw
    V_b = (L / 2 + RHO_L * wall_film_share(hw, R)) / RHO_L
    l_max = rupture_length(math.radians(THETA), V_b, R, 4.424, v0, 1)
    ln_e = math.log(E_DRY)
    eta_d = -2 * ln_e * math.sqrt(M * K) / math.sqrt(math.pi ** 2 + ln_e ** 2)
    zeta = (eta_d + c / h_min) / (2 * math.sqrt(M * K))
    e_c = math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))
    a = 1 + math.log(h_f / h_min)
    b = 1 + math.log(l_max / h_min)
    St = M * v0 / c
    v1 = v0 - v0 * a / St
    v3 = e_c * v1 - v0 * b / St if v1 > 0 else -1.0
    return v3, St, a + b / e_c, e_c


def drop(v0, eta, L, hw, t_max=0.05):
    """DEM: the sphere starts just outside the film touch moving down at v0 [m/s].
    Returns (rebound speed after the rupture or None, bridge still intact, gap [m]).
    dt = 1e-7 s within 20 um of the plate; beyond, a step moves the sphere by at most 1 %
    of its gap (the viscous force varies on that scale), capped at 1e-5 s."""
    h_f = film_thickness(L / RHO_L, R) + hw
    _m, st, sol = wet_system([[0, 0, R + h_f + 1e-6]], R, liquid=L,
                             walls=[Plane([0, 0, 0], [0, 0, 1])], restitution=E_DRY,
                             stiffness=K, velocities=[[0, 0, -v0]], surface_tension=0.0,
                             liquid_viscosity=eta, contact_angle=THETA, roughness=H_A,
                             wall_film_thickness=hw, max_bridge_length=5e-3)
    t = 0.0
    while t < t_max:
        s = float(st.x[0, 2]) - R
        dt = DT if s < 2e-5 else min(1e-5, 0.01 * s / max(abs(float(st.v[0, 2])), 1e-12))
        sol.step(st, dt)
        t += dt
        if st.wet_tally[0, WET_RUPT_PW] == 1:
            assert st.wet_tally[0, WET_FORM_PW] == 1
            return float(st.v[0, 2]), False, s
    return None, bool(st.wet_tally[0, WET_FORM_PW] == 1), float(st.x[0, 2]) - R


L0 = 0.02 * 4 / 3 * math.pi * R ** 3 * RHO_L  # 2 vol-% film [kg]


@pytest.mark.parametrize("eta,L,hw", [(2e-3, L0, 1e-5), (5e-3, L0, 1e-5), (1e-2, L0, 1e-5),
                                      (5e-3, 3 * L0, 1e-5), (5e-3, L0, 6e-5)])
def test_rebound_against_integrated_lubrication(eta, L, hw):
    v0 = 1.0
    v3, St, St_c, e_c = analytic(v0, eta, L, hw)
    assert St > St_c and v3 > 0
    v_dem, _, _ = drop(v0, eta, L, hw)
    assert v_dem == pytest.approx(v3, abs=5e-3 * v0)
    # the Stokes-number form of the same result (liquid_bridge.stokes_restitution)
    assert stokes_restitution(e_c, St, St_c) == pytest.approx(v3 / v0, rel=1e-12)


def test_rebound_falls_with_viscosity_and_film_thickness():
    v0 = 1.0
    by_eta = [drop(v0, eta, L0, 1e-5)[0] for eta in (2e-3, 5e-3, 1e-2)]
    assert by_eta[0] > by_eta[1] > by_eta[2] > 0
    by_film = [drop(v0, 5e-3, L, 1e-5)[0] for L in (L0, 3 * L0, 9 * L0)]
    assert by_film[0] > by_film[1] > by_film[2] > 0
    # dry reference: the wet rebound is below e_dry v0
    assert by_eta[0] < E_DRY * v0


def test_sticks_below_the_critical_stokes_number():
    eta, hw = 1e-2, 1e-5
    c = 6 * math.pi * eta * R ** 2
    # St_c depends weakly on v0 through l_max (u_im = v0): solve St(v0) = St_c(v0)
    v = 0.3
    for _ in range(50):
        v = analytic(v, eta, L0, hw)[2] * c / M
    _v3, St, St_c, e_c = analytic(v, eta, L0, hw)
    assert St == pytest.approx(St_c, rel=1e-9)
    v_up, _, _ = drop(1.5 * v, eta, L0, hw)
    assert v_up is not None and v_up > 0             # above St_c: rebounds
    assert v_up == pytest.approx(analytic(1.5 * v, eta, L0, hw)[0], abs=5e-3 * v)
    # below St_c: the bridge holds it; it stops where the departure integral uses up
    # e_c v_1: h_stop = h_min exp(m e_c v_1 / c - 1) < l_max
    v0 = 0.7 * v
    v1 = v0 - (c / M) * (1 + math.log((film_thickness(L0 / RHO_L, R) + hw) / (2 * H_A)))
    h_stop = 2 * H_A * math.exp(M * e_c * v1 / c - 1)
    v_st, intact, gap = drop(v0, eta, L0, hw, t_max=0.05)
    assert v_st is None and intact
    assert gap == pytest.approx(h_stop, rel=0.02)
    assert stokes_restitution(e_c, 0.7 * St_c, St_c) == 0.0
