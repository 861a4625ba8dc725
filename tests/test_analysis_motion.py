"""PRN, RMP (001 table 4) and poloidal ring-cell maps (001 Figs 3, 5-7) on prescribed motions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from granulab.analysis import (
    cylindrical_components,
    poloidal_map,
    rotation_number_and_radial_movement,
    time_average_poloidal,
)

AXIS_POINT = np.array([0.01, -0.02, 0.05])
AXIS_DIR = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)     # a tilted axis exercises the frame


def rotation_matrix(axis, angle):
    """Rodrigues rotation about the unit vector ``axis`` by ``angle`` [rad]."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def rigid_rotation(times, x0, omega):
    """Positions (T, N, 3) of points x0 (N, 3) rotating rigidly about the axis at omega [rad/s]."""
    rel = x0 - AXIS_POINT
    return np.stack([AXIS_POINT + rel @ rotation_matrix(AXIS_DIR, omega * t).T for t in times])


def random_points(n, rng):
    return AXIS_POINT + rng.uniform(-0.05, 0.05, size=(n, 3))


@pytest.mark.parametrize("omega, dt", [(10.47, 1e-3), (10.47, 0.25), (-3.0, 1.0)])
def test_rigid_rotation_prn_and_zero_rmp(omega, dt):
    # |omega dt| = 0.01, 2.62 and 3.0 rad: all below pi, so the wrapped azimuth steps are exact
    rng = np.random.default_rng(3)
    times = 0.3 + dt * np.arange(41)
    x = rigid_rotation(times, random_points(12, rng), omega)
    prn, rmp = rotation_number_and_radial_movement(times, x, AXIS_POINT, AXIS_DIR)
    # PRN = omega / (2 pi) revolutions per second (001: 360-degree rotations per second);
    # rotation by matrices is exact to ~1e-16, so 1e-6 relative is loose
    assert prn == pytest.approx(omega / (2 * math.pi), rel=1e-6)
    # the distance from the axis is unchanged by a rotation: RMP = 0 up to round-off
    assert rmp == pytest.approx(0.0, abs=1e-9)


def test_aliasing_beyond_half_a_turn_per_sample():
    # |omega dt| = 4 rad > pi: each step reads as 4 - 2 pi (the documented limit)
    times = np.arange(11) * 1.0
    x = rigid_rotation(times, AXIS_POINT + np.array([[0.0, 0.0, 0.03]]), 4.0)
    prn, _ = rotation_number_and_radial_movement(times, x, AXIS_POINT, AXIS_DIR)
    assert prn == pytest.approx((4.0 - 2 * math.pi) / (2 * math.pi), rel=1e-9)


def test_radial_motion_and_spiral():
    times = np.linspace(0.0, 2.0, 21)
    e_r = np.array([0.0, 0.0, 1.0])                # perpendicular to AXIS_DIR
    r = 0.01 + 0.02 * times                        # purely radial, outward
    x = (AXIS_POINT + r[:, None] * e_r)[:, None, :] + 0.003 * times[:, None, None] * AXIS_DIR
    prn, rmp = rotation_number_and_radial_movement(times, x, AXIS_POINT, AXIS_DIR)
    assert prn == pytest.approx(0.0, abs=1e-12)
    assert rmp == pytest.approx(1.0, rel=1e-12)     # all planar motion is radial (axial motion ignored)
    # spiral r = r0 + c t, theta = w t: per interval |dr| = c dt and r_mid dtheta = r_mid w dt,
    # so RMP = sum c / sum sqrt(c^2 + (r_mid w)^2) by the definition
    c, w = 0.02, 2.0
    x0 = AXIS_POINT + 0.01 * e_r
    spiral = np.stack([AXIS_POINT + (0.01 + c * t) / 0.01 * rotation_matrix(AXIS_DIR, w * t) @ (x0 - AXIS_POINT)
                       for t in times])[:, None, :]
    prn, rmp = rotation_number_and_radial_movement(times, spiral, AXIS_POINT, AXIS_DIR)
    dt = times[1] - times[0]
    r_mid = 0.01 + c * 0.5 * (times[1:] + times[:-1])
    want = (c * dt * 20) / np.sqrt((c * dt) ** 2 + (r_mid * w * dt) ** 2).sum()
    assert rmp == pytest.approx(want, rel=1e-10)
    assert prn == pytest.approx(w / (2 * math.pi), rel=1e-10)


def test_cylindrical_components_of_a_rigid_rotation():
    rng = np.random.default_rng(5)
    x = random_points(20, rng)
    omega = 4.0
    v = np.cross(omega * AXIS_DIR, x - AXIS_POINT)
    c = cylindrical_components(x, v, AXIS_POINT, AXIS_DIR)
    rel = x - AXIS_POINT
    r = np.linalg.norm(rel - np.outer(rel @ AXIS_DIR, AXIS_DIR), axis=1)
    np.testing.assert_allclose(c["r"], r, rtol=1e-14)
    np.testing.assert_allclose(c["u_theta"], omega * r, rtol=1e-12)
    np.testing.assert_allclose(c["u_r"], 0.0, atol=1e-15)
    np.testing.assert_allclose(c["u_z"], 0.0, atol=1e-15)


R_EDGES = np.array([0.0, 0.01, 0.02, 0.03])
Z_EDGES = np.array([0.0, 0.01, 0.02])


