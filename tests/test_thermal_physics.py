"""Thermal physics against closed forms and an independent ODE solution (issue 14).

* correlations and saturation pressure at hand-checked points;
* a single wet particle in hot gas of fixed state: evaporation rate, film (wet-bulb)
  plateau and drying time of :func:`granulab.thermal.film.thermal_particle_body` against
  seed 000's film balances integrated by scipy's Radau (1 %);
* a bed at uniform temperature in gas of another temperature relaxes with the
  Ranz-Marshall rate;
* conduction between two touching spheres (002 eq (11)) against the closed form;
* growth: spraying suspension mass M (water part x_w) onto N particles raises the total
  solid volume by M (1 - x_w) / rho_s (to 1e-9), the seed's reading of x_w.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from granulab.backend import get_backend
from granulab.thermal import film
from granulab.thermal.correlations import nusselt_gunn, nusselt_ranz_marshall
from granulab.thermal.saturation import p_sat_antoine, p_sat_magnus, saturation_humidity
from thermal_setup import GAS, PROPS, Particles, conduction_rates

BE = get_backend("cpu")


def test_correlations_and_saturation_at_known_points():
    assert nusselt_ranz_marshall(0.0, 0.7) == 2.0  # conduction limit of a sphere
    assert nusselt_ranz_marshall(100.0, 1.0) == pytest.approx(8.0, rel=1e-12)
    # Gunn at eps = 1: 2 (1 + 0.7 Re^0.2 Pr^1/3) + 0.13 Re^0.7 Pr^1/3
    re, pr = 50.0, 0.7
    want = 2.0 * (1 + 0.7 * re ** 0.2 * pr ** (1 / 3)) + 0.13 * re ** 0.7 * pr ** (1 / 3)
    assert nusselt_gunn(1.0, re, pr) == pytest.approx(want, rel=1e-12)
    assert nusselt_gunn(0.4, 0.0, pr) == pytest.approx(7 - 4 + 0.8, rel=1e-12)
    # steam tables: p_sat(100 C) = 101.325 kPa, p_sat(20 C) = 2.339 kPa, p_sat(50 C) = 12.35 kPa
    assert p_sat_antoine(373.15) == pytest.approx(101325.0, rel=2e-3)
    assert p_sat_antoine(293.15) == pytest.approx(2339.0, rel=5e-3)
    assert p_sat_magnus(293.15) == pytest.approx(2339.0, rel=5e-3)
    assert p_sat_antoine(323.15) == pytest.approx(12352.0, rel=5e-3)
    # saturated air at 20 C, 1 atm: 14.7 g vapour per kg dry air -> mass fraction 0.01449
    assert saturation_humidity(1, 293.15, 101325.0) == pytest.approx(0.01449, rel=5e-3)


# --- single wet particle, fixed gas -------------------------------------------------------
R, RHO_P, PHI0, H0 = 1e-3, 1500.0, 0.5, 50e-6
T_G, Y_G, U = 333.15, 0.005, 1.0


def _film_ode():
    """Seed 000's balances for one particle, written out independently of the kernel."""
    p = {**PROPS, **GAS}
    d = 2 * R
    a_p = math.pi * d * d
    m_p = 4 / 3 * math.pi * R ** 3 * RHO_P
    re = p["rho_g"] * U * d / p["mu_g"]
    pr = p["mu_g"] * p["c_pg"] / p["k_g"]
    sc = p["mu_g"] / (p["rho_g"] * p["d_v"])
    alpha = (2 + 0.6 * re ** 0.5 * pr ** (1 / 3)) * p["k_g"] / d
    beta = (2 + 0.6 * re ** 0.5 * sc ** (1 / 3)) * p["d_v"] / d
    m0 = p["rho_l"] * H0 * PHI0 * a_p
    m_c = p["rho_l"] * p["h_crit"] * PHI0 * a_p  # film mass at the critical thickness

    def y_sat(T):
        ps = 133.322368 * 10 ** (8.07131 - 1730.63 / (233.426 + T - 273.15))
        return 18.015 * ps / (18.015 * ps + 28.965 * (p["pressure"] - ps))

    def rates(y):
        tp, tf, m = y
        m = max(m, 0.0)
        a_f = PHI0 * a_p if m >= m_c else PHI0 * a_p * math.sqrt(m / m_c)
        h = m / (p["rho_l"] * a_f) if a_f > 0 else 1.0
        mdot = max(beta * p["rho_g"] * a_f * (y_sat(tf) - Y_G), 0.0)
        q_af = alpha * a_f * (T_G - tf)
        q_ap = alpha * (a_p - a_f) * (T_G - tp)
        q_pf = 2 * p["k_l"] / h * a_f * (tp - tf)
        lat = p["latent0"] + (p["c_pv"] - p["c_l"]) * (tf - 273.15)
        return (q_ap - q_pf) / (m_p * p["c_s"]), (q_af + q_pf - mdot * lat) / (max(m, 1e-300) * p["c_l"]), -mdot

    def rhs(t, y):
        return list(rates(y))

    def dry(t, y):
        return y[2] - 1e-7 * m0
    dry.terminal = True
    sol = solve_ivp(rhs, (0, 200), [293.15, 293.15, m0], method="Radau", rtol=1e-9, atol=[1e-9, 1e-9, 1e-18],
                    events=dry, dense_output=True)
    return sol, rates, m0, (alpha, beta, y_sat, p)


