"""TriangleMesh: measures, transforms, winding-number containment, grid binning."""
import math

import numpy as np
import pytest

from granulab.geometry import BoxRegion, GeometryError, TriangleMesh, box_mesh
from granulab.geometry.wall_distance import closest_point_triangle


def test_box_mesh_is_closed_outward_and_measures():
    m = box_mesh([0, 0, 0], [2, 1, 0.5])
    assert len(m) == 12
    assert m.volume() == pytest.approx(1.0, rel=1e-14)
    assert m.areas().sum() == pytest.approx(2 * (2 + 1 + 0.5), rel=1e-14)
    centroid = m.vertices.mean(axis=1)
    # outward: face normal points away from the box centre
    assert np.all(np.einsum("ij,ij->i", m.normals(), centroid - [1, 0.5, 0.25]) > 0)
    lo, hi = m.bounds()
    np.testing.assert_array_equal(lo, [0, 0, 0])
    np.testing.assert_array_equal(hi, [2, 1, 0.5])
    flat = m.flat()
    assert flat.shape == (12, 9) and flat.flags.c_contiguous


def test_transforms():
    m = box_mesh([0, 0, 0], [2, 1, 0.5])
    t = m.translated([1, 2, 3])
    np.testing.assert_allclose(t.bounds()[0], [1, 2, 3], atol=1e-15)
    r = m.rotated([0, 0, 0], [0, 0, 1], math.pi / 2)  # (x, y) -> (-y, x)
    lo, hi = r.bounds()
    np.testing.assert_allclose(lo, [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(hi, [0, 2, 0.5], atol=1e-15)
    assert r.volume() == pytest.approx(1.0, rel=1e-14)  # orientation kept
    s = m.scaled(1e-3)
    assert s.volume() == pytest.approx(1e-9, rel=1e-12)
    np.testing.assert_array_equal(m.bounds()[1], [2, 1, 0.5])  # original untouched
    r2 = m.rotated([1, 0.5, 0.25], [1, 1, 1], 2 * math.pi / 3)  # about its centre
    assert r2.volume() == pytest.approx(1.0, rel=1e-13)


def test_winding_number_contains_matches_box():
    m = box_mesh([0, 0, 0], [1, 0.7, 0.4]).rotated([0, 0, 0], [0, 0, 1], 0.0)
    pts = np.random.default_rng(0).uniform(-0.3, 1.3, (3000, 3))
    np.testing.assert_array_equal(m.contains(pts), BoxRegion([0, 0, 0], [1, 0.7, 0.4]).contains(pts))
    wn = m.winding_number(np.array([[0.5, 0.35, 0.2], [5.0, 0, 0]]))
    np.testing.assert_allclose(wn, [1.0, 0.0], atol=1e-12)


def test_bad_mesh_input():
    with pytest.raises(GeometryError, match=r"shape \(T, 3, 3\)"):
        TriangleMesh(np.zeros((4, 3)))
    m = box_mesh([0, 0, 0], [1, 1, 1])
    with pytest.raises(GeometryError, match="cell_size"):
        m.bin_to_grid([0, 0, 0], 0.0, (2, 2, 2))
    with pytest.raises(GeometryError, match="dims"):
        m.bin_to_grid([0, 0, 0], 0.1, (2, 0, 2))
    with pytest.raises(GeometryError, match="margin"):
        m.bin_to_grid([0, 0, 0], 0.1, (2, 2, 2), margin=-1)


def test_without_degenerate():
    v = np.concatenate([box_mesh([0, 0, 0], [1, 1, 1]).vertices, [[[0, 0, 0], [1, 1, 1], [2, 2, 2]]]])
    assert len(TriangleMesh(v).without_degenerate()) == 12


def _brute_bins(mesh, origin, h, dims, margin):
    lo = mesh.vertices.min(axis=1) - margin
    hi = mesh.vertices.max(axis=1) + margin
    nx, ny, nz = dims
    lists = []
    for iz in range(nz):
        for iy in range(ny):
            for ix in range(nx):
                c_lo = origin + h * np.array([ix, iy, iz])
                c_hi = c_lo + h
                hit = np.all((lo < c_hi) & (hi >= c_lo), axis=1)
                lists.append(np.flatnonzero(hit))
    return lists


@pytest.mark.parametrize("margin", [0.0, 0.07])
def test_bin_to_grid_equals_brute_force(margin):
    rng = np.random.default_rng(5)
    centres = rng.uniform(-0.2, 1.2, (60, 1, 3))  # some triangles outside the grid
    tris = centres + rng.normal(0, 0.15, (60, 3, 3))
    mesh = TriangleMesh(tris)
    origin, h, dims = np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.125, 0.2]), (10, 8, 5)
    start, idx = mesh.bin_to_grid(origin, h, dims, margin)
    assert start.dtype == np.int64 and idx.dtype == np.int32
    assert start.shape == (10 * 8 * 5 + 1,) and start[-1] == idx.size
    brute = _brute_bins(mesh, origin, h, dims, margin)
    for c, expect in enumerate(brute):
        np.testing.assert_array_equal(idx[start[c]:start[c + 1]], expect)
    assert idx.size > 100


def test_binning_finds_every_triangle_a_particle_touches():
    """margin = r: a sphere whose centre lies in cell c can only touch listed triangles."""
    rng = np.random.default_rng(9)
    mesh = box_mesh([0.2, 0.25, 0.3], [0.7, 0.6, 0.55]).rotated([0.5, 0.5, 0.5], [1, 2, 0], 0.4)
    r, h, dims = 0.05, 0.1, (10, 10, 10)
    start, idx = mesh.bin_to_grid([0, 0, 0], h, dims, margin=r)
    pts = rng.uniform(0, 1, (1000, 3))
    hits = 0
    for p in pts:
        ix, iy, iz = np.floor(p / h).astype(int)
        cell = ix + 10 * (iy + 10 * iz)
        listed = set(idx[start[cell]:start[cell + 1]].tolist())
        for t, tri in enumerate(mesh.flat()):
            q = np.array(closest_point_triangle(*p, *tri)[:3])
            if np.linalg.norm(p - q) < r:
                hits += 1
                assert t in listed
    assert hits > 50


def test_empty_mesh_bins():
    start, idx = TriangleMesh(np.zeros((0, 3, 3))).bin_to_grid([0, 0, 0], 1.0, (2, 2, 2))
    assert start.tolist() == [0] * 9 and idx.size == 0
