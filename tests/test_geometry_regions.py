"""Regions: contains at hand-picked points, analytic volume vs Monte Carlo, bounds, algebra."""
import math

import numpy as np
import pytest

from granulab.geometry import (
    BoxRegion, CylinderRegion, FrustumRegion, GeometryError, HalfSpaceRegion, SphereRegion,
    rotation_matrix,
)

ROT = rotation_matrix([0.3, -1.0, 0.5], 0.8)
TILT = ROT @ [0, 0, 1]
O = np.array([0.1, -0.2, 0.3])

REGIONS = {
    "box": BoxRegion([0, 0, 0], [0.3, 0.2, 0.5]),
    "cylinder": CylinderRegion(O, TILT, 0.2, -0.1, 0.3),
    "annulus": CylinderRegion(O, TILT, 0.2, 0.0, 0.3, inner_radius=0.12),
    "frustum": FrustumRegion(O, TILT, 0.25, 0.1, 0.4),
    "cone": FrustumRegion.spray_cone(O, -TILT, math.radians(20.0), 0.5),
    "sphere": SphereRegion(O, 0.15),
}
VOLUMES = {
    "box": 0.3 * 0.2 * 0.5,
    "cylinder": math.pi * 0.2 ** 2 * 0.4,
    "annulus": math.pi * (0.2 ** 2 - 0.12 ** 2) * 0.3,
    "frustum": math.pi * 0.4 * (0.25 ** 2 + 0.25 * 0.1 + 0.1 ** 2) / 3,
    "cone": math.pi * (0.5 * math.tan(math.radians(20.0))) ** 2 * 0.5 / 3,
    "sphere": 4 / 3 * math.pi * 0.15 ** 3,
}


@pytest.mark.parametrize("name", list(REGIONS))
def test_volume_matches_monte_carlo_and_bounds_enclose(name):
    reg = REGIONS[name]
    assert reg.volume() == pytest.approx(VOLUMES[name], rel=1e-14)
    lo, hi = reg.bounds()
    pad = 0.05 * (hi - lo)
    lo_s, hi_s = lo - pad, hi + pad  # sample a slightly larger box: nothing outside bounds
    n = 200_000
    pts = lo_s + (hi_s - lo_s) * np.random.default_rng(11).random((n, 3))
    inside = reg.contains(pts)
    assert inside.dtype == bool and inside.shape == (n,)
    assert np.all((pts[inside] >= lo) & (pts[inside] <= hi))
    box_v = np.prod(hi_s - lo_s)
    f = inside.mean()
    v_mc = f * box_v
    se = box_v * math.sqrt(f * (1 - f) / n)  # binomial standard error
    assert abs(v_mc - VOLUMES[name]) < 4 * se
    # bounds are tight: inside points reach within 3% of the bounds on every side
    span = hi - lo
    assert np.all(pts[inside].min(axis=0) - lo < 0.03 * span)
    assert np.all(hi - pts[inside].max(axis=0) < 0.03 * span)


def test_contains_hand_points():
    cyl = CylinderRegion([0, 0, 0], [0, 0, 1], 1.0, 0.0, 2.0, inner_radius=0.5)
    p = np.array([[0.7, 0, 1], [0.3, 0, 1], [1.0, 0, 2.0], [0.7, 0, 2.01], [0, 0.99, 0.0]])
    assert cyl.contains(p).tolist() == [True, False, True, False, True]
    cone = FrustumRegion.spray_cone([0, 0, 1], [0, 0, -1], math.radians(45.0), 0.5)
    # apex at z = 1 opening downward: radius at depth s is s (tan 45 = 1)
    q = np.array([[0.19, 0, 0.8], [0.21, 0, 0.8], [0, 0, 1.01], [0, 0, 0.49], [0, 0.49, 0.5]])
    assert cone.contains(q).tolist() == [True, False, False, False, True]
    assert SphereRegion([1, 1, 1], 0.5).contains([[1.3, 1.4, 1.0], [1.3, 1.41, 1]]).tolist() == [True, False]
    assert BoxRegion([0, 0, 0], [1, 1, 1]).contains([1.0, 0.5, 0.0]).tolist() == [True]
    lo, hi = CylinderRegion([0, 0, 0], [0, 0, 1], 1.0, -1.0, 2.0).bounds()
    np.testing.assert_allclose(lo, [-1, -1, -1], atol=1e-15)
    np.testing.assert_allclose(hi, [1, 1, 2], atol=1e-15)


