"""Collision onsets, 002 §4.1.3 collision frequency and 001 tables 5-6 contact statistics
on hand-made inputs."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from granulab.analysis import (
    PARTNER_PARTICLE,
    PARTNER_ROTOR,
    PARTNER_WALL,
    AnalysisInputError,
    collision_frequency,
    collisions_brute_force,
    contact_partner_statistics,
    contact_statistics,
)

R = 1e-3   # particle radius [m]; contact distance 2 mm


def three_particles():
    """8 samples, dt = 10 ms: p0 fixed at the origin, p1 on the x-axis, p2 on the y-axis.

    |p0 p1| = x1: overlap (< 2 mm) at samples 3, 4 and 7 -> onsets at k = 3 and 7;
    |p0 p2| = y2: overlap at 0, 1 (already at the start, not counted) and 5, 6 -> onset k = 5;
    |p1 p2| = sqrt(x1^2 + y2^2) >= 3.08 mm always.
    """
    times = 0.01 * np.arange(8)
    x1 = [0.005, 0.004, 0.003, 0.0019, 0.0015, 0.0025, 0.005, 0.0019]
    y2 = [0.0015, 0.0015, 0.003, 0.003, 0.003, 0.0018, 0.0018, 0.004]
    pos = np.zeros((8, 3, 3))
    pos[:, 1, 0] = x1
    pos[:, 2, 1] = y2
    return times, pos


def test_brute_force_hand_trajectory():
    times, pos = three_particles()
    r = collisions_brute_force(times, pos, np.full(3, R))
    assert r["total"] == 3
    np.testing.assert_array_equal(r["per_particle"], [3, 2, 1])
    np.testing.assert_array_equal(r["i"], [0, 0, 0])
    np.testing.assert_array_equal(r["j"], [1, 2, 1])
    np.testing.assert_array_equal(r["sample"], [3, 5, 7])
    np.testing.assert_allclose(r["t"], [0.03, 0.05, 0.07], rtol=1e-14)
    # backward differences: p1 moves -0.11 m/s at k=3 (0.0019 - 0.003 over 10 ms),
    # p2 -0.12 m/s at k=5, p1 -0.31 m/s at k=7; approach speed (v0 - v1) . n_10
    np.testing.assert_allclose(r["v_n"], [0.11, 0.12, 0.31], rtol=1e-10)
    # given velocities are used instead of differences
    vel = np.zeros_like(pos)
    vel[:, 1, 0] = -0.5
    r = collisions_brute_force(times, pos, np.full(3, R), velocities=vel)
    np.testing.assert_allclose(r["v_n"], [0.5, 0.0, 0.5], atol=1e-15)


def test_brute_force_against_naive_double_loop():
    rng = np.random.default_rng(17)
    t = np.linspace(0.0, 0.6, 61)
    n = 8
    x0 = rng.uniform(0, 0.008, (n, 3))
    v = rng.normal(0, 0.02, (n, 3))
    pos = x0[None] + t[:, None, None] * v[None] + 0.002 * np.sin(40 * t)[:, None, None] * rng.normal(size=(n, 3))
    radii = rng.uniform(0.8e-3, 1.5e-3, n)
    r = collisions_brute_force(t, pos, radii)
    count = np.zeros(n, int)
    events = []
    for k in range(1, t.size):
        for i in range(n):
            for j in range(i + 1, n):
                was = np.linalg.norm(pos[k - 1, i] - pos[k - 1, j]) < radii[i] + radii[j]
                now = np.linalg.norm(pos[k, i] - pos[k, j]) < radii[i] + radii[j]
                if now and not was:
                    events.append((k, i, j))
                    count[i] += 1
                    count[j] += 1
    assert len(events) >= 4                      # the random system does collide (4 onsets)
    assert r["total"] == len(events)
    np.testing.assert_array_equal(r["per_particle"], count)
    np.testing.assert_array_equal(np.stack([r["sample"], r["i"], r["j"]], axis=1), events)


def test_collision_frequency_hand():
    # two intervals of 0.5 s, four particles, compartments 0 (bottom) / 1 (top)
    counts = [[1, 1, 2, 0], [2, 0, 2, 0]]
    comp = [[0, 0, 1, 1], [0, 0, 0, 1]]
    f = collision_frequency(counts, comp, 2, 0.5)
    # interval 0: C_0 = (1+1)/2 = 1, N_0 = 2 -> 1/(4 * 0.5); C_1 = (2+0)/2 = 1, N_1 = 2 -> 1/(4 * 0.5)
    # interval 1: C_0 = (2+0+2)/2 = 2, N_0 = 3 -> 2/(9 * 0.5); C_1 = 0, N_1 = 1 -> 0
    np.testing.assert_allclose(f["frequency"], [[0.5, 0.5], [4 / 9, 0.0]], rtol=1e-14)
    np.testing.assert_allclose(f["collisions"], [[1, 1], [2, 0]])
    np.testing.assert_array_equal(f["n_particles"], [[2, 2], [3, 1]])
    # per particle per second 2 C / (N dt): (2, 2), (8/3, 0)
    np.testing.assert_allclose(f["per_particle_rate"], [[2.0, 2.0], [8 / 3, 0.0]], rtol=1e-14)
    np.testing.assert_allclose(f["frequency_mean"], [(0.5 + 4 / 9) / 2, 0.25], rtol=1e-14)
    np.testing.assert_allclose(f["per_particle_rate_mean"], [(2 + 8 / 3) / 2, 1.0], rtol=1e-14)
    # one interval as 1-D input; an empty compartment gives NaN
    g = collision_frequency([1, 1, 0], [0, 0, -1], 2, 2.0)
    assert g["frequency"][0, 0] == pytest.approx(1 / (4 * 2.0)) and math.isnan(g["frequency_mean"][1])
    with pytest.raises(AnalysisInputError):
        collision_frequency(counts, comp, 2, [0.5, 0.5, 0.5])


def test_frequency_from_brute_force_counts():
    times, pos = three_particles()
    r = collisions_brute_force(times, pos, np.full(3, R))
    f = collision_frequency(r["per_particle"], [0, 0, 0], 1, times[-1] - times[0])
    # 3 collisions among 3 particles in 0.07 s: 3 / (9 * 0.07) and 2 * 3 / (3 * 0.07)
    assert f["frequency"][0, 0] == pytest.approx(3 / (9 * 0.07), rel=1e-12)
    assert f["per_particle_rate"][0, 0] == pytest.approx(6 / (3 * 0.07), rel=1e-12)


def test_contact_statistics_by_partner():
    kind = [PARTNER_PARTICLE, PARTNER_PARTICLE, PARTNER_WALL, PARTNER_ROTOR, PARTNER_ROTOR]
    v = [0.1, 0.3, 0.2, 1.0, 2.0]
    fn = np.array([[1e-3, 0, 0], [0, 3e-3, 4e-3], [2e-3, 0, 0], [0, 0, 4e-3], [0, 0, 2e-3]])   # |.|: 1, 5, 2, 4, 2 mN
    ft = [-0.5e-3, 0.5e-3, 1e-3, 1e-3, 2e-3]
    s = contact_statistics(kind, v, fn, ft)
    pp, pw, pr = s["particle-particle"], s["particle-wall"], s["particle-rotor"]
    assert pp["count"] == 2 and pw["count"] == 1 and pr["count"] == 2
    assert pp["v_rel_mean"] == pytest.approx(0.2, rel=1e-14)
    assert pp["f_n_mean"] == pytest.approx(3e-3, rel=1e-14)
    assert pp["f_t_mean"] == pytest.approx(0.5e-3, rel=1e-14)
    assert pp["f_n_over_f_t"] == pytest.approx(6.0, rel=1e-14)
    assert pw["f_n_mean"] == pytest.approx(2e-3) and pw["v_rel_mean"] == pytest.approx(0.2)
    assert pr["v_rel_mean"] == pytest.approx(1.5) and pr["f_n_mean"] == pytest.approx(3e-3)
    assert pr["f_t_mean"] == pytest.approx(1.5e-3)
    s = contact_statistics([PARTNER_PARTICLE], [0.1], [1e-3], [1e-3])
    assert s["particle-wall"]["count"] == 0 and math.isnan(s["particle-wall"]["v_rel_mean"])
    json.dumps(s)
    with pytest.raises(AnalysisInputError):
        contact_statistics([3], [0.1], [1.0], [1.0])


def test_contact_partner_statistics():
    partners = [[0, 1, 2, 3], [0, 0, 2, 4]]       # pooled: 0,1,2,3,0,0,2,4
    s = contact_partner_statistics(partners, contact_onsets=[2, 4, 0, 2], duration=2.0)
    assert s["partners_mean"] == pytest.approx(12 / 8, rel=1e-14)
    assert s["partners_mean_in_contact"] == pytest.approx(12 / 5, rel=1e-14)
    np.testing.assert_allclose(s["partners_distribution"], np.array([3, 1, 2, 1, 1]) / 8, rtol=1e-14)
    np.testing.assert_allclose(s["partners_distribution_in_contact"], np.array([0, 1, 2, 1, 1]) / 5, rtol=1e-14)
    assert s["fraction_in_contact"] == pytest.approx(5 / 8)
    assert s["contact_rate"] == pytest.approx(8 / (4 * 2.0), rel=1e-14)   # onsets / (N duration)
    with pytest.raises(AnalysisInputError):
        contact_partner_statistics([0, -1])
