"""Seed 004's top-spray as the paper ran it (issue 16 Build item 4): the two shipped cases
``top_spray/borner_top_spray_{2umf,3umf}`` against :func:`granulab.scaling.borner_scaling`,
the seed's inconsistencies (bed height, viscosity, table 5's Diff. column) and the table
builder of ``validation/seed004_top_spray.py`` on synthetic passes.
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from granulab.cli import CASES_DIR
from granulab.config import load_case
from granulab.coupling.drag.fluidization import archimedes_number, wen_yu_umf
from granulab.scaling import borner_scaling, fixed_bed_height
from granulab.spray.process import zone_from_spec

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("seed004_top_spray", ROOT / "validation/seed004_top_spray.py")
seed004 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(seed004)

# 004 §2.1, §2.3.1, table 2: the original bed; rho_g = 1.2 kg/m^3 assumed (004 prints none);
# 1.79e-5 is air's dynamic viscosity (see test_the_printed_viscosity_is_dynamic)
N1, D1, RHO1, RHO_G, MU1, N2 = 2.084e6, 1.8e-3, 1040.0, 1.2, 1.79e-5, 1e5
U_MF = 0.56
AREA, VESSEL_H, NOZZLE_H, FIXED_BED_H = math.pi * 0.15 ** 2, 0.5, 0.32, 0.15
D_D1, RHO_D1 = 3.75e-5, 1000.0
CASE_U = {"2umf": 2 * U_MF, "3umf": 3 * U_MF}
# 004 §3: l_max = 0.122 m (table 4) is 75 % (2 u_mf) / 87 % (3 u_mf) of the spray-zone length
ZONE_FRACTION = {"2umf": 0.75, "3umf": 0.87}


def _scaling(vel: str, conserve: str = "solids_volume"):
    return borner_scaling(N1, D1, RHO1, RHO_G, MU1 / RHO_G, N2, u=CASE_U[vel], d_droplet=D_D1,
                          rho_droplet=RHO_D1, conserve=conserve)


@pytest.fixture(scope="module", params=["2umf", "3umf"])
def case(request):
    return request.param, load_case(CASES_DIR / f"top_spray/borner_top_spray_{request.param}.toml")


def test_case_values_are_borner_scalings(case):
    vel, c = case
    b = _scaling(vel)
    s, d = b.scaled, b.droplets_scaled
    (blk,) = c.particles
    mat = {m.name: m for m in c.materials}[blk.material]
    assert blk.count == 100_000 == s.N_p
    assert blk.size.diameter == pytest.approx(s.d_p, rel=1e-6)
    assert mat.density == pytest.approx(s.rho_p, rel=1e-6)
    assert c.gas.density == RHO_G
    assert c.gas.viscosity == pytest.approx(s.mu_g, rel=1e-6)               # eq (14)
    assert c.spray.model == "droplets"
    assert c.spray.droplets.diameter == pytest.approx(d.d_d, rel=1e-6)      # eq (16)
    assert c.spray.droplets.density == pytest.approx(d.rho_d, rel=1e-6)     # eq (17)
    assert c.spray.liquid_density == pytest.approx(d.rho_d, rel=1e-6)
    assert c.spray.droplets.rate == 1e6                                     # 004 §2.3.1 "considered"
    # operating point: u = 2 / 3 u_mf, nozzle 320 mm, 2 mm outlet, 3.6 kg/h (004 §2.1, §3)
    p = c.apparatus.params
    assert p["velocity"] == pytest.approx(CASE_U[vel], rel=1e-12)
    assert (p["nozzle_height"], p["nozzle_diameter"]) == (0.32, 0.002)
    assert p["nozzle_mass_flow"] == pytest.approx(3.6 / 3600, rel=1e-12)
    (noz,) = c.spray.nozzles
    assert noz.position == [0.0, 0.0, 0.32] and noz.direction == [0.0, 0.0, -1.0]
    # table 1 where the model allows: e_n, mu, mu_r, nu; CFD step 2e-4 s = 16 DEM steps
    for it in c.interactions:
        assert (it.restitution, it.friction, it.rolling_friction) == (0.735, 0.3, 0.01)
    assert mat.poisson_ratio == 0.25
    assert c.gas.numerics.time_scheme == "semi_implicit"
    assert c.coupling.substeps * c.run.dt == pytest.approx(2e-4, rel=1e-12)
    assert c.gas.numerics.dt_max == 2e-4
    assert c.spray.deposit_every == c.coupling.substeps           # droplets once per gas step
    # gas cells >= (10 pi / 6)^(1/3) d_p = 1.74 d_p (003: a cell holds >= 10 particle volumes)
    h = (np.asarray(c.domain.hi) - np.asarray(c.domain.lo)) / np.asarray(c.gas.cells)
    assert h.min() >= (10 * math.pi / 6) ** (1 / 3) * s.d_p
    assert h.min() / s.d_p == pytest.approx(1.771, abs=1e-3)


def test_case_keeps_ar_and_re_of_the_original(case):
    vel, c = case
    (blk,) = c.particles
    d2, rho2 = blk.size.diameter, {m.name: m for m in c.materials}[blk.material].density
    mu2, u = c.gas.viscosity, c.apparatus.params["velocity"]
    # 004 eq (7) Ar = g d^3 (rho_p - rho_g) rho_g / mu^2, eq (8) Re = d u rho_g / mu
    assert archimedes_number(d2, rho2, RHO_G, mu2) == pytest.approx(archimedes_number(D1, RHO1, RHO_G, MU1), rel=1e-6)
    assert d2 * u * RHO_G / mu2 == pytest.approx(D1 * u * RHO_G / MU1, rel=1e-6)
    Re = {"2umf": 135.151, "3umf": 202.726}[vel]
    assert d2 * u * RHO_G / mu2 == pytest.approx(Re, rel=1e-5)
    assert archimedes_number(D1, RHO1, RHO_G, MU1) == pytest.approx(2.22584e5, rel=1e-5)
    # U_mf (Wen & Yu) is then kept too: the same u / u_mf in the scaled bed
    assert wen_yu_umf(d2, rho2, RHO_G, mu2) == pytest.approx(wen_yu_umf(D1, RHO1, RHO_G, MU1), rel=1e-6)
    # the bed mass is NOT kept (eq (11) replaced, see the next test): m_1 / (d_p2 / d_p1)
    m1 = N1 * RHO1 * math.pi / 6 * D1 ** 3
    m2 = blk.count * rho2 * math.pi / 6 * d2 ** 3
    assert m1 == pytest.approx(6.6183, rel=1e-4)
    assert m2 == pytest.approx(m1 * D1 / d2 * (1 - RHO_G / RHO1) + RHO_G * m1 / RHO1, rel=1e-6)
    assert m2 == pytest.approx(2.4099, rel=1e-4)


def test_seed_inconsistency_the_mass_kept_bed_does_not_fit_the_vessel():
    phi = (N1 * math.pi / 6 * D1 ** 3) / (AREA * FIXED_BED_H)   # original packing, 150 mm bed
    assert phi == pytest.approx(0.6002, abs=1e-4)
    mass = _scaling("2umf", conserve="mass")
    vol = _scaling("2umf")
    # eqs (11)-(15): bed mass, Ar, Re kept -> 8.20 mm, 229 kg/m^3 (tests/test_scaling.py)
    assert mass.scaled.bed_mass == pytest.approx(mass.original.bed_mass, rel=1e-12)
    assert (mass.scaled.d_p, mass.scaled.rho_p) == pytest.approx((8.2003e-3, 229.22), rel=1e-4)
    h_mass = fixed_bed_height(mass.scaled.solids_volume, AREA, phi)
    # DISCREPANCY: 0.681 m of fixed bed in a 0.5 m vessel with the nozzle at 0.32 m
    assert h_mass == pytest.approx(0.6806, rel=1e-3)
    assert h_mass > VESSEL_H > NOZZLE_H
    # the printed table 2 values (6.48 mm, 289 kg/m^3): 0.336 m, above the nozzle tip,
    # and neither mass (4.12 of 6.62 kg), nor Ar, nor Re kept with the printed 4.92e-5
    v_printed = N2 * math.pi / 6 * 0.00648 ** 3
    h_printed = fixed_bed_height(v_printed, AREA, phi)
    assert h_printed == pytest.approx(0.3358, rel=1e-3) and h_printed > NOZZLE_H
    assert v_printed * 289.0 == pytest.approx(4.117, rel=1e-3)
    mu_p = 4.92e-5
    ar_ratio = archimedes_number(0.00648, 289.0, RHO_G, mu_p) / archimedes_number(D1, RHO1, RHO_G, MU1)
    assert ar_ratio == pytest.approx(1.711, abs=2e-3)
    assert (0.00648 / mu_p) / (D1 / MU1) == pytest.approx(1.310, abs=2e-3)
    # the reading the cases use: solids volume kept, the fixed bed stays 150 mm
    assert fixed_bed_height(vol.scaled.solids_volume, AREA, phi) == pytest.approx(FIXED_BED_H, rel=1e-12)
    # the fewest particles eqs (11)-(15) allow with the fixed bed just at the nozzle tip
    # (no gap at all): rho_p2 = m / (A phi h_n) -> d_p2 by eq (15), N_p2 by eq (11)
    rho_tip = mass.original.bed_mass / (AREA * phi * NOZZLE_H)
    d_tip = D1 * (RHO1 - RHO_G) / (rho_tip - RHO_G)
    n_tip = mass.original.bed_mass / (rho_tip * math.pi / 6 * d_tip ** 3)
    assert n_tip == pytest.approx(4.58e5, rel=1e-2)
    assert fixed_bed_height(borner_scaling(N1, D1, RHO1, RHO_G, MU1 / RHO_G, n_tip).scaled.solids_volume,
                            AREA, phi) == pytest.approx(NOZZLE_H, rel=1e-9)


def test_the_printed_viscosity_is_dynamic_and_table_2_follows_the_volume_ratio():
    # 004 table 2 prints nu_g = 1.79e-5 m^2/s; u_mf = 0.56 m/s (004 §2.1) follows only with
    # 1.79e-5 Pa s (air): Wen & Yu 0.558 m/s (-0.3 %) vs 0.523 m/s (-6.7 %) as kinematic
    assert wen_yu_umf(D1, RHO1, RHO_G, MU1) == pytest.approx(U_MF, rel=5e-3)
    assert wen_yu_umf(D1, RHO1, RHO_G, MU1 * RHO_G) == pytest.approx(0.5228, rel=1e-3)
    # the printed scaled viscosity and droplets follow the diameter ratio k = (N1/N2)^(1/3)
    # = 2.752 of equal solids volume, not eq (11)'s 4.556: nu_g2 4.92e-5 vs 4.926e-5,
    # d_d2 1.0e-4 vs 1.032e-4 (printed to one digit), rho_l2 364 vs 364.1
    b = _scaling("2umf")
    assert b.k == pytest.approx((N1 / N2) ** (1 / 3), rel=1e-12)
    assert b.scaled.mu_g == pytest.approx(4.92e-5, rel=2e-3)
    assert b.droplets_scaled.d_d == pytest.approx(1e-4, rel=0.035)
    assert b.droplets_scaled.rho_d == pytest.approx(364.0, rel=1e-3)
    # and the droplet rate: 1e6 /s of these droplets carries 3.2x the stated 0.236 l/h
    m_d = b.droplets_scaled.rho_d * math.pi / 6 * b.droplets_scaled.d_d ** 3
    assert 1e6 * m_d / (0.236e-3 / 3600 * 1000) == pytest.approx(3.196, abs=2e-3)


def test_zone_polygon_has_the_fig8_lengths(case):
    vel, c = case
    L = 0.122 / ZONE_FRACTION[vel]
    z = c.spray.zone
    assert z.type == "polygon" and z.section == "revolved"
    assert z.origin == [0.0, 0.0, 0.32] and z.direction == [0.0, 0.0, -1.0]
    (a0, s0), (ri, si), (a2, s2) = z.points
    assert (a0, s0, a2) == (0.0, 0.0, 0.0)
    assert s2 == pytest.approx(L, rel=1e-5)                     # 162.7 / 140.2 mm
    assert si == pytest.approx(L / 2, rel=1e-5)                 # inflection point (assumed at L/2)
    assert ri == pytest.approx(L / 2 * math.tan(math.radians(15.0)), rel=1e-5)  # 15 deg (assumed)
    zone = zone_from_spec(z, c)
    assert zone.length() == pytest.approx(L, rel=1e-5)
    # two cones of radius r_i: V = pi r_i^2 L / 3 (Pappus on the triangle)
    assert zone.volume() == pytest.approx(math.pi * ri ** 2 * s2 / 3, rel=1e-12)
    # the apparatus "spray_zone" region and compartments end where the polygon ends
    assert c.apparatus.params["spray_length"] == pytest.approx(L, rel=1e-5)
    inside = zone.contains(np.array([[0, 0, 0.32 - L / 2], [0, 0, 0.32 - 1.01 * L], [0.99 * ri, 0, 0.32 - L / 2],
                                     [1.01 * ri, 0, 0.32 - L / 2]]))
    assert inside.tolist() == [True, False, True, False]


def test_paper_tables_agree_with_each_other_except_one_diff():
    # table 4: tau_re = N_p / N_alpha and alpha = tau_alpha N_alpha / N_p (Little's law)
    for vel, tau_re, alpha in (("2umf", 58.5, 8.9e-4), ("3umf", 51.1, 8e-4)):
        p = seed004.PAPER_TABLE4[vel]
        assert N2 / p["pass_rate"] == pytest.approx(tau_re, abs=0.1)
        assert p["tau_alpha_mean"] * p["pass_rate"] / N2 == pytest.approx(alpha, rel=0.02)
    # table 5's "Diff." is |sim - exp| / sim: 21.4 %, 14.6 %, 20.1 % reproduce ...
    rows = {(r["velocity"], r["param"]): r for r in seed004.table5(
        {v: dict(seed004.PAPER_TABLE4[v]) for v in ("2umf", "3umf")})}
    for key in (("2umf", "tau_alpha_mean"), ("2umf", "alpha"), ("3umf", "tau_alpha_mean")):
        assert rows[key]["diff_004_convention"] == pytest.approx(rows[key]["paper_diff"], abs=1.5e-3)
    # ... DISCREPANCY: 3 u_mf alpha, |8e-4 - 9.69e-4| / 8e-4 = 21.1 % is printed 22.1 %
    r = rows[("3umf", "alpha")]
    assert r["diff_004_convention"] == pytest.approx(0.21125, abs=1e-5)
    assert r["paper_diff"] - r["diff_004_convention"] == pytest.approx(0.00975, abs=1e-5)
    assert r["diff_to_exp"] == pytest.approx((8e-4 - 9.69e-4) / 9.69e-4, rel=1e-12)


def _synthetic_run(n_particles=100, t_end=10.0):
    """Particle k passes through the zone at t_in = 1 + k * 0.05 s, for tau_k = 0.01 (k+1) s,
    crossing 0.02 (k mod 3 + 1) m; plus one pass before t = 0.5 s and one after 9.9 s (outside
    the window [0.5, 9.5] s).  Stats rows every 0.1 s: 100 particles, mean speed 0.5 m/s,
    2 in the zone at 1.5 m/s (max 3 m/s), zone solid fraction 0.01."""
    k = np.arange(20)
    t_in = np.concatenate([[0.1], 1.0 + 0.05 * k, [9.9]])
    tau = np.concatenate([[0.2], 0.01 * (k + 1), [0.05]])
    length = np.concatenate([[0.1], 0.02 * (k % 3 + 1), [0.1]])
    x_in = np.zeros((t_in.size, 3))
    x_out = x_in + length[:, None] * np.array([0.0, 0.0, -1.0])
    passes = {"pid": np.concatenate([[50], k, [51]]), "t_in": t_in, "t_out": t_in + tau,
              "x_in": x_in, "x_out": x_out}
    t = np.arange(0.0, t_end + 1e-9, 0.1)
    one = np.ones_like(t)
    series = {"time": t, "particles": n_particles * one, "mean_speed": 0.5 * one,
              "spray_zone_particles": 2.0 * one, "spray_zone_mean_speed": 1.5 * one,
              "spray_zone_max_speed": 3.0 * one, "spray_zone_solid_fraction": 0.01 * one}
    series["spray_zone_max_speed"][-1] = 99.0  # after the window: must not count
    return passes, series


def test_table_builder_on_synthetic_passes():
    from granulab.analysis.run_analysis import spray_zone_statistics

    passes, series = _synthetic_run()
    stats = spray_zone_statistics(passes, series, 0.5, 9.5, 100)
    m = seed004.measured_row(stats)
    tau = 0.01 * (np.arange(20) + 1)
    assert m["n_passes"] == 20                                   # the two outside the window dropped
    assert m["duration"] == pytest.approx(9.0, rel=1e-12)
    assert m["tau_alpha_mean"] == pytest.approx(tau.mean(), rel=1e-12)       # 0.105 s
    assert m["tau_alpha_max"] == pytest.approx(0.2, rel=1e-12)
    assert m["pass_rate"] == pytest.approx(20 / 9.0, rel=1e-12)
    assert m["recirculation_time"] == pytest.approx(100 / (20 / 9.0), rel=1e-12)  # 45 s
    assert m["drying_time"] == pytest.approx(45.0 - 0.105, rel=1e-12)
    assert m["alpha"] == pytest.approx(0.105 * (20 / 9.0) / 100, rel=1e-12)
    assert m["alpha_count"] == pytest.approx(0.02, rel=1e-12)
    assert m["eps_p_zone"] == pytest.approx(0.01, rel=1e-12)
    lengths = 0.02 * (np.arange(20) % 3 + 1)
    assert m["l_alpha_mean"] == pytest.approx(lengths.mean(), rel=1e-12)
    assert m["l_alpha_max"] == pytest.approx(0.06, rel=1e-12)
    assert m["velocity_mean"] == pytest.approx(1.5, rel=1e-12)
    assert m["velocity_max"] == pytest.approx(3.0, rel=1e-12)     # the 99 m/s row lies outside
    # v_(1-alpha) = (100 x 0.5 - 2 x 1.5) / 98
    assert m["velocity_outside_mean"] == pytest.approx(47.0 / 98.0, rel=1e-12)
    assert m["weibull_a"] > 0 and m["weibull_b"] > 0
    rows = {(r["velocity"], r["param"]): r for r in seed004.table5({"2umf": m})}
    assert set(rows) == {("2umf", "tau_alpha_mean"), ("2umf", "alpha")}
    r = rows[("2umf", "tau_alpha_mean")]
    assert r["diff_to_exp"] == pytest.approx((0.105 - 0.0412) / 0.0412, rel=1e-12)
    assert r["diff_004_convention"] == pytest.approx((0.105 - 0.0412) / 0.105, rel=1e-12)
    assert r["diff_to_paper_sim"] == pytest.approx((0.105 - 0.0524) / 0.0524, rel=1e-12)
    t4 = {r["key"]: r for r in seed004.table4({"2umf": m})}
    assert t4["drying_time"]["2umf"]["paper"] == pytest.approx(58.5 - 0.0524, rel=1e-12)
    assert t4["velocity_outside_mean"]["2umf"]["diff"] == pytest.approx((47 / 98 - 0.426) / 0.426, rel=1e-12)
    # batch means over 10 blocks of 0.9 s: the passes enter at 1.0 ... 1.95 s, so blocks 0
    # (k = 0..8: t_in = 1.4 s, on the border, gives (1.4 - 0.5) / 0.9 = 0.99999... in
    # floating point; mean 0.05 s) and 1 (k = 9..19, mean 0.15 s) hold them: s.e. of tau =
    # std([0.05, 0.15], ddof=1) / sqrt(2) = 0.05 s; alpha per block = sum tau / (100 x 0.9 s)
    assert m["batches"] == 2 and m["batch_length"] == pytest.approx(0.9, rel=1e-12)
    assert m["tau_alpha_se"] == pytest.approx(0.05, rel=1e-12)
    a_b = np.array([0.45, 1.65] + [0.0] * 8) / 90.0
    assert m["alpha_se"] == pytest.approx(a_b.std(ddof=1) / np.sqrt(10), rel=1e-12)
    assert r["diff_to_exp_se"] == pytest.approx(0.05 / 0.0412, rel=1e-12)
    md = seed004.markdown({"2umf": m}, {"t_from": 0.5, "t_to": 9.5})
    assert "| 2umf | tau_alpha_mean | 0.105 ± 0.05 | 0.0524 | 0.0412 | +154.9 % ± 121.4 % |" in md
    assert md.count("\n|") >= 2 + 4 + 13


def test_bad_scaling_input_names_the_value_and_what_is_allowed():
    from granulab.scaling import ScalingError

    with pytest.raises(ScalingError, match=r"conserve = 'volume'; allowed: mass, solids_volume"):
        borner_scaling(N1, D1, RHO1, RHO_G, MU1 / RHO_G, N2, conserve="volume")
    with pytest.raises(ScalingError, match=r"packing = 1.2; allowed: 0 < packing < 1"):
        fixed_bed_height(0.01, AREA, 1.2)
    with pytest.raises(ScalingError, match=r"area = -1"):
        fixed_bed_height(0.01, -1.0, 0.6)
