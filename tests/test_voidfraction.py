"""Void fraction models: volume and momentum conserved, closed-form placements, and the
divided model against the exact sphere-cell overlap (001 eq (3))."""
from __future__ import annotations

import math

import numpy as np
import pytest

from granulab.backend import get_backend
from granulab.coupling.voidfraction import VoidFraction, divided_pieces, divided_sample_offsets

H = 1e-3


def _vf(model, dims=(6, 5, 7)):
    return VoidFraction(get_backend("cpu"), model, lo=[0, 0, 0], h=[H, H, H], dims=dims)


def test_divided_sample_points_are_equal_volume_centroids():
    off = divided_sample_offsets()
    assert off.shape == (29, 3)
    np.testing.assert_allclose(off.mean(axis=0), 0.0, atol=1e-15)  # symmetric: no bias
    r = np.linalg.norm(off, axis=1)
    # shell radii halve each shell's volume: r^3 = mean of the bounding radii cubed
    assert r[1] ** 3 == pytest.approx((1 / 29 + 15 / 29) / 2, rel=1e-12)
    assert r[-1] ** 3 == pytest.approx((15 / 29 + 1) / 2, rel=1e-12)


@pytest.mark.parametrize("model", ["centre", "divided", "smoothed"])
def test_solid_volume_and_momentum_are_conserved(model):
    rng = np.random.default_rng(5)
    n = 300
    x = rng.uniform(0.5e-3, 4.5e-3, (n, 3))
    r = rng.uniform(0.2e-3, 0.45e-3, n)
    vf = _vf(model)
    vf.update(x, r)
    vp = 4 / 3 * np.pi * r ** 3
    assert vf.solid_volume().sum() == pytest.approx(vp.sum(), rel=1e-13)
    f = rng.normal(size=(n, 3))
    src = vf.distribute(f)
    np.testing.assert_allclose(src.sum(axis=0), f.sum(axis=0), rtol=0, atol=1e-12 * np.abs(f).sum())


def test_centre_and_smoothed_placements():
    vf = _vf("centre")
    vf.update(np.array([[2.5e-3, 1.2e-3, 3.9e-3]]), np.array([0.3e-3]))
    sv = vf.solid_volume().reshape(6, 5, 7)  # (x, y, z): C order
    assert sv[2, 1, 3] == pytest.approx(4 / 3 * np.pi * 0.3e-3 ** 3, rel=1e-14)
    vs = _vf("smoothed")
    # on a cell centre: all in that cell; on the face between two centres: half and half
    vs.update(np.array([[2.5e-3, 1.5e-3, 3.5e-3], [1.0e-3, 3.5e-3, 5.5e-3]]), np.array([0.3e-3, 0.3e-3]))
    sv = vs.solid_volume().reshape(6, 5, 7)
    v = 4 / 3 * np.pi * 0.3e-3 ** 3
    assert sv[2, 1, 3] == pytest.approx(v, rel=1e-12)
    assert sv[0, 3, 5] == pytest.approx(v / 2, rel=1e-12) and sv[1, 3, 5] == pytest.approx(v / 2, rel=1e-12)


def test_divided_model_tracks_the_exact_overlap():
    # A particle of radius 0.6 cell straddling the face z = 3 mm, its centre u r above it
    # (u in (0, 1)): the exact volume fraction below is the spherical cap
    # (2 - 3u + u^3)/4.  29 equal-volume points resolve it to a mean error of 0.04 and at
    # most 0.15 (when a ring of 4 points crosses the face), against up to 0.5 for the
    # centre model: asserted over 25 offsets.
    r = 0.6 * H
    errs = {"divided": [], "centre": []}
    for u in np.linspace(0.02, 0.98, 25):
        x = np.array([[2.5e-3, 2.5e-3, 3.0e-3 + u * r]])
        exact = (2 - 3 * u + u ** 3) / 4
        for model in errs:
            vf = _vf(model)
            vf.update(x, np.array([r]))
            sv = vf.solid_volume().reshape(6, 5, 7)
            errs[model].append(abs(sv[2, 2, 2] / sv.sum() - exact))
    assert np.mean(errs["divided"]) < 0.05 and max(errs["divided"]) < 0.15
    assert np.mean(errs["divided"]) < 0.25 * np.mean(errs["centre"])