def test_single_wet_particle_dries_as_the_film_balance():
    sol, rates, m0, (alpha, beta, y_sat, p) = _film_ode()
    t_dry = float(sol.t_events[0][0])
    part = Particles(BE, [R], density=RHO_P)
    part["liquid"][0] = m0
    part["spray"][0, 2] = PHI0
    part["t_gas"][0] = T_G
    part["y_gas"][0] = Y_G
    part["u_gas"][0, 2] = U
    T = 0.005
    t, rate5, tf5, evap = 0.0, None, None, 0.0
    while part.host("liquid")[0] > 0.0 and t < 200:
        out = part.step(T)
        t += T
        evap += out[film.OUT_W_GAS]
        if rate5 is None and t >= 5.0:
            rate5, tf5 = out[film.OUT_W_GAS] / T, part.host("film_temperature")[0]
            tp5 = part.host("temperature")[0]
    y5 = sol.sol(5.0 - T / 2)
    ode_rate5 = -rates(y5)[2]
    assert rate5 == pytest.approx(ode_rate5, rel=0.01)
    # the film sits on its wet-bulb plateau (the particle under it warms slowly)
    tf_ode = sol.sol(5.0)[1]
    assert abs(tf5 - tf_ode) <= 0.01 * (T_G - tf_ode)
    # psychrometric wet bulb: alpha (T_g - T_w) = beta rho_g (Y_sat(T_w) - Y_g) L(T_w)
    t_wb = brentq(lambda tw: alpha * (T_G - tw) - beta * p["rho_g"] * (y_sat(tw) - Y_G)
                  * (p["latent0"] + (p["c_pv"] - p["c_l"]) * (tw - 273.15)), 273.2, T_G)
    # the film lies between the wet bulb (no heat from the particle) and the particle,
    # which its dry part heats faster than the film's evaporation cools it
    assert t_wb < tf5 < tp5 < T_G
    assert t == pytest.approx(t_dry, rel=0.01)
    assert evap == pytest.approx(m0, rel=1e-12)  # all the water went to the gas


