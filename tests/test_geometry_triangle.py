"""Closest point on a triangle (Ericson's Voronoi regions) vs closed forms and brute force."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from granulab.geometry.wall_distance import (
    TRI_EDGE_AB, TRI_EDGE_BC, TRI_EDGE_CA, TRI_FACE, TRI_VERTEX_A, TRI_VERTEX_B, TRI_VERTEX_C,
    closest_point_triangle, triangle_contact,
)

A, B, C = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])


def cpt(p, a=A, b=B, c=C):
    out = closest_point_triangle(*map(float, p), *map(float, a), *map(float, b), *map(float, c))
    return np.array(out[:3]), out[3]


@pytest.mark.parametrize("p, q, feature", [
    ([0.2, 0.2, 0.5], [0.2, 0.2, 0.0], TRI_FACE),
    ([0.5, -1.0, 0.3], [0.5, 0.0, 0.0], TRI_EDGE_AB),
    ([1.0, 1.0, -0.2], [0.5, 0.5, 0.0], TRI_EDGE_BC),
    ([-1.0, 0.5, 0.0], [0.0, 0.5, 0.0], TRI_EDGE_CA),
    ([-1.0, -1.0, 2.0], [0.0, 0.0, 0.0], TRI_VERTEX_A),
    ([2.0, -0.5, 0.0], [1.0, 0.0, 0.0], TRI_VERTEX_B),
    ([-0.5, 2.0, 0.1], [0.0, 1.0, 0.0], TRI_VERTEX_C),
])
def test_all_seven_regions_closed_form(p, q, feature):
    qq, f = cpt(p)
    np.testing.assert_allclose(qq, q, atol=1e-15)
    assert f == feature


def _brute(p, a, b, c, n=200):
    """Nearest of the (n+1)(n+2)/2 barycentric lattice points of the triangle."""
    i, j = np.triu_indices(n + 1)
    u = (n - j) / n
    v = (j - i) / n
    w = i / n
    pts = u[:, None] * a + v[:, None] * b + w[:, None] * c
    d = np.sqrt(((pts - p) ** 2).sum(axis=1))
    return d.min()


def _check_against_brute(p, a, b, c):
    q, f = cpt(p, a, b, c)
    d = np.linalg.norm(p - q)
    n = 200
    h = max(np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c)) / n
    brute = _brute(p, a, b, c, n)
    # the exact minimum is <= every sample's distance and within one lattice spacing of the best
    assert d <= brute + 1e-12
    assert d >= brute - h
    # q lies on the feature it reports
    bary = np.linalg.lstsq(np.stack([b - a, c - a], axis=1), q - a, rcond=None)[0]
    v, w = bary
    u = 1 - v - w
    assert min(u, v, w) >= -1e-9
    expect_zero = {TRI_FACE: [], TRI_EDGE_AB: [w], TRI_EDGE_BC: [u], TRI_EDGE_CA: [v],
                   TRI_VERTEX_A: [v, w], TRI_VERTEX_B: [u, w], TRI_VERTEX_C: [u, v]}[f]
    assert all(abs(x) < 1e-9 for x in expect_zero)
    if f == TRI_FACE:
        assert min(u, v, w) > -1e-12
    return f


def test_random_triangles_vs_brute_force_cover_all_regions():
    rng = np.random.default_rng(42)
    seen = set()
    n_done = 0
    while n_done < 150:
        a, b, c = rng.uniform(-1, 1, (3, 3))
        if np.linalg.norm(np.cross(b - a, c - a)) < 0.1:
            continue
        p = rng.uniform(-2, 2, 3)
        seen.add(_check_against_brute(p, a, b, c))
        n_done += 1
    assert seen == set(range(7))


coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, coord).map(np.array)


@settings(max_examples=60, deadline=None)
@given(a=vec, b=vec, c=vec, p=st.tuples(*[st.floats(-2, 2)] * 3).map(np.array))
def test_hypothesis_triangles_vs_brute_force(a, b, c, p):
    if np.linalg.norm(np.cross(b - a, c - a)) < 1e-3:
        return  # degenerate triangles have their own test
    _check_against_brute(p, a, b, c)


def test_degenerate_triangle_falls_back_to_edges():
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([2.0, 0, 0])  # collinear
    q, f = cpt([1.5, 1.0, 0.0], a, b, c)
    np.testing.assert_allclose(q, [1.5, 0, 0], atol=1e-15)
    assert f == TRI_EDGE_BC
    q, f = cpt([3.0, 0.5, 0.0], a, b, c)
    np.testing.assert_allclose(q, [2.0, 0, 0], atol=1e-15)
    assert f == TRI_VERTEX_C
    q, f = cpt([0.3, 0.2, 0.1], a, a, a)  # a point triangle
    np.testing.assert_allclose(q, a, atol=0)
    assert np.all(np.isfinite(q))


def test_triangle_contact_delta_normal_point():
    tri = np.array([[0.0, 0, 0, 1, 0, 0, 0, 1, 0]])
    d, nx, ny, nz, cx, cy, cz, f = triangle_contact(tri, 0, 0.2, 0.2, -0.05, 0.1)
    assert (d, nx, ny, nz, cx, cy, cz, f) == pytest.approx((0.05, 0, 0, -1, 0.2, 0.2, 0, TRI_FACE))
    # edge BC contact from outside, in plane: distance = (x + y - 1) / sqrt(2)
    d, nx, ny, nz, cx, cy, cz, f = triangle_contact(tri, 0, 0.55, 0.55, 0.0, 0.1)
    s = 1 / math.sqrt(2)
    assert d == pytest.approx(0.1 - 0.1 * s) and f == TRI_EDGE_BC
    assert (nx, ny, nz, cx, cy, cz) == pytest.approx((s, s, 0, 0.5, 0.5, 0))
    # centre exactly on the face: the face normal (b - a) x (c - a) = +z
    d, nx, ny, nz, *_ = triangle_contact(tri, 0, 0.2, 0.2, 0.0, 0.1)
    assert d == pytest.approx(0.1) and (nx, ny, nz) == (0.0, 0.0, 1.0)