@pytest.mark.parametrize("r_cells", [0.3, 0.54, 0.9, 1.6])
def test_divided_pieces_merge_the_29_points_per_cell(r_cells):
    # The merged pieces against the 29 points placed one by one (the model as 001 eq (3)
    # states it): the same volume in every cell to round-off, the same interpolated cell
    # field, and S = 8 pieces while the points span under one cell per axis (rho d < h,
    # rho = 0.912), more (at most 29) for particles larger than the cells.
    rng = np.random.default_rng(11)
    n, dims = 200, (6, 5, 7)
    r = np.full(n, r_cells * H)
    x = rng.uniform(0.0, 5e-3, (n, 3))
    vf = _vf("divided", dims)
    vf.update(x, r)
    rho = np.linalg.norm(divided_sample_offsets()[-1])
    assert rho == pytest.approx((0.5 + 15 / 58) ** (1 / 3), rel=1e-14)
    assert vf.cell.shape == (n, divided_pieces(r_cells * H, [H] * 3))
    if 2 * rho * r_cells < 1:
        assert vf.cell.shape[1] == 8
    assert vf.cell.shape[1] <= 29
    pts = x[:, None, :] + r[:, None, None] * divided_sample_offsets()[None]
    ijk = np.clip(np.floor(pts / H).astype(int), 0, np.array(dims) - 1)
    ref_cell = np.ravel_multi_index((ijk[..., 0], ijk[..., 1], ijk[..., 2]), dims)  # (n, 29)
    vp = 4 / 3 * np.pi * r ** 3
    ref = np.bincount(ref_cell.ravel(), weights=np.repeat(vp / 29, 29), minlength=vf.ncell)
    np.testing.assert_allclose(vf.solid_volume(), ref, rtol=1e-13, atol=1e-15 * vp[0])
    assert np.all(vf.weight >= 0) and np.all((vf.weight > 0).sum(axis=1) >= 1)
    np.testing.assert_allclose(vf.weight.sum(axis=1), vp, rtol=1e-14)
    merged = vf.cell.shape[1] < 29
    for i in range(0, n, 37):  # each particle: its pieces are its points' distinct cells
        used = vf.cell[i][vf.weight[i] > 0]
        assert sorted(set(used)) == sorted(set(ref_cell[i]))
        assert not merged or len(set(used)) == len(used)  # merged: one piece per cell
    assert merged == (r_cells < 1.0)  # 1.6 cells: a block of 4^3 cells > 29, unmerged
    f = rng.uniform(-1, 1, vf.ncell)
    interp = (vf.shares() * f[vf.cell]).sum(axis=1)
    np.testing.assert_allclose(interp, f[ref_cell].mean(axis=1), rtol=1e-13, atol=1e-15)


def test_gas_fraction_bounds_and_unknown_model():
    vf = _vf("centre")
    x = np.full((20, 3), 2.5e-3)
    vf.update(x, np.full(20, 0.45e-3))  # 20 spheres in one cell: over-full
    eps = vf.gas_fraction()
    assert eps.min() == pytest.approx(0.2) and eps.max() == 1.0
    with pytest.raises(ValueError, match="allowed: centre, divided, smoothed"):
        _vf("hoomans")
    assert math.isclose(vf.cell_volume, H ** 3)


def _weights_case(be):
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 5e-3, (40, 3))
    r = rng.uniform(0.2e-3, 0.4e-3, 40)
    out = {}
    for m in ("centre", "divided", "smoothed"):
        vf = VoidFraction(be, m, [0, 0, 0], [1e-3] * 3, (6, 5, 7))
        vf.update(x, r)
        out[m] = [np.asarray(be.to_host(vf.cell)).tolist(), np.asarray(be.to_host(vf.weight)).tolist()]
    return out


@pytest.mark.cudasim
def test_weights_kernel_cpu_and_cuda_simulator_agree(on_backends):
    res = dict(zip(("0", "1"), on_backends(_weights_case)))
    for m in ("centre", "divided", "smoothed"):
        assert res["0"][m][0] == res["1"][m][0]
        np.testing.assert_allclose(res["0"][m][1], res["1"][m][1], rtol=1e-12, atol=0)
