"""Open-volume fractions of CFD cells vs analytic volumes (cylinder, cone, frustum, vessel)."""
import math

import numpy as np
import pytest

from granulab.geometry import (
    CylinderRegion, FrustumRegion, GeometryError, HalfSpaceRegion, SphereRegion, Vessel,
    fluid_fraction,
)

R, H = 0.1, 0.2


def _edges(lo, hi, h, shift):
    """Uniform edges of spacing h covering [lo, hi], offset by shift*h (no alignment)."""
    n = int(math.ceil((hi - lo) / h)) + 2
    return lo - h + shift * h + h * np.arange(n + 1)


def _volume(frac, ex, ey, ez):
    return float(np.einsum("ijk,i,j,k->", frac, np.diff(ex), np.diff(ey), np.diff(ez)))


def _grid(h):
    return _edges(-R, R, h, 0.37), _edges(-R, R, h, 0.61), _edges(0.0, H, h, 0.23)


# reference: V = pi R^2 H; cone pi R^2 H / 3; frustum pi H (R^2 + R r + r^2) / 3.
# Cells of h = 2R/24 (~2-3 particle diameters when R ~ 30 d); 8^3 low-discrepancy samples
# per cut cell resolve a cut to ~1/512 of a cell; ~1e3 cut cells of 1/2e4 of the volume
# each give a total error well inside 1% (measured: 1e-4 cylinder, 4e-5 cone, 1e-5 frustum).
@pytest.mark.parametrize("region, exact", [
    (CylinderRegion([0, 0, 0], [0, 0, 1], R, 0.0, H), math.pi * R * R * H),
    (FrustumRegion([0, 0, 0], [0, 0, 1], R, 0.0, H), math.pi * R * R * H / 3),
    (FrustumRegion([0, 0, 0], [0, 0, 1], R, 0.4 * R, H), math.pi * H * R * R * (1 + 0.4 + 0.16) / 3),
])
def test_voxelised_volume_within_one_percent(region, exact):
    ex, ey, ez = _grid(2 * R / 24)
    frac = fluid_fraction(region.contains, ex, ey, ez, samples_per_axis=8)
    assert frac.shape == (ex.size - 1, ey.size - 1, ez.size - 1)
    assert frac.min() >= 0.0 and frac.max() <= 1.0
    err = _volume(frac, ex, ey, ez) / exact - 1.0
    assert abs(err) < 0.01, err
    assert abs(err) < 5e-4  # keeps a regression visible


def test_cells_fully_inside_and_outside_are_exact():
    reg = SphereRegion([0, 0, 0.1], 0.08)
    ex, ey, ez = _grid(0.01)
    frac = fluid_fraction(reg, ex, ey, ez, samples_per_axis=4)
    xc, yc, zc = (0.5 * (e[1:] + e[:-1]) for e in (ex, ey, ez))
    X, Y, Z = np.meshgrid(xc, yc, zc, indexing="ij")
    r = np.sqrt(X ** 2 + Y ** 2 + (Z - 0.1) ** 2)
    half_diag = 0.5 * math.sqrt(3) * 0.01
    assert np.all(frac[r < 0.08 - half_diag] == 1.0)
    assert np.all(frac[r > 0.08 + half_diag] == 0.0)
    cut = (frac > 0) & (frac < 1)
    assert cut.sum() > 100


def test_vessel_cylinder_above_plate_minus_insert():
    col = CylinderRegion([0, 0, 0], [0, 0, 1], R, 0.0, H)
    plate = HalfSpaceRegion([0, 0, 0.05], [0, 0, 1])
    insert = CylinderRegion([0, 0, 0], [0, 0, 1], 0.03, 0.1, 0.15)  # a solid inner body
    vessel = Vessel([col, plate], solids=[insert])
    p = np.array([[0.05, 0, 0.1], [0.05, 0, 0.04], [0.0, 0, 0.12], [0.0, 0, 0.17]])
    assert vessel.contains(p).tolist() == [True, False, False, True]
    ex, ey, ez = _grid(2 * R / 24)
    frac = vessel.fluid_fraction(ex, ey, ez)
    exact = math.pi * R * R * (H - 0.05) - math.pi * 0.03 ** 2 * 0.05
    assert _volume(frac, ex, ey, ez) == pytest.approx(exact, rel=0.01)
    union = Vessel([SphereRegion([0, 0, 0], 0.1), SphereRegion([0.3, 0, 0], 0.1)], combine="union")
    assert union.contains([[0.3, 0, 0.05], [0.15, 0, 0]]).tolist() == [True, False]
    lo, hi = union.bounds()
    np.testing.assert_allclose([lo, hi], [[-0.1, -0.1, -0.1], [0.4, 0.1, 0.1]])


def test_non_uniform_edges_and_refinement_options():
    reg = CylinderRegion([0, 0, 0], [0, 0, 1], R, 0.0, H)
    ex = np.concatenate([np.linspace(-0.12, 0.0, 10), np.linspace(0.0, 0.12, 25)[1:]])
    ey, ez = np.linspace(-0.12, 0.12, 21), np.linspace(-0.01, 0.21, 23)
    exact = math.pi * R * R * H
    for kw in ({}, {"refine_neighbours": True}, {"refine_all": True}):
        v = _volume(fluid_fraction(reg, ex, ey, ez, 5, **kw), ex, ey, ez)
        assert v == pytest.approx(exact, rel=0.01)
    # a thin solid rod between cell corners is missed without refine_all, found with it
    rod = Vessel([CylinderRegion([0, 0, 0], [0, 0, 1], R, 0.0, H)],
                 solids=[CylinderRegion([0.0055, 0.0055, 0], [0, 0, 1], 0.002, -1.0, 1.0)])
    ex2 = ey2 = np.linspace(-0.12, 0.12, 25)  # corners at multiples of 0.01
    ez2 = np.linspace(0.05, 0.08, 4)
    f_fast = fluid_fraction(rod, ex2, ey2, ez2, 8)
    f_all = fluid_fraction(rod, ex2, ey2, ez2, 8, refine_all=True)
    rod_v = math.pi * 0.002 ** 2 * 0.03  # over the z range of the grid
    # the rod covers 12.6 % of one cell's cross-section: ~65 of 512 samples per cell
    assert _volume(f_fast - f_all, ex2, ey2, ez2) == pytest.approx(rod_v, rel=0.05)


def test_bad_arguments():
    reg = SphereRegion([0, 0, 0], 1)
    e = np.linspace(-1, 1, 5)
    with pytest.raises(GeometryError, match="x_edges"):
        fluid_fraction(reg, e[::-1], e, e)
    with pytest.raises(GeometryError, match="samples_per_axis"):
        fluid_fraction(reg, e, e, e, samples_per_axis=0)
    with pytest.raises(GeometryError, match="combine"):
        Vessel([reg], combine="xor")
    with pytest.raises(GeometryError, match="geometry must be"):
        fluid_fraction(3.0, e, e, e)