def points_in_cells(rng, per_cell):
    """Points at the radial centre of each ring cell, random azimuth and height in the cell."""
    pts, cells = [], []
    e1 = np.array([0.0, 0.0, 1.0])
    e2 = np.cross(AXIS_DIR, e1)
    for i in range(R_EDGES.size - 1):
        for j in range(Z_EDGES.size - 1):
            for _ in range(per_cell[i][j]):
                rc = 0.5 * (R_EDGES[i] + R_EDGES[i + 1])
                th = rng.uniform(0, 2 * math.pi)
                z = rng.uniform(Z_EDGES[j], Z_EDGES[j + 1])
                pts.append(AXIS_POINT + rc * (math.cos(th) * e1 + math.sin(th) * e2) + z * AXIS_DIR)
                cells.append((i, j))
    return np.array(pts), cells


def test_poloidal_map_of_a_rigid_rotation():
    rng = np.random.default_rng(11)
    per_cell = [[2, 0], [1, 3], [0, 4]]
    x, _ = points_in_cells(rng, per_cell)
    omega = 6.0
    v = np.cross(omega * AXIS_DIR, x - AXIS_POINT)
    spin = np.tile([0.0, 3.0, 4.0], (x.shape[0], 1))              # |omega_p| = 5 rad/s
    m = poloidal_map(x, v, np.full(x.shape[0], 5e-4), AXIS_POINT, AXIS_DIR, R_EDGES, Z_EDGES, omega=spin)
    occupied = np.array(per_cell) > 0
    r_centre = 0.5 * (R_EDGES[1:] + R_EDGES[:-1])
    np.testing.assert_array_equal(m["count"], per_cell)
    # u_theta = omega r in every occupied cell (all its particles sit at the cell's centre radius)
    np.testing.assert_allclose(m["u_theta"][occupied], (omega * r_centre[:, None] * np.ones((1, 2)))[occupied],
                               rtol=1e-12)
    np.testing.assert_allclose(m["u_r"][occupied], 0.0, atol=1e-14)
    np.testing.assert_allclose(m["u_z"][occupied], 0.0, atol=1e-14)
    np.testing.assert_allclose(m["u_poloidal"][occupied], 0.0, atol=1e-14)
    np.testing.assert_allclose(m["omega"][occupied], 5.0, rtol=1e-14)
    assert np.all(np.isnan(m["u_theta"][~occupied]))


def test_solid_fraction_of_a_hand_layout():
    # cells (0,0): pi (0.01^2) 0.01 = pi e-6 m^3 with two 1 mm particles (2 * 4/3 pi e-9 m^3);
    # cell (1,1): pi (0.02^2 - 0.01^2) 0.01 = 3 pi e-6 m^3 with one 2 mm particle (4/3 pi 8e-9)
    e1 = np.array([0.0, 0.0, 1.0])
    x = AXIS_POINT + np.array([0.005 * e1 + 0.005 * AXIS_DIR, -0.004 * e1 + 0.002 * AXIS_DIR,
                               0.015 * e1 + 0.012 * AXIS_DIR, 0.05 * e1 + 0.005 * AXIS_DIR])  # the last is outside
    v = np.array([[0, 0, 0], AXIS_DIR * 2.0, AXIS_DIR * -1.0, [0, 0, 0]])
    radii = np.array([1e-3, 1e-3, 2e-3, 1e-3])
    m = poloidal_map(x, v, radii, AXIS_POINT, AXIS_DIR, R_EDGES, Z_EDGES)
    want = np.zeros((3, 2))
    want[0, 0] = 2 * (4 / 3) * math.pi * 1e-9 / (math.pi * 1e-6)           # 2.667e-3
    want[1, 1] = (4 / 3) * math.pi * 8e-9 / (3 * math.pi * 1e-6)           # 3.556e-3
    np.testing.assert_allclose(m["solid_fraction"], want, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(m["cell_volume"][0, 0], math.pi * 1e-6, rtol=1e-14)
    assert m["u_z"][0, 0] == pytest.approx(1.0, rel=1e-12)                  # (0 + 2) / 2
    assert m["u_z"][1, 1] == pytest.approx(-1.0, rel=1e-12)
    assert m["speed_poloidal_mean"][0, 0] == pytest.approx(1.0, rel=1e-12)


def test_time_average_pools_counts():
    # one cell; snapshot 1: one particle at u_z = 1; snapshot 2: three at u_z = 0
    e1 = np.array([0.0, 0.0, 1.0])
    p1 = (AXIS_POINT + 0.005 * e1 + 0.005 * AXIS_DIR)[None, :]
    p2 = np.repeat(p1, 3, axis=0)
    snaps = [(p1, AXIS_DIR[None, :] * 1.0, [1e-3]), (p2, np.zeros((3, 3)), [1e-3] * 3)]
    m = time_average_poloidal(snaps, AXIS_POINT, AXIS_DIR, [0.0, 0.01], [0.0, 0.01])
    # pooled count-weighted mean (1 + 0 + 0 + 0) / 4, not the mean of the cell means 0.5
    assert m["u_z"][0, 0] == pytest.approx(0.25, rel=1e-12)
    assert m["count"][0, 0] == pytest.approx(2.0)                           # per snapshot
    # solid fraction: mean particle volume (1 + 3)/2 * 4/3 pi e-9 over pi e-6
    assert m["solid_fraction"][0, 0] == pytest.approx(2 * (4 / 3) * 1e-3, rel=1e-12)
    assert m["n_snapshots"] == 2 and "omega" not in m