def test_bed_relaxes_with_the_ranz_marshall_rate():
    radii = np.array([0.5e-3, 1e-3, 2e-3])
    part = Particles(BE, radii, density=RHO_P, temperature=293.15)
    part["t_gas"][...] = T_G
    part["u_gas"][:, 2] = U
    p = {**PROPS, **GAS}
    d = 2 * radii
    re = p["rho_g"] * U * d / p["mu_g"]
    nu = 2 + 0.6 * re ** 0.5 * (p["mu_g"] * p["c_pg"] / p["k_g"]) ** (1 / 3)
    lam = nu * p["k_g"] / d * math.pi * d * d / (4 / 3 * math.pi * radii ** 3 * RHO_P * p["c_s"])
    T = 1e-3 / lam.max()  # backward Euler: (1 + lam T)^-n -> exp(-lam t), error ~ lam T / 2
    n = 2000  # t = 2 / lam_max
    e_gas = 0.0
    for _ in range(n):
        e_gas += part.step(T)[film.OUT_E_GAS]
    t = n * T
    want = T_G + (293.15 - T_G) * np.exp(-lam * t)
    got = part.host("temperature")
    # the implicit update relaxes each particle exactly by (1 + lam T)^-n: the rate is lam
    assert np.allclose(got - T_G, (293.15 - T_G) * (1 + lam * T) ** -n, rtol=1e-10, atol=0)
    # and that is the exponential within lam^2 t T / 2 <= 1e-3 (relative)
    assert np.allclose(got - T_G, want - T_G, rtol=1.5e-3, atol=0)
    # what the particles gained the gas lost, to round-off
    gained = np.sum(part.host("mass") * p["c_s"] * (got - 293.15))
    assert -e_gas == pytest.approx(gained, rel=1e-12)


def test_conduction_between_two_touching_spheres():
    k_s, r, delta = 2.0, 1e-3, 2e-6
    x = np.array([[0, 0, 0], [2 * r - delta, 0, 0]], float)
    radius = np.array([r, r])
    temp = np.array([350.0, 300.0])
    # half list: particle 0 owns the pair (0, 1); the incoming list of 1 holds slot 0
    q = conduction_rates(BE, [0, 1, 1], [1], [1], [0, 0, 1], [0], x, radius, temp, k_s / 2)
    h_closed = 2.0 * k_s * math.sqrt(r * delta / 2)  # 4 r_c k_eff, r_c = sqrt(R* delta), k_eff = k_s/2
    assert q[1] == pytest.approx(h_closed * 50.0, rel=1e-12)
    assert q[0] == -q[1]
    # two equal spheres relax as dT = dT0 exp(-2 H t / C): the kernel driven by the rates
    part = Particles(BE, radius, density=RHO_P)
    part["temperature"][...] = BE.xp.asarray(temp)
    c = part.host("mass")[0] * PROPS["c_s"]
    T = 1e-4 * c / h_closed
    steps = int(round(0.5 * c / h_closed / T))
    for _ in range(steps):
        tt = part.host("temperature")
        part["q_cond"][...] = BE.xp.asarray(conduction_rates(BE, [0, 1, 1], [1], [1], [0, 0, 1], [0], x,
                                                              radius, tt, k_s / 2))
        part.step(T, gas_on=0)
    tt = part.host("temperature")
    assert tt[0] - tt[1] == pytest.approx(50.0 * math.exp(-2 * h_closed * steps * T / c), rel=2e-4)
    assert tt.sum() == pytest.approx(650.0, rel=1e-14)  # energy conserved


def _spray_and_dry(be, x_w, masses, steps=4000, T=0.02):
    n = len(masses)
    part = Particles(be, np.full(n, 1e-3), density=RHO_P, x_w=x_w, rho_s=1200.0)
    part["t_gas"][...] = T_G
    part["u_gas"][:, 2] = U
    v0 = np.sum(part.host("radius") ** 3) * 4 / 3 * math.pi
    # what a spray model books: liquid and cumulative received grow, wetted fraction 0.3
    m = be.xp.asarray(np.asarray(masses, float))
    part["liquid"][...] += m
    part["spray"][:, 0] += m
    part["spray"][:, 2] = 0.3
    solids_in = 0.0
    for _ in range(steps):
        solids_in += part.step(T)[film.OUT_S_SPRAY]
    v1 = np.sum(part.host("radius") ** 3) * 4 / 3 * math.pi
    return v1 - v0, solids_in, part