def test_region_algebra_and_sampling():
    cyl = CylinderRegion([0, 0, 0], [0, 0, 1], 1.0, 0.0, 2.0)
    above = HalfSpaceRegion([0, 0, 0.5], [0, 0, 1])
    core = CylinderRegion([0, 0, 0], [0, 0, 1], 0.3, 0.0, 2.0)
    gas = (cyl & above) - core
    p = np.array([[0.5, 0, 1.0], [0.5, 0, 0.4], [0.1, 0, 1.0], [1.5, 0, 1.0]])
    assert gas.contains(p).tolist() == [True, False, False, False]
    assert (core | SphereRegion([5, 0, 0], 1)).contains([[5, 0, 0.5]]).tolist() == [True]
    assert (~core).contains([[0.1, 0, 1.0]]).tolist() == [False]
    lo, hi = (cyl & above).bounds()
    np.testing.assert_allclose(lo, [-1, -1, 0.5])
    np.testing.assert_allclose(hi, [1, 1, 2])
    s = gas.sample(5000, np.random.default_rng(0))
    assert s.shape == (5000, 3) and gas.contains(s).all()
    # uniform: mean radius^2 of a uniform annulus 0.3..1 is (1 + 0.09) / 2
    r2 = (s[:, :2] ** 2).sum(axis=1)
    assert r2.mean() == pytest.approx(0.545, abs=4 * r2.std() / math.sqrt(5000))
    with pytest.raises(GeometryError, match="unbounded"):
        above.sample(3)


@pytest.mark.parametrize("make, field", [
    (lambda: CylinderRegion([0, 0, 0], [0, 0, 1], 1.0, 0, 1, inner_radius=1.0), "inner_radius"),
    (lambda: CylinderRegion([0, 0, 0], [0, 0, 1], -1.0, 0, 1), "radius"),
    (lambda: FrustumRegion([0, 0, 0], [0, 0, 1], 0, 0, 1), "r_bottom"),
    (lambda: FrustumRegion.spray_cone([0, 0, 0], [0, 0, 1], math.pi / 2, 1), "half_angle"),
    (lambda: SphereRegion([0, 0, 0], 0), "radius"),
    (lambda: BoxRegion([0, 0, 0], [1, 1, -1]), "hi"),
    (lambda: HalfSpaceRegion([0, 0, 0], [0, 0, 0]), "normal"),
])
def test_region_validation(make, field):
    with pytest.raises(GeometryError, match=field):
        make()


class _Counted:
    """A region that counts the points it was asked about."""

    def __init__(self, region):
        self.region, self.asked = region, 0

    def contains(self, points):
        self.asked += len(points)
        return self.region.contains(points)


def test_combined_regions_test_only_the_points_they_can_still_change():
    # Union / Intersection / Vessel test a later part only on the points whose answer it
    # can change: the booleans of testing every point with every part, fewer tests
    from granulab.geometry.regions import Intersection, Union
    from granulab.geometry.voxelize import Vessel

    pts = np.random.default_rng(3).uniform(-0.4, 0.6, (20000, 3))
    a, b, c = REGIONS["cylinder"], REGIONS["sphere"], REGIONS["box"]
    full = {"union": a.contains(pts) | b.contains(pts) | c.contains(pts),
            "intersection": a.contains(pts) & b.contains(pts) & c.contains(pts),
            "vessel": (a.contains(pts) | c.contains(pts)) & ~b.contains(pts)}
    parts = [_Counted(r) for r in (a, b, c)]
    np.testing.assert_array_equal(Union(*parts).contains(pts), full["union"])
    assert parts[1].asked == np.count_nonzero(~a.contains(pts)) < len(pts)
    parts = [_Counted(r) for r in (a, b, c)]
    np.testing.assert_array_equal(Intersection(*parts).contains(pts), full["intersection"])
    assert parts[2].asked == np.count_nonzero(a.contains(pts) & b.contains(pts))
    fluid, solid = [_Counted(a), _Counted(c)], _Counted(b)
    np.testing.assert_array_equal(Vessel(fluid, combine="union", solids=[solid]).contains(pts), full["vessel"])
    assert solid.asked == np.count_nonzero(a.contains(pts) | c.contains(pts))  # the fluid's points
    nothing = _Counted(c)  # nothing left to change: not called at all
    assert not Intersection(BoxRegion([5, 5, 5], [6, 6, 6]), nothing).contains(pts).any()
    assert nothing.asked == 0
