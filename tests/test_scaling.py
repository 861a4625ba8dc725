"""Similarity scaling: 002 table 3.3 (Link) and 004 eqs (7)-(17), table 2 (Börner).

Where a printed table disagrees with its own equations the equations win: the test
asserts the equation value and records the size of the disagreement with the printed one.
"""
from __future__ import annotations

import math

import pytest

from granulab.scaling import ScalingError, borner_scaling, link_scaling

# ---- 002 table 3.3 -----------------------------------------------------------------
T33 = dict(d_p=1e-3, rho_p=1460.0, rho_g=1.18415, nu_g=1.85e-5, k=4.0)


@pytest.fixture(scope="module")
def link():
    return link_scaling(**T33, bed_mass=2.0, g=9.8)


def test_link_invariants_reproduce_table_3_3(link):
    # by hand, 002 eq (13) with gamma = 1.85e-5 m^2/s (kinematic, as the table's unit says):
    # Ar = 9.8 * 1e-9 * (1460 - 1.18415) / (1.85e-5^2 * 1.18415) = 35 275.76
    Ar = 9.8 * 1e-9 * (1460 - 1.18415) / (1.85e-5 ** 2 * 1.18415)
    Re_mf = math.sqrt(28.7 ** 2 + 0.0494 * Ar) - 28.7        # eq (14): 21.9588
    U_eq12 = Re_mf * 1.85e-5 / (1.18415 * 1e-3)              # eq (12) as printed: 0.34306
    inv_o = link.invariants(link.original)
    inv_s = link.invariants(link.scaled)
    for inv in (inv_o, inv_s):
        assert inv["Ar"] == pytest.approx(Ar, rel=1e-12)
        assert inv["Re_mf"] == pytest.approx(Re_mf, rel=1e-12)
        assert inv["U_mf_eq12"] == pytest.approx(U_eq12, rel=1e-12)
        # printed values, within 0.5 % (they agree to the printed digits)
        assert inv["Ar"] == pytest.approx(35275.76, rel=1e-7)
        assert inv["Re_mf"] == pytest.approx(21.96, rel=1e-4)
        assert inv["U_mf_eq12"] == pytest.approx(0.343, rel=5e-4)
    # DISCREPANCY: eq (12) U = Re gamma/(rho_g d) treats gamma as dynamic viscosity while
    # eq (13) treats it as kinematic.  The dimensionally consistent U_mf = Re_mf nu/d is
    # rho_g times larger: 0.4062 m/s instead of the printed 0.343 m/s.  It is invariant too.
    assert inv_o["U_mf"] == pytest.approx(0.343 * 1.18415, rel=5e-4)
    assert inv_o["U_mf"] == pytest.approx(0.40624, rel=1e-4)
    assert inv_s["U_mf"] == pytest.approx(inv_o["U_mf"], rel=1e-12)


def test_link_scaled_parameters_reproduce_table_3_3(link):
    o, s = link.original, link.scaled
    assert o.N_p == pytest.approx(2616246, rel=5e-7)           # 2 kg / (1460 pi/6 1e-9)
    assert s.d_p == pytest.approx(0.004, rel=1e-12)
    # rho_p2 = (1460 - 1.18415)/4 + 1.18415 = 365.888 (printed 366)
    assert s.rho_p == pytest.approx((1460 - 1.18415) / 4 + 1.18415, rel=1e-12)
    assert s.rho_p == pytest.approx(366.0, rel=5e-3)
    assert s.nu_g == pytest.approx(7.40e-5, rel=1e-12)
    assert s.rho_g == o.rho_g
    # N_2 = N_1/k^3 = 40 878.8 keeps the solids volume (bed height); the printed 40 780 and
    # 0.5 kg follow from m_2 = m_1/k = 0.5 kg and N_2 = m_2/m_p2 (rho_g neglected in
    # rho_p2 ~ rho_p/k).  DISCREPANCY: +0.24 % in N and in bed mass, inside 0.5 %.
    assert s.N_p == pytest.approx(o.N_p / 64, rel=1e-12)
    assert s.N_p == pytest.approx(40780, rel=5e-3)
    assert s.N_p / 40780 - 1 == pytest.approx(0.00242, abs=5e-5)
    assert 0.5 / s.particle_mass == pytest.approx(40780, rel=2e-5)
    assert s.bed_mass == pytest.approx(0.5, rel=5e-3)
    assert s.solids_volume == pytest.approx(o.solids_volume, rel=1e-12)


