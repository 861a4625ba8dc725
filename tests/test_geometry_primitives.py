"""Primitive dataclasses: validation messages, packed parameter rows, transforms."""
import math

import numpy as np
import pytest

from granulab.errors import CaseError
from granulab.geometry import (
    BOX, CYLINDER, DISK, FRUSTUM, PLANE, SIDE_BOTH, SIDE_INSIDE, SIDE_OUTSIDE, WALL_PARAM_LEN, Box, Cylinder,
    Disk, Frustum, GeometryError, Plane, pack_walls, rotation_matrix,
)


def test_param_rows_follow_documented_layout():
    types, rows = pack_walls([
        Plane([1, 2, 3], [0, 0, 2]),
        Cylinder([0, 0, 0], [0, 3, 0], 0.5, -1.0, 2.0, "outside"),
        Frustum([0, 0, 1], [0, 0, 1], 0.4, 0.1, 0.3, "both"),
        Disk([0, 0, 0.2], [1, 0, 0], 0.3, 0.1),
        Box([0, 0, 0], [1, 2, 3], "inside"),
    ])
    assert types.dtype == np.int32 and types.tolist() == [PLANE, CYLINDER, FRUSTUM, DISK, BOX]
    assert rows.shape == (5, WALL_PARAM_LEN) and rows.dtype == np.float64
    np.testing.assert_array_equal(rows[0, :6], [1, 2, 3, 0, 0, 1])  # normal normalised
    np.testing.assert_array_equal(rows[1, :10], [0, 0, 0, 0, 1, 0, 0.5, -1.0, 2.0, SIDE_OUTSIDE])
    np.testing.assert_array_equal(rows[2, :10], [0, 0, 1, 0, 0, 1, 0.4, 0.1, 0.3, SIDE_BOTH])
    np.testing.assert_array_equal(rows[3, :8], [0, 0, 0.2, 1, 0, 0, 0.3, 0.1])
    np.testing.assert_array_equal(rows[4, :6], [0, 0, 0, 1, 2, 3])
    assert rows[4, 9] == SIDE_INSIDE
    np.testing.assert_array_equal(rows[:, 15], types)  # type code echoed in column 15
    np.testing.assert_array_equal(rows[:, 10:15], 0.0)


@pytest.mark.parametrize("make, field", [
    (lambda: Cylinder([0, 0, 0], [0, 0, 1], 0.0, 0, 1), "Cylinder.radius"),
    (lambda: Cylinder([0, 0, 0], [0, 0, 1], -1.0, 0, 1), "Cylinder.radius"),
    (lambda: Cylinder([0, 0, 0], [0, 0, 0], 1.0, 0, 1), "Cylinder.axis_dir"),
    (lambda: Cylinder([0, 0, 0], [0, 0, 1], 1.0, 1, 1), "Cylinder.z_max"),
    (lambda: Cylinder([0, 0, 0], [0, 0, 1], 1.0, 0, 1, "sideways"), "Cylinder.side"),
    (lambda: Plane([0, 0, 0], [0, 0, 0]), "Plane.normal"),
    (lambda: Plane([0, 0], [0, 0, 1]), "Plane.point"),
    (lambda: Plane([0, 0, np.nan], [0, 0, 1]), "Plane.point"),
    (lambda: Frustum([0, 0, 0], [0, 0, 1], 0.0, 0.0, 1.0), "Frustum.r_bottom"),
    (lambda: Frustum([0, 0, 0], [0, 0, 1], 1.0, -0.1, 1.0), "Frustum.r_top"),
    (lambda: Frustum([0, 0, 0], [0, 0, 1], 1.0, 0.5, 0.0), "Frustum.height"),
    (lambda: Disk([0, 0, 0], [0, 0, 1], 0.0), "Disk.radius"),
    (lambda: Disk([0, 0, 0], [0, 0, 1], 1.0, 1.0), "Disk.inner_radius"),
    (lambda: Box([0, 0, 0], [1, 0, 1]), "Box.hi"),
    (lambda: Box([0, 0, 0], [1, 1, 1], "both"), "Box.side"),
])
def test_bad_input_names_field_and_range(make, field):
    with pytest.raises(GeometryError, match=field.replace(".", r"\.")) as info:
        make()
    assert isinstance(info.value, ValueError) and isinstance(info.value, CaseError)


def test_range_is_in_message():
    with pytest.raises(GeometryError, match=r"radius = 0\.0 is outside the allowed range \(0\.0, inf\]"):
        Cylinder([0, 0, 0], [0, 0, 1], 0.0, 0, 1)


def test_frustum_half_angle():
    f = Frustum([0, 0, 0], [0, 0, 1], math.tan(math.radians(30.0)) * 2.0, 0.0, 2.0)
    assert f.half_angle == pytest.approx(math.radians(30.0), rel=1e-14)


def test_box_to_planes_inward_normals_and_outside_refused():
    planes = Box([0, 1, 2], [3, 4, 5]).to_planes()
    normals = np.array([p.normal for p in planes])
    points = np.array([p.point for p in planes])
    np.testing.assert_array_equal(normals, [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0],
                                            [0, 0, 1], [0, 0, -1]])
    np.testing.assert_array_equal(points[0::2], [[0, 1, 2]] * 3)
    np.testing.assert_array_equal(points[1::2], [[3, 4, 5]] * 3)
    with pytest.raises(GeometryError, match="side='inside'"):
        Box([0, 0, 0], [1, 1, 1], "outside").to_planes()


def test_translated_returns_new_shifted_primitive():
    dv = np.array([0.1, -0.2, 0.3])
    c = Cylinder([1, 1, 1], [0, 0, 1], 0.5, 0, 1, "outside")
    c2 = c.translated(dv)
    np.testing.assert_allclose(c2.axis_point, [1.1, 0.8, 1.3], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(c.axis_point, [1, 1, 1])
    assert c2.side == "outside" and c2.radius == 0.5
    b = Box([0, 0, 0], [1, 1, 1]).translated(dv)
    np.testing.assert_allclose(b.hi - b.lo, [1, 1, 1], atol=1e-15)
    for p in (Plane([0, 0, 0], [0, 0, 1]), Frustum([0, 0, 0], [0, 0, 1], 1, 0, 1),
              Disk([0, 0, 0], [0, 0, 1], 1)):
        np.testing.assert_allclose(p.translated(dv).to_params()[:3], p.to_params()[:3] + dv, atol=1e-15)


def test_rotation_matrix_quarter_turn():
    r = rotation_matrix([0, 0, 2], math.pi / 2)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