def test_growth_adds_the_suspension_solids_volume():
    masses = np.array([1e-7, 2e-7, 5e-8, 3e-7])
    x_w = 0.8  # water part of the suspension (000 PBM slide)
    dv, solids_in, part = _spray_and_dry(BE, x_w, masses)
    m_tot = masses.sum()
    assert part.host("liquid").max() == 0.0 and part.host("film_solids").max() == 0.0  # dry
    assert solids_in == pytest.approx(m_tot * (1 - x_w), rel=1e-12)
    assert part.host("layer").sum() == pytest.approx(m_tot * (1 - x_w), rel=1e-12)
    assert dv == pytest.approx(m_tot * (1 - x_w) / 1200.0, rel=1e-9)
    m_p0 = 4 / 3 * math.pi * 1e-9 * RHO_P
    assert part.host("mass") == pytest.approx(m_p0 + masses * (1 - x_w), rel=1e-12)
    r = part.host("radius")
    assert part.host("inertia") == pytest.approx(0.4 * part.host("mass") * r * r, rel=1e-12)


def test_seed_reading_of_x_w_in_the_growth_law():
    """000's dR/dt = Mdot (1 - x_w)/(4 pi R^2 x_w rho_s), integrated over the evaporation of
    the water M x_w of a suspension M, adds the volume M (1 - x_w)/rho_s: x_w is the WATER
    part (000 PBM slide: M_e = M_susp (1 - x_w)).  Issue 14's 'M x_w / rho_s' (x_w as the
    solids fraction) is the other reading; it agrees with the seed only at x_w = 1/2."""
    M, x_w, rho_s, R0 = 1e-6, 0.7, 1200.0, 1e-3
    mdot = M * x_w / 10.0  # the water evaporates in 10 s at a constant rate
    sol = solve_ivp(lambda t, r: [film.growth_rate(mdot, x_w, r[0], rho_s)], (0, 10), [R0],
                    rtol=1e-12, atol=1e-18)
    dv = 4 / 3 * math.pi * (sol.y[0, -1] ** 3 - R0 ** 3)
    assert dv == pytest.approx(M * (1 - x_w) / rho_s, rel=1e-8)
    assert film.layered_radius(R0, M * (1 - x_w), rho_s) == pytest.approx(sol.y[0, -1], rel=1e-10)
    assert abs(dv - M * x_w / rho_s) > 0.5 * dv  # the reading differs


def test_particle_wall_conduction_through_the_hertz_contact_radius():
    """A sphere pressed on a wall with F_n: r_c = (3 F_n R / (4 E*))^(1/3) (Hertz) and
    q = 4 r_c k_eff (T_w - T_p) (002 eq (11)), k_eff = k_s k_w / (k_s + k_w)."""
    from granulab.thermal import conduction as cond

    xp = BE.xp
    R, F, e_star, k_s, k_w = 1e-3, 0.05, 2e7, 2.0, 15.0
    tally = np.zeros((1, 2, 4), dtype=np.float32)
    tally[0, 1, 2] = F  # normal force on wall 1 (dem.forces WT_FORCE); wall 0 not touched
    q, qw = xp.zeros(1), xp.zeros(1)
    k_eff = k_s * k_w / (k_s + k_w)
    cond.gather_heat_body(BE, 1, start=xp.zeros(2, dtype=np.int64), in_start=xp.zeros(2, dtype=np.int64),
                          in_k=xp.zeros(0, dtype=np.int32), q_pair=xp.zeros(0),
                          wall_tally=xp.asarray(tally), material=xp.zeros(1, dtype=np.int32),
                          radius=xp.asarray(np.array([R])), temperature=xp.asarray(np.array([300.0])),
                          e_star_wall=xp.asarray(np.full((1, 2), e_star)), k_eff_wall=k_eff,
                          t_wall=350.0, walls_on=1, q_cond=q, q_wall=qw)
    r_c = (3 * float(np.float32(F)) * R / (4 * e_star)) ** (1 / 3)
    assert float(qw[0]) == pytest.approx(4 * r_c * k_eff * 50.0, rel=1e-12)
    assert float(q[0]) == float(qw[0])