def test_link_table_rows(link):
    rows = link.table()
    assert all(len(r) == 4 and isinstance(r[0], str) and isinstance(r[3], str) for r in rows)
    names = [r[0] for r in rows]
    assert len(set(names)) == len(names)
    by_name = {r[0]: r for r in rows}
    assert by_name["particle diameter d_p"][1:3] == (0.001, 0.004)
    assert by_name["Archimedes number Ar"][1] == pytest.approx(by_name["Archimedes number Ar"][2], rel=1e-12)


def test_link_input_validation():
    with pytest.raises(ScalingError, match="exactly one of bed_mass"):
        link_scaling(**T33)
    with pytest.raises(ScalingError, match="exactly one of bed_mass"):
        link_scaling(**T33, bed_mass=2.0, N_p=10)
    with pytest.raises(ScalingError, match="k = -4"):
        link_scaling(**{**T33, "k": -4}, bed_mass=2.0)
    with pytest.raises(ScalingError, match="must exceed the gas density"):
        link_scaling(**{**T33, "rho_p": 1.0}, bed_mass=2.0)
    with pytest.raises(ScalingError, match="nu_g must be a number"):
        link_scaling(**{**T33, "nu_g": "air"}, bed_mass=2.0)


# ---- 004 eqs (7)-(17), table 2 -------------------------------------------------------
# 004 prints no gas density; rho_g = 1.2 kg/m^3 (air) is assumed (it moves rho_p2 by < 0.5).
RHO_G = 1.2
SPRAY = 0.236e-3 / 3600 * 1000.0       # 0.236 l/h of water -> kg/s
T2 = dict(N_p=2.084e6, d_p=1.8e-3, rho_p=1040.0, rho_g=RHO_G, nu_g=1.79e-5, N_p_scaled=1e5)


@pytest.fixture(scope="module")
def borner():
    return borner_scaling(**T2, u=2 * 0.56, d_droplet=3.75e-5, rho_droplet=1000.0,
                          spray_mass_flow=SPRAY)


def test_borner_implements_equations_exactly(borner):
    o, s = borner.original, borner.scaled
    # eq (10)
    assert borner.k_s == pytest.approx(1e5 / 2.084e6, rel=1e-14)
    # eq (12) and eq (11): the same bed mass, d_p2 = (6 m / (pi rho_p2 N_p2))^(1/3)
    m_bed = 2.084e6 * 1040.0 * math.pi / 6 * 1.8e-3 ** 3
    assert o.bed_mass == pytest.approx(m_bed, rel=1e-14)
    assert s.d_p == pytest.approx((6 * m_bed / (math.pi * s.rho_p * 1e5)) ** (1 / 3), rel=1e-12)
    # eq (14), eq (13) and its simplification eq (15)
    assert s.nu_g == pytest.approx(s.d_p / 1.8e-3 * 1.79e-5, rel=1e-14)
    eq13 = 1.8e-3 ** 3 / s.d_p ** 3 * s.nu_g ** 2 / 1.79e-5 ** 2 * (1040 - RHO_G) + RHO_G
    assert s.rho_p == pytest.approx(eq13, rel=1e-12)
    assert s.rho_p == pytest.approx(1.8e-3 / s.d_p * (1040 - RHO_G) + RHO_G, rel=1e-14)
    # eqs (16)-(17) with the original droplet Archimedes number
    d1, d2 = borner.droplets_original, borner.droplets_scaled
    assert d2.d_d == pytest.approx(3.75e-5 * s.nu_g / 1.79e-5, rel=1e-14)
    Ar_d = 9.81 * 3.75e-5 ** 3 * (1000 - RHO_G) / (1.79e-5 ** 2 * RHO_G)
    assert d2.rho_d == pytest.approx(Ar_d * s.nu_g ** 2 * RHO_G / (d2.d_d ** 3 * 9.81) + RHO_G, rel=1e-12)
    # the values: d_p2 = 8.200 mm, rho_p2 = 229.2, nu_g2 = 8.155e-5, d_d2 = 171 um, rho_d2 = 220.4
    assert (s.d_p, s.rho_p, s.nu_g) == pytest.approx((8.2003e-3, 229.22, 8.1548e-5), rel=1e-4)
    assert (d2.d_d, d2.rho_d) == pytest.approx((1.7084e-4, 220.44), rel=1e-4)
    # original droplet rate from the spray rate: 2.374e6 1/s (printed 2.37e6)
    assert d1.rate == pytest.approx(2.37e6, rel=2e-3)


def test_borner_invariants(borner):
    io, is_ = borner.invariants("original"), borner.invariants("scaled")
    assert set(io) == {"bed_mass", "Ar", "Re", "St", "Ar_d"}
    for key in io:                        # mass, Ar, Re kept; St (eq (9), Di Felice) follows
        assert is_[key] == pytest.approx(io[key], rel=1e-10), key
    assert io["Re"] == pytest.approx(1.8e-3 * 1.12 / 1.79e-5, rel=1e-14)
    # St also at a bed gas fraction
    b = borner_scaling(**T2, u=1.12, eps_g=0.55)
    assert b.invariants("scaled")["St"] == pytest.approx(b.invariants("original")["St"], rel=1e-10)
    with pytest.raises(ScalingError, match="which"):
        borner.invariants("both")


