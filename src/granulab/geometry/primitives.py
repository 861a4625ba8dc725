"""Analytic wall primitives and their packed parameter rows (DESIGN.md principle 5).

Each primitive packs into one float64 row of length :data:`WALL_PARAM_LEN` so that all
analytic walls of an apparatus live in one array ``walls (n_walls, WALL_PARAM_LEN)``
next to an int array of :attr:`type_code` s; the kernels evaluate them with
:func:`granulab.geometry.wall_distance.wall_contact`.

Row layout (columns; unused columns are 0)::

    type        0..2          3..5          6          7            8        9     15
    PLANE       point         unit normal   -          -            -        -     code
    CYLINDER    axis point    unit axis     radius     z_min        z_max    side  code
    FRUSTUM     axis point    unit axis     r_bottom   r_top        height   side  code
    DISK        centre        unit normal   radius     inner_radius -        -     code
    BOX         lo            hi            -          -            -        side  code

``side`` is stored as :data:`SIDE_INSIDE` (-1.0: particles are kept inside the surface),
:data:`SIDE_OUTSIDE` (+1.0: particles stay outside) or :data:`SIDE_BOTH` (0.0: a thin
two-sided shell such as a Wurster draft tube, particles on either side; cylinder and
frustum only).  Column 15 repeats the type code
(for humans reading a dump; kernels take the type from the int array).

Conventions: SI units [m]; a cylinder's / frustum's axial coordinate ``z`` is measured
along the unit axis from the axis point; a frustum has radius ``r_bottom`` at z = 0 and
``r_top`` at z = height (a cone when one of them is 0).  A plane is one-sided: particles
live on the side its normal points to.  A disk (annulus) is a thin two-sided plate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .validation import GeometryError, as_float, as_point, as_side, as_unit_vector

WALL_PARAM_LEN = 16

PLANE = 0
CYLINDER = 1
FRUSTUM = 2
DISK = 3
BOX = 4
TYPE_NAMES = {PLANE: "plane", CYLINDER: "cylinder", FRUSTUM: "frustum", DISK: "disk", BOX: "box"}

SIDE_INSIDE = -1.0
SIDE_OUTSIDE = 1.0
SIDE_BOTH = 0.0

# column indices
P_POINT = 0
P_DIR = 3
P_R0 = 6
P_R1 = 7
P_R2 = 8
P_SIDE = 9
P_TYPE = 15


def _side_value(side: str) -> float:
    return {"inside": SIDE_INSIDE, "outside": SIDE_OUTSIDE, "both": SIDE_BOTH}[side]


def rotation_matrix(axis_dir, angle: float) -> np.ndarray:
    """Right-handed rotation by ``angle`` [rad] about the unit vector ``axis_dir`` (Rodrigues)."""
    k = as_unit_vector(axis_dir, "axis_dir", "rotation")
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


class _Primitive:
    type_code: int = -1

    def _row(self) -> np.ndarray:
        row = np.zeros(WALL_PARAM_LEN, dtype=np.float64)
        row[P_TYPE] = float(self.type_code)
        return row


@dataclass(frozen=True, eq=False)
class Plane(_Primitive):
    """Infinite plane through ``point`` [m]; particles live on the side ``normal`` points to.

    A particle centre behind the plane gives an overlap larger than its radius (it is
    pushed back), never a flipped normal.
    """

    point: np.ndarray
    normal: np.ndarray
    type_code = PLANE

    def __post_init__(self):
        object.__setattr__(self, "point", as_point(self.point, "point", "Plane"))
        object.__setattr__(self, "normal", as_unit_vector(self.normal, "normal", "Plane"))

    def to_params(self) -> np.ndarray:
        row = self._row()
        row[0:3] = self.point
        row[3:6] = self.normal
        return row

    def translated(self, dv) -> Plane:
        return Plane(self.point + as_point(dv, "dv", "Plane.translated"), self.normal)


@dataclass(frozen=True, eq=False)
class Cylinder(_Primitive):
    """Finite circular cylinder surface (a tube, open at both ends).

    Fields: ``axis_point`` (3,) [m], ``axis_dir`` (3,) (normalised), ``radius`` > 0 [m],
    ``z_min`` < ``z_max`` [m] along the axis from ``axis_point``, ``side`` 'inside'
    (particles inside the tube, e.g. a vessel wall), 'outside' (e.g. a solid column) or
    'both' (a thin tube with particles on both sides, e.g. a Wurster draft tube).
    Contact: the lateral surface between z_min and z_max (signed distance for 'inside' /
    'outside', so a centre that crossed it is pushed back; unsigned for 'both') plus the
    two rim circles at the ends (edge contact).
    """

    axis_point: np.ndarray
    axis_dir: np.ndarray
    radius: float
    z_min: float
    z_max: float
    side: str = "inside"
    type_code = CYLINDER

    def __post_init__(self):
        o = "Cylinder"
        object.__setattr__(self, "axis_point", as_point(self.axis_point, "axis_point", o))
        object.__setattr__(self, "axis_dir", as_unit_vector(self.axis_dir, "axis_dir", o))
        object.__setattr__(self, "radius", as_float(self.radius, "radius", o, low=0.0, low_open=True))
        object.__setattr__(self, "z_min", as_float(self.z_min, "z_min", o))
        object.__setattr__(self, "z_max", as_float(self.z_max, "z_max", o, low=self.z_min, low_open=True))
        object.__setattr__(self, "side", as_side(self.side, o))

    def to_params(self) -> np.ndarray:
        row = self._row()
        row[0:3] = self.axis_point
        row[3:6] = self.axis_dir
        row[P_R0], row[P_R1], row[P_R2] = self.radius, self.z_min, self.z_max
        row[P_SIDE] = _side_value(self.side)
        return row

    def translated(self, dv) -> Cylinder:
        dv = as_point(dv, "dv", "Cylinder.translated")
        return Cylinder(self.axis_point + dv, self.axis_dir, self.radius, self.z_min,
                        self.z_max, self.side)


@dataclass(frozen=True, eq=False)
class Frustum(_Primitive):
    """Lateral surface of a truncated cone (a cone when ``r_bottom`` or ``r_top`` is 0).

    Fields: ``axis_point`` (3,) [m] = centre of the bottom circle, ``axis_dir`` (3,)
    (normalised), ``r_bottom`` >= 0 at z = 0, ``r_top`` >= 0 at z = ``height`` > 0 [m],
    ``side`` 'inside' | 'outside' | 'both' (as for :class:`Cylinder`).  Contact: lateral
    surface plus the two rim circles (edge contact; the apex for a cone).  The half angle is
    atan(|r_top - r_bottom| / height).
    """

    axis_point: np.ndarray
    axis_dir: np.ndarray
    r_bottom: float
    r_top: float
    height: float
    side: str = "inside"
    type_code = FRUSTUM

    def __post_init__(self):
        o = "Frustum"
        object.__setattr__(self, "axis_point", as_point(self.axis_point, "axis_point", o))
        object.__setattr__(self, "axis_dir", as_unit_vector(self.axis_dir, "axis_dir", o))
        object.__setattr__(self, "r_bottom", as_float(self.r_bottom, "r_bottom", o, low=0.0))
        object.__setattr__(self, "r_top", as_float(self.r_top, "r_top", o, low=0.0))
        object.__setattr__(self, "height", as_float(self.height, "height", o, low=0.0, low_open=True))
        object.__setattr__(self, "side", as_side(self.side, o))
        if self.r_bottom == 0.0 and self.r_top == 0.0:
            raise GeometryError("Frustum.r_bottom and Frustum.r_top are both 0; "
                                "at least one must be > 0 [m]")

    @property
    def half_angle(self) -> float:
        """Angle between the surface and the axis [rad]."""
        return math.atan2(abs(self.r_top - self.r_bottom), self.height)

    def to_params(self) -> np.ndarray:
        row = self._row()
        row[0:3] = self.axis_point
        row[3:6] = self.axis_dir
        row[P_R0], row[P_R1], row[P_R2] = self.r_bottom, self.r_top, self.height
        row[P_SIDE] = _side_value(self.side)
        return row

    def translated(self, dv) -> Frustum:
        dv = as_point(dv, "dv", "Frustum.translated")
        return Frustum(self.axis_point + dv, self.axis_dir, self.r_bottom, self.r_top,
                       self.height, self.side)


@dataclass(frozen=True, eq=False)
class Disk(_Primitive):
    """Flat annulus (a thin two-sided plate): ``center`` (3,) [m], ``normal`` (3,),
    ``radius`` > 0 [m], ``inner_radius`` in [0, radius) [m].

    Contact: the flat faces (normal = ±normal, whichever side the particle is on) and the
    outer/inner rim circles (edge contact when the particle's projection lies beyond
    ``radius`` or inside ``inner_radius``).
    """

    center: np.ndarray
    normal: np.ndarray
    radius: float
    inner_radius: float = 0.0
    type_code = DISK

    def __post_init__(self):
        o = "Disk"
        object.__setattr__(self, "center", as_point(self.center, "center", o))
        object.__setattr__(self, "normal", as_unit_vector(self.normal, "normal", o))
        object.__setattr__(self, "radius", as_float(self.radius, "radius", o, low=0.0, low_open=True))
        object.__setattr__(self, "inner_radius", as_float(self.inner_radius, "inner_radius", o,
                                                          low=0.0, high=self.radius, high_open=True))

    def to_params(self) -> np.ndarray:
        row = self._row()
        row[0:3] = self.center
        row[3:6] = self.normal
        row[P_R0], row[P_R1] = self.radius, self.inner_radius
        return row

    def translated(self, dv) -> Disk:
        dv = as_point(dv, "dv", "Disk.translated")
        return Disk(self.center + dv, self.normal, self.radius, self.inner_radius)


@dataclass(frozen=True, eq=False)
class Box(_Primitive):
    """Axis-aligned box ``lo`` < ``hi`` (3,) [m].

    ``side='inside'``: particles are kept inside (six faces).  Pack it as six planes with
    :meth:`to_planes` (one wall row per face, so a particle in a corner touches three),
    or as one BOX row and loop ``face`` over 0..5 with
    :func:`~granulab.geometry.wall_distance.box_face_contact`.
    ``side='outside'``: a solid obstacle; one BOX row, contact with the closest point of
    its surface (faces, edges and corners).
    """

    lo: np.ndarray
    hi: np.ndarray
    side: str = "inside"
    type_code = BOX

    def __post_init__(self):
        o = "Box"
        object.__setattr__(self, "lo", as_point(self.lo, "lo", o))
        object.__setattr__(self, "hi", as_point(self.hi, "hi", o))
        object.__setattr__(self, "side", as_side(self.side, o, ("inside", "outside")))
        if not np.all(self.hi > self.lo):
            raise GeometryError(f"Box.hi = {self.hi.tolist()} must exceed Box.lo = "
                                f"{self.lo.tolist()} in every component")

    def to_params(self) -> np.ndarray:
        row = self._row()
        row[0:3] = self.lo
        row[3:6] = self.hi
        row[P_SIDE] = _side_value(self.side)
        return row

    def to_planes(self) -> list[Plane]:
        """The six faces of an inside box as planes with inward normals, ordered
        x=lo, x=hi, y=lo, y=hi, z=lo, z=hi (the ``face`` index of box_face_contact)."""
        if self.side != "inside":
            raise GeometryError("Box.to_planes() needs side='inside'; an outside box (solid "
                                "obstacle) is one BOX wall row, not six infinite planes")
        planes = []
        for axis in range(3):
            n = np.zeros(3)
            n[axis] = 1.0
            planes.append(Plane(self.lo.copy(), n))
            planes.append(Plane(self.hi.copy(), -n))
        return planes

    def translated(self, dv) -> Box:
        dv = as_point(dv, "dv", "Box.translated")
        return Box(self.lo + dv, self.hi + dv, self.side)


Primitive = Plane | Cylinder | Frustum | Disk | Box


def pack_walls(primitives) -> tuple[np.ndarray, np.ndarray]:
    """Pack primitives into ``(types (n,) int32, params (n, WALL_PARAM_LEN) float64)``.

    Inside boxes are packed as one BOX row each (use :meth:`Box.to_planes` first to get
    one row per face for kernels that call :func:`wall_contact` once per row).
    """
    prims = list(primitives)
    types = np.array([p.type_code for p in prims], dtype=np.int32).reshape(len(prims))
    params = np.zeros((len(prims), WALL_PARAM_LEN), dtype=np.float64)
    for k, p in enumerate(prims):
        params[k] = p.to_params()
    return types, params
