"""Size distributions (granulab.dem.distributions) and insertion (granulab.dem.insertion).

Statistical tolerances: sample means of n = 10^5 draws are compared with the closed
form within 4 standard errors (SE from the analytic moments: a fixed seed makes the test
deterministic; 4 SE would fail by chance with probability 6e-5).  Empirical CDFs are
compared with the analytic CDF by the Kolmogorov-Smirnov statistic against its 0.1 %
critical value 1.95/sqrt(n).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.spatial.distance import pdist

from granulab.dem.distributions import (
    DISTRIBUTIONS, DistributionError, LogNormal, Mono, Table, TruncatedNormal, make_distribution,
)
from granulab.dem.insertion import (
    SPHERE_CHECK_OFFSETS, InsertionError, OutletRemoval, PourInserter, lattice_fill,
    random_pack, region_volume, sphere_inside,
)

N_SAMPLES = 100_000
KS_CRIT = 1.95 / math.sqrt(N_SAMPLES)  # KS critical value, alpha = 0.001


class Box:
    """Axis-aligned box [lo, hi] (test double for granulab.geometry.regions)."""

    def __init__(self, lo, hi):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)

    def contains(self, p):
        return np.all((p >= self.lo) & (p <= self.hi), axis=1)

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def volume(self):
        return float(np.prod(self.hi - self.lo))


class Cylinder:
    """Vertical cylinder of radius R, 0 <= z <= H; no volume() (exercises the MC estimate)."""

    def __init__(self, R, H):
        self.R, self.H = R, H

    def contains(self, p):
        return (p[:, 0] ** 2 + p[:, 1] ** 2 <= self.R ** 2) & (p[:, 2] >= 0.0) & (p[:, 2] <= self.H)

    def bounds(self):
        return np.array([-self.R, -self.R, 0.0]), np.array([self.R, self.R, self.H])


def moments_from(dist, kmax):
    return [dist.moment(k) for k in range(kmax + 1)]


def check_sample_moments(dist, samples):
    """Sample mean, std and d32 within 4 SE of the analytic values (SE from moments)."""
    m = moments_from(dist, 6)
    n = samples.size
    mean, var = m[1], m[2] - m[1] ** 2
    se_mean = math.sqrt(var / n)
    assert abs(samples.mean() - dist.mean()) < 4 * se_mean
    # var of the sample variance ~ (mu4 - var^2)/n; std SE by the delta method
    mu4 = m[4] - 4 * m[3] * mean + 6 * m[2] * mean ** 2 - 3 * mean ** 4
    se_std = math.sqrt(max(mu4 - var ** 2, 0.0) / n) / (2 * math.sqrt(var)) if var > 0 else 0.0
    assert abs(samples.std() - dist.std()) <= 4 * se_std + 1e-15
    # d32 = A/B, A = E[d^3], B = E[d^2]: delta-method SE of the ratio of sample means
    A, B = m[3], m[2]
    var_ratio = ((m[6] - A * A) / B ** 2 - 2 * A * (m[5] - A * B) / B ** 3
                 + A * A * (m[4] - B * B) / B ** 4) / n
    d32_hat = np.mean(samples ** 3) / np.mean(samples ** 2)
    assert abs(d32_hat - dist.d32()) <= 4 * math.sqrt(max(var_ratio, 0.0)) + 1e-15


# ----------------------------------------------------------------------------- distributions

def test_mono():
    dist = make_distribution({"kind": "mono", "d": 2e-3})
    s = dist.sample(10, np.random.default_rng(0))
    assert s.shape == (10,) and np.all(s == 2e-3)
    assert dist.mean() == 2e-3 and dist.d32() == 2e-3 and dist.std() == 0.0


def test_truncated_normal_moments_and_samples():
    dist = make_distribution({"kind": "normal", "mean": 1.0e-3, "std": 0.3e-3,
                              "d_min": 0.5e-3, "d_max": 2.0e-3})
    # independent closed form: scipy's truncnorm moments
    ref = stats.truncnorm((0.5 - 1.0) / 0.3, (2.0 - 1.0) / 0.3, loc=1.0e-3, scale=0.3e-3)
    for k in range(1, 7):
        assert dist.moment(k) == pytest.approx(ref.moment(k), rel=1e-12)
    s = dist.sample(N_SAMPLES, np.random.default_rng(1))
    assert s.min() >= 0.5e-3 and s.max() <= 2.0e-3
    check_sample_moments(dist, s)
    assert stats.kstest(s, dist.cdf).statistic < KS_CRIT


def test_truncated_normal_upper_tail_window():
    # window far in the upper tail (alpha = 3): sampled by reflection, still exact
    dist = TruncatedNormal(1.0e-3, 0.1e-3, d_min=1.3e-3, d_max=1.6e-3)
    ref = stats.truncnorm(3.0, 6.0, loc=1.0e-3, scale=0.1e-3)
    assert dist.mean() == pytest.approx(ref.mean(), rel=1e-12)
    s = dist.sample(N_SAMPLES, 2)
    check_sample_moments(dist, s)


def test_lognormal_untruncated_hatch_choate():
    d50, sg = 1.0e-3, 1.4
    s2 = math.log(sg) ** 2
    dist = make_distribution({"kind": "lognormal", "median": d50, "sigma_geometric": sg})
    # Hatch-Choate: d10 = d50 exp(s^2/2), d32 = d50 exp(5 s^2 / 2)
    assert dist.mean() == pytest.approx(d50 * math.exp(0.5 * s2), rel=1e-12)
    assert dist.d32() == pytest.approx(d50 * math.exp(2.5 * s2), rel=1e-12)
    assert dist.std() == pytest.approx(dist.mean() * math.sqrt(math.exp(s2) - 1.0), rel=1e-10)
    by_mean = LogNormal(sg, mean=dist.mean())
    assert by_mean.median == pytest.approx(d50, rel=1e-12)
    s = dist.sample(N_SAMPLES, 3)
    check_sample_moments(dist, s)
    assert stats.kstest(s, stats.lognorm(math.sqrt(s2), scale=d50).cdf).statistic < KS_CRIT


def test_lognormal_truncated_against_quadrature():
    dist = LogNormal(1.5, median=1.0e-3, d_min=0.6e-3, d_max=2.5e-3)
    pdf = stats.lognorm(math.log(1.5), scale=1.0e-3).pdf
    z = integrate.quad(pdf, 0.6e-3, 2.5e-3, epsabs=0, epsrel=1e-13)[0]
    for k in (1, 2, 3):
        ref = integrate.quad(lambda d, k=k: d ** k * pdf(d), 0.6e-3, 2.5e-3, epsabs=0, epsrel=1e-13)[0] / z
        assert dist.moment(k) == pytest.approx(ref, rel=1e-9)
    s = dist.sample(N_SAMPLES, 4)
    assert s.min() >= 0.6e-3 and s.max() <= 2.5e-3
    check_sample_moments(dist, s)
    assert stats.kstest(s, dist.cdf).statistic < KS_CRIT


def test_table_number_basis_reproduces_cdf():
    d = np.array([0.5, 0.8, 1.0, 1.2, 2.0]) * 1e-3
    q0 = np.array([0.0, 0.1, 0.5, 0.5, 1.0])  # includes an empty interval
    dist = make_distribution({"kind": "table", "diameters": d.tolist(), "cumulative": q0.tolist()})
    s = dist.sample(N_SAMPLES, 5)
    assert not np.any((s > 1.0e-3) & (s < 1.2e-3))
    emp = np.searchsorted(np.sort(s), d, side="right") / s.size
    assert np.max(np.abs(emp - q0)) < KS_CRIT
    assert stats.kstest(s, dist.cdf).statistic < KS_CRIT
    np.testing.assert_allclose(dist.cdf(d), q0, atol=1e-15)
    # closed form: uniform density on each interval
    a, b, w = d[:-1], d[1:], np.diff(q0)
    assert dist.mean() == pytest.approx(np.sum(w * (a + b) / 2), rel=1e-12)
    check_sample_moments(dist, s)


def test_table_mass_basis_uniform_q3_analytic():
    # Q3 linear on [a, b] (q3 uniform): number density q0 ∝ d^-3, so
    # Q0(d) = (a^-2 - d^-2)/(a^-2 - b^-2), d10 = 2ab/(a+b), d32 = (b-a)/ln(b/a)
    a, b = 0.5e-3, 2.0e-3
    dist = Table([a, b], [0.0, 1.0], basis="mass")
    assert dist.mean() == pytest.approx(2 * a * b / (a + b), rel=1e-12)
    assert dist.d32() == pytest.approx((b - a) / math.log(b / a), rel=1e-12)
    s = dist.sample(N_SAMPLES, 6)
    def q0_exact(x):
        return (a ** -2 - np.asarray(x) ** -2) / (a ** -2 - b ** -2)

    assert stats.kstest(s, q0_exact).statistic < KS_CRIT
    check_sample_moments(dist, s)


def test_table_mass_basis_reproduces_mass_cdf():
    d = np.array([0.3, 0.6, 1.0, 1.5, 2.5]) * 1e-3
    q3 = np.array([0.0, 0.05, 0.4, 0.8, 1.0])
    dist = Table(d, q3, basis="mass")
    # d32 = 1 / E_mass[1/d] with E_mass[1/d] = sum dQ3_j ln(b/a)/(b - a)
    inv = np.sum(np.diff(q3) * np.log(d[1:] / d[:-1]) / np.diff(d))
    assert dist.d32() == pytest.approx(1.0 / inv, rel=1e-12)
    s = dist.sample(N_SAMPLES, 7)
    v = s ** 3
    for x, q in zip(d[1:-1], q3[1:-1]):
        below = v * (s <= x)
        frac = below.sum() / v.sum()
        # delta-method SE of the ratio sum(v 1{s<=x}) / sum(v)
        se = np.std(below - frac * v) / (math.sqrt(s.size) * v.mean())
        assert abs(frac - q) < 4 * se


def test_make_distribution_errors_and_round_trip():
    for spec in ({"kind": "mono", "d": 1e-3},
                 {"kind": "normal", "mean": 1e-3, "std": 2e-4, "d_min": 5e-4, "d_max": 2e-3},
                 {"kind": "lognormal", "mean": 1e-3, "sigma_geometric": 1.3},
                 {"kind": "table", "diameters": [1e-3, 2e-3], "cumulative": [0.0, 1.0], "basis": "mass"}):
        dist = make_distribution(spec)
        again = make_distribution(dist.to_dict())
        assert again.mean() == pytest.approx(dist.mean(), rel=1e-14)
    assert set(DISTRIBUTIONS) == {"mono", "normal", "lognormal", "table"}
    with pytest.raises(DistributionError, match="valid kinds: lognormal, mono, normal, table"):
        make_distribution({"kind": "weibull"})
    with pytest.raises(DistributionError, match="unknown parameter"):
        make_distribution({"kind": "mono", "diameter": 1e-3})
    with pytest.raises(DistributionError, match="d must be"):
        Mono(-1e-3)
    with pytest.raises(DistributionError, match="d_min must be < d_max"):
        TruncatedNormal(1e-3, 1e-4, d_min=2e-3, d_max=1e-3)
    with pytest.raises(DistributionError, match="non-decreasing"):
        Table([1e-3, 2e-3, 3e-3], [0.0, 0.6, 0.4])
    with pytest.raises(DistributionError, match="strictly increasing"):
        Table([1e-3, 1e-3], [0.0, 1.0])
    with pytest.raises(DistributionError, match="not percent"):
        Table([1e-3, 2e-3], [0.0, 100.0])
    with pytest.raises(DistributionError, match="sigma_geometric"):
        LogNormal(0.9, median=1e-3)
    with pytest.raises(DistributionError, match="exactly one of"):
        LogNormal(1.2, median=1e-3, mean=1e-3)


# ----------------------------------------------------------------------------- sphere test

def test_sphere_check_points_enclose_the_sphere():
    """The 48 check points span a polytope containing the unit ball: its support
    function h(n) = max_k n.p_k >= 1 for every direction n, = 1 on the axes, and at most
    1.128 (1.0824 for directions normal to a coordinate axis) -- the documented gaps."""
    p = SPHERE_CHECK_OFFSETS
    assert p.shape == (48, 3)
    assert np.all(np.linalg.norm(p, axis=1) >= 1.0 - 1e-12)
    n = np.random.default_rng(8).normal(size=(50_000, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    h = (n @ p.T).max(axis=1)
    assert h.min() >= 1.0 - 1e-12 and h.max() <= 1.1281
    # the exact minimum over the sphere of the support function is attained on the
    # 26 tangent directions, where h = 1
    assert np.allclose((np.eye(3) @ p.T).max(axis=1), 1.0, atol=1e-12)
    horizontal = n.copy()
    horizontal[:, 2] = 0.0
    horizontal /= np.linalg.norm(horizontal, axis=1)[:, None]
    assert (horizontal @ p.T).max(axis=1).max() <= 1.0824


def test_sphere_inside_box_is_exact_and_cylinder_is_safe():
    box = Box([0, 0, 0], [1, 1, 1])
    c = np.array([[0.5, 0.5, 0.1], [0.5, 0.5, 0.0999], [0.1, 0.1, 0.1]])
    assert sphere_inside(box, c, 0.1).tolist() == [True, False, True]
    cyl = Cylinder(1.0, 1.0)
    rng = np.random.default_rng(9)
    centres = np.column_stack((rng.uniform(-1, 1, (20_000, 2)), np.full(20_000, 0.5)))
    ok = sphere_inside(cyl, centres, 0.1)
    clearance = 1.0 - np.hypot(centres[:, 0], centres[:, 1]) - 0.1
    assert np.all(clearance[ok] >= 0.0)               # never pokes through the wall
    assert np.all(ok[clearance > 0.0825 * 0.1])       # conservative by at most 0.082 r


# ----------------------------------------------------------------------------- random_pack

def assert_no_overlaps(x, r):
    i, j = np.triu_indices(len(x), 1)
    dist = pdist(x)
    assert np.all(dist >= (r[i] + r[j]) * (1 - 1e-12))
    return float(np.min(dist / (r[i] + r[j])))


def test_random_pack_box_polydisperse():
    d = TruncatedNormal(1e-3, 2e-4, 0.6e-3, 1.4e-3).sample(2000, 10)
    box = Box([0, 0, 0], [0.02, 0.02, 0.01])
    x = random_pack(box, d, np.random.default_rng(11))
    r = d / 2
    assert x.shape == (2000, 3)
    min_ratio = assert_no_overlaps(x, r)
    assert min_ratio >= 1.0
    assert np.all(x - r[:, None] >= box.lo) and np.all(x + r[:, None] <= box.hi)
    # reproducible for a fixed seed, different for another
    assert np.array_equal(x, random_pack(box, d, np.random.default_rng(11)))
    assert not np.array_equal(x, random_pack(box, d, np.random.default_rng(12)))


def test_random_pack_cylinder_with_wall_gap_and_existing():
    cyl = Cylinder(0.01, 0.02)
    existing = np.array([[0.0, 0.0, 0.01], [0.005, 0.0, 0.005]])
    existing_r = np.array([3e-3, 2e-3])
    d = np.full(1500, 1e-3)
    gap = 1e-4
    x = random_pack(cyl, d, 13, wall_gap=gap, existing_positions=existing, existing_radii=existing_r)
    r = d / 2
    assert_no_overlaps(np.vstack((x, existing)), np.concatenate((r, existing_r)))
    clearance = cyl.R - np.hypot(x[:, 0], x[:, 1]) - r
    assert clearance.min() >= gap
    assert clearance.min() < gap + 0.1 * r[0]        # spheres do reach the wall
    assert np.all(x[:, 2] - r >= gap) and np.all(x[:, 2] + r <= cyl.H - gap)


def test_random_pack_too_full_raises_with_counts():
    box = Box([0, 0, 0], [6e-3, 6e-3, 6e-3])
    n = 200                                   # solid fraction 0.485 > RSA jamming (~0.38)
    with pytest.raises(InsertionError) as err:
        random_pack(box, np.full(n, 1e-3), 0, max_attempts=200)
    e = err.value
    assert e.requested == n and 0 < e.achieved < n
    assert e.solid_fraction_requested == pytest.approx(n * math.pi / 6 * 1e-9 / 216e-9, rel=1e-12)
    assert f"{e.achieved} of {n}" in str(e)
    with pytest.raises(InsertionError, match="above the densest packing"):
        random_pack(box, np.full(500, 1e-3), 0)
    with pytest.raises(ValueError, match="diameters must be"):
        random_pack(box, np.array([1e-3, -1e-3]), 0)


def test_region_volume_monte_carlo():
    # MC estimate for a region without volume(): SE ~ sqrt(f(1-f)/N) * V_box = 0.2 %
    cyl = Cylinder(0.01, 0.02)
    assert region_volume(cyl) == pytest.approx(math.pi * 1e-4 * 0.02, rel=0.01)


# ----------------------------------------------------------------------------- lattice_fill

def test_lattice_fill_sc_count():
    d = 1e-3
    box = Box([0, 0, 0], [10.5e-3, 7.3e-3, 5.2e-3])
    # analytic: floor((L - d)/a) + 1 sites per axis
    for sf, expected in ((1.0, 10 * 7 * 5), (1.1, 9 * 6 * 4)):
        x = lattice_fill(box, d, spacing_factor=sf)
        assert len(x) == expected
        assert float(np.min(pdist(x))) == pytest.approx(sf * d, rel=1e-12)
    x = lattice_fill(box, d, max_particles=75)
    assert len(x) == 75 and x[:, 2].max() == pytest.approx(1.5e-3)  # lowest layers first



def test_lattice_fill_with_a_count_keeps_the_same_sites_as_the_full_fill():
    # max_particles tests the sites in growing batches and stops once it has them
    # (_first_inside): the same lowest sites, in the same order, as testing every site
    # and keeping the first k.  A cylinder, whose bounding box's corner sites are outside
    # (batches mix kept and rejected sites), with batches from 1 point up (many batches,
    # each end case) and the default; all the region holds where it holds fewer than
    # requested.  (The jitter is drawn afterwards for the kept sites only, as before.)
    from granulab.dem.insertion import _first_inside, _lattice_points

    cyl = Cylinder(4e-3, 30e-3)
    d = 1e-3
    full = lattice_fill(cyl, d, spacing_factor=1.05, lattice="hcp")
    assert len(full) > 1000
    for k in (1, 7, 300, len(full)):
        assert np.array_equal(lattice_fill(cyl, d, spacing_factor=1.05, lattice="hcp",
                                           max_particles=k), full[:k]), k
    lo, hi = cyl.bounds()
    r = 0.5 * d
    pts = _lattice_points(np.asarray(lo) + r, np.asarray(hi) - r, d, "sc")
    every = pts[sphere_inside(cyl, pts, r)]
    assert len(every) < 0.8 * len(pts)  # the box's corners are rejected
    for k in (1, 5, 13, 100, len(every) - 1, len(every), len(every) + 5):
        for batch in (1, 3, 64):
            got = _first_inside(cyl, pts, r, k, batch=batch)
            assert np.array_equal(got, every[:k]), (k, batch)
    assert len(lattice_fill(cyl, d, spacing_factor=1.05, lattice="hcp",
                            max_particles=len(full) + 10)) == len(full)
    assert len(lattice_fill(cyl, d, max_particles=0)) == 0

def hcp_reference(lo, hi, a):
    """HCP sites in [lo, hi] from hexagonal lattice vectors and a two-site basis."""
    a1, a2 = np.array([a, 0, 0]), np.array([a / 2, a * math.sqrt(3) / 2, 0])
    c = np.array([0, 0, 2 * a * math.sqrt(2 / 3)])
    basis = [np.zeros(3), np.array([a / 2, a * math.sqrt(3) / 6, a * math.sqrt(2 / 3)])]
    n = int(np.max(hi - lo) / a) + 3
    i, j, k = np.meshgrid(np.arange(-n, n), np.arange(-n, n), np.arange(-n, n), indexing="ij")
    grid = i.reshape(-1, 1) * a1 + j.reshape(-1, 1) * a2 + k.reshape(-1, 1) * c
    pts = np.vstack([grid + b for b in basis]) + lo
    tol = 1e-9 * a
    return pts[np.all((pts >= lo - tol) & (pts <= hi + tol), axis=1)]


def test_lattice_fill_hcp_count_and_density():
    d = 1e-3
    box = Box([0, 0, 0], [8.4e-3, 7.7e-3, 6.1e-3])
    x = lattice_fill(box, d, lattice="hcp")
    ref = hcp_reference(box.lo + d / 2, box.hi - d / 2, d)
    assert len(x) == len(ref)
    assert float(np.min(pdist(x))) == pytest.approx(d, rel=1e-12)
    # each site has 12 neighbours at distance d in the interior -> close packing
    dist = np.linalg.norm(x[:, None] - x[None], axis=2)
    assert np.max(np.sum(np.abs(dist - d) < 1e-9 * d, axis=1)) == 12


def test_lattice_fill_cylinder_jitter():
    cyl = Cylinder(5e-3, 6e-3)
    d = 1e-3
    x = lattice_fill(cyl, d, spacing_factor=1.2, jitter=1.0, rng=14, lattice="hcp")
    assert len(x) > 200
    assert_no_overlaps(x, np.full(len(x), d / 2))
    assert np.all(np.hypot(x[:, 0], x[:, 1]) + d / 2 <= cyl.R)
    assert np.all(x[:, 2] >= d / 2) and np.all(x[:, 2] <= cyl.H - d / 2)
    with pytest.raises(ValueError, match="spacing_factor"):
        lattice_fill(cyl, d, spacing_factor=0.9)
    with pytest.raises(ValueError, match="valid lattices: sc, hcp"):
        lattice_fill(cyl, d, lattice="fcc")


# ----------------------------------------------------------------------------- pour, outlet

def test_pour_rate_integer_bookkeeping():
    pour = PourInserter(Box([0, 0, 0], [1, 1, 1]), {"kind": "mono", "d": 1e-3},
                        rate=1234.5, start=0.1, stop=0.6)
    dt = 1e-4
    t = np.arange(0, 10_001) * dt
    counts = [pour.due(t0, t1) for t0, t1 in zip(t[:-1], t[1:])]
    assert sum(counts) == math.floor(1234.5 * 0.5) == 617
    assert max(counts) == 1 and sum(counts[:1000]) == 0 and sum(counts[6001:]) == 0
    # exact counts over sub-windows, independent of the step partition
    assert sum(counts[2000:3000]) == math.floor(1234.5 * 0.2) - math.floor(1234.5 * 0.1)
    rng = np.random.default_rng(15)
    cuts = np.sort(np.concatenate(([0.0, 1.0], rng.uniform(0, 1, 37))))
    assert sum(pour.due(a, b) for a, b in zip(cuts[:-1], cuts[1:])) == 617


def test_pour_mass_rate():
    density, d = 1500.0, 1e-3
    pour = PourInserter(Box([0, 0, 0], [1, 1, 1]), Mono(d), mass_rate=0.01, density=density)
    m_p = density * math.pi / 6 * d ** 3
    assert pour.rate == pytest.approx(0.01 / m_p, rel=1e-14)
    assert sum(pour.due(i * 1e-3, (i + 1) * 1e-3) for i in range(200)) == math.floor(0.2 * 0.01 / m_p)
    with pytest.raises(ValueError, match="exactly one of rate"):
        PourInserter(Box([0, 0, 0], [1, 1, 1]), Mono(d), rate=1.0, mass_rate=1.0, density=density)


def test_pour_generate_avoids_existing_and_keeps_backlog():
    region = Box([0, 0, 0.02], [0.02, 0.02, 0.03])
    dist = TruncatedNormal(1e-3, 1e-4, 0.8e-3, 1.2e-3)
    existing = random_pack(region, np.full(300, 1.5e-3), 16)
    existing_r = np.full(300, 0.75e-3)
    pour = PourInserter(region, dist, rate=1e4, velocity=(0.0, 0.0, -1.0), rng=17)
    pos, rad, vel = pour.generate(400, existing, existing_r)
    assert pos.shape == (400, 3) and rad.shape == (400,) and vel.shape == (400, 3)
    assert np.all(rad >= 0.4e-3) and np.all(rad <= 0.6e-3)
    assert np.all(vel == [0.0, 0.0, -1.0])
    assert_no_overlaps(np.vstack((pos, existing)), np.concatenate((rad, existing_r)))
    assert np.all(sphere_inside(region, pos, rad))
    assert pour.n_inserted == 400 and pour.backlog == 0
    # a region that holds at most one sphere: the shortfall is carried to the next step
    tiny = PourInserter(Box([0, 0, 0], [1.5e-3, 1.5e-3, 1.5e-3]), Mono(1e-3), rate=1e3, rng=18)
    pos, rad, _ = tiny.generate(3)
    assert len(pos) == 1 and tiny.backlog == 2
    assert tiny.due(0.0, 0.0025) == 2 + 2 and tiny.backlog == 0


def test_outlet_removal_counts():
    outlet = OutletRemoval(Box([0, 0, 0], [1.0, 1.0, 0.1]))
    z = np.linspace(0.0, 1.0, 101)      # z = 0.00 .. 0.10 inside: 11 points
    pos = np.column_stack((np.full(101, 0.5), np.full(101, 0.5), z))
    mask = outlet.select(pos)
    assert mask.sum() == 11 and np.all(mask == (z <= 0.1))
    outlet.select(pos[:5])
    assert outlet.n_removed == 16


def test_sphere_inside_in_blocks_is_the_one_call_answer(monkeypatch):
    # the check points are tested SPHERE_BLOCK spheres at a time (cache-sized temporaries):
    # the same answers as one call over every sphere, blocks of 7 or the default
    import granulab.dem.insertion as ins
    from granulab.geometry import CylinderRegion

    region = CylinderRegion([0, 0, 0], [0, 0, 1], 0.05, 0.0, 0.1)
    rng = np.random.default_rng(5)
    centres = rng.uniform([-0.06, -0.06, -0.01], [0.06, 0.06, 0.11], (5000, 3))
    radii = rng.uniform(0.001, 0.01, 5000)
    ok = region.contains(centres)
    pts = centres[:, None, :] + radii[:, None, None] * ins.SPHERE_CHECK_OFFSETS[None, :, :]
    ok &= region.contains(pts.reshape(-1, 3)).reshape(5000, -1).all(axis=1)
    assert 0 < ok.sum() < ok.size
    np.testing.assert_array_equal(ins.sphere_inside(region, centres, radii), ok)
    monkeypatch.setattr(ins, "SPHERE_BLOCK", 7)
    np.testing.assert_array_equal(ins.sphere_inside(region, centres, radii), ok)