def test_borner_table_2_disagrees_with_its_equations(borner):
    s, d2 = borner.scaled, borner.droplets_scaled
    # printed k_s = 0.048 agrees (100 000 / 2 084 000 = 0.04798)
    assert borner.k_s == pytest.approx(0.048, rel=5e-4)
    # DISCREPANCIES (printed / equation value):
    assert 0.00648 / s.d_p == pytest.approx(0.790, abs=1e-3)     # d_p2: 6.48 mm vs 8.20 mm
    assert 289.0 / s.rho_p == pytest.approx(1.261, abs=1e-3)     # rho_p2: 289 vs 229.2
    assert 4.92e-5 / s.nu_g == pytest.approx(0.603, abs=1e-3)    # nu_g2: 4.92e-5 vs 8.15e-5
    assert 1e-4 / d2.d_d == pytest.approx(0.585, abs=1e-3)       # d_d2: 100 um vs 171 um
    assert 364.0 / d2.rho_d == pytest.approx(1.651, abs=1e-3)    # rho_l2: 364 vs 220.4
    # the droplet rate keeping the liquid mass flow: 1.14e5 1/s; 004 "considered" 1e6
    assert d2.rate == pytest.approx(1.1391e5, rel=1e-4)
    # What the printed table is consistent with instead:
    # * its nu ratio 4.92/1.79 = 2.749 is k_s^(-1/3) = 2.752 (equal solids volume, not eq (14))
    assert (4.92 / 1.79) == pytest.approx(borner.k_s ** (-1 / 3), rel=2e-3)
    # * its rho_p2 = 289 is eq (15) applied to its own d_p2 = 6.48 mm (289.8)
    assert 1.8 / 6.48 * (1040 - RHO_G) + RHO_G == pytest.approx(289.0, rel=3e-3)
    # * its droplets follow eqs (16)-(17) from its nu ratio: 103 um, 364.6 kg/m^3
    r = 4.92 / 1.79
    assert 3.75e-5 * r == pytest.approx(1e-4, rel=0.031)
    assert (1000 - RHO_G) / r + RHO_G == pytest.approx(364.0, rel=2e-3)
    # * but its particles break eq (11) and the invariants: bed mass 4.12 kg vs 6.62 kg
    #   (62 %), Re +31 %, Ar +71 %
    m2 = 1e5 * 289 * math.pi / 6 * 0.00648 ** 3
    assert m2 / borner.original.bed_mass == pytest.approx(0.622, abs=1e-3)
    assert (6.48e-3 / 4.92e-5) / (1.8e-3 / 1.79e-5) == pytest.approx(1.310, abs=1e-3)
    Ar2 = 9.81 * 6.48e-3 ** 3 * (289 - RHO_G) / (4.92e-5 ** 2 * RHO_G)
    assert Ar2 / borner.invariants()["Ar"] == pytest.approx(1.711, abs=1e-3)


def test_borner_table_rows_and_k(borner):
    rows = borner.table()
    assert all(len(r) == 4 for r in rows)
    by = {r[0]: r for r in rows}
    assert by["diameter ratio d_p2/d_p"][2] == pytest.approx(borner.k, rel=1e-14)
    assert by["liquid mass flow"][1] == by["liquid mass flow"][2] == pytest.approx(SPRAY)
    assert "Stokes number St = F_d/(nu_g rho_g d_p u)" in by
    plain = borner_scaling(**T2)                      # no u, no droplets: fewer rows
    names = [r[0] for r in plain.table()]
    assert "droplet diameter d_d" not in names and not any(n.startswith("Reynolds") for n in names)


def test_borner_input_validation():
    with pytest.raises(ScalingError, match="N_p_scaled = 0"):
        borner_scaling(**{**T2, "N_p_scaled": 0})
    with pytest.raises(ScalingError, match="both d_droplet"):
        borner_scaling(**T2, d_droplet=3e-5)
    with pytest.raises(ScalingError, match="spray_mass_flow needs"):
        borner_scaling(**T2, spray_mass_flow=1e-5)
    with pytest.raises(ScalingError, match="eps_g"):
        borner_scaling(**T2, eps_g=1.5)
    with pytest.raises(ScalingError, match="rho_droplet"):
        borner_scaling(**T2, d_droplet=3e-5, rho_droplet=0.5)
