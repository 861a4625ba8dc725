"""Geometric spray zones (issue 6 item 1a): shapes that the kernels can test a point against.

A zone is a polygon in a two-dimensional section, swept into three dimensions:

* ``revolved``: the polygon lies in the (r, s) half-plane, r >= 0 the distance from the
  axis and s the coordinate along it, and is revolved about the axis.  A spray cone with
  its apex at the nozzle is the triangle (0, 0), (L tan(theta), L), (0, L); a frustum, a
  cylinder, an annulus and the simplified spray-zone sub-geometry of seed 004 Fig. 8
  (straight lines between characteristic corner points) are polygons too.
* ``extruded``: the polygon lies in the (u, s) plane spanned by ``e1`` and the axis, and
  is extruded along e2 = axis x e1 between w_lo and w_hi: pseudo-2D beds (seed 004
  §2.2.2) and boxes.

The zone is packed into one float64 row (:data:`ZONE_PARAM_LEN`) for the kernels;
:func:`zone_contains` is the one point test, used on the device and, vectorised the same
way, on the host (:meth:`SprayZone.contains`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..backend.launcher import physics
from ..geometry.validation import GeometryError

REVOLVED, EXTRUDED = 0, 1
MAX_VERTICES = 24
P_MODE, P_ORIGIN, P_AXIS, P_E1, P_WLO, P_WHI, P_NV, P_VERT = 0, 1, 4, 7, 10, 11, 12, 13
ZONE_PARAM_LEN = P_VERT + 2 * MAX_VERTICES


def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not (math.isfinite(n) and n > 0.0):
        raise GeometryError(f"spray zone {what} = {v.tolist()} must be a non-zero vector")
    return v / n


@dataclass
class SprayZone:
    """A revolved or extruded polygon (see module docstring).

    origin (3,) [m]: where s = 0 (and the axis passes); axis (3,): unit direction of s;
    vertices (n, 2) [m]: (r, s) or (u, s); e1 (3,): unit, normal to axis (extruded only);
    w_lo, w_hi [m]: extent along axis x e1 (extruded only).
    """

    mode: int
    origin: np.ndarray
    axis: np.ndarray
    vertices: np.ndarray
    e1: np.ndarray | None = None
    w_lo: float = -math.inf
    w_hi: float = math.inf
    name: str = "spray_zone"

    def __post_init__(self):
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        self.axis = _unit(self.axis, "axis")
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or not 3 <= len(v) <= MAX_VERTICES:
            raise GeometryError(f"spray zone polygon needs 3..{MAX_VERTICES} (a, s) vertices, "
                                f"got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise GeometryError("spray zone polygon vertices must be finite")
        if self.mode == REVOLVED and np.any(v[:, 0] < 0.0):
            raise GeometryError("a revolved spray zone's polygon needs r >= 0 at every vertex")
        self.vertices = v
        if self.mode == EXTRUDED:
            e1 = _unit(self.e1 if self.e1 is not None else [1.0, 0.0, 0.0], "e1")
            e1 = e1 - (e1 @ self.axis) * self.axis
            self.e1 = _unit(e1, "e1 (normal to the axis)")
            if not self.w_hi > self.w_lo:
                raise GeometryError(f"spray zone w_hi = {self.w_hi} must exceed w_lo = {self.w_lo}")
        if abs(self.polygon_area()) <= 0.0:
            raise GeometryError("spray zone polygon has zero area")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def cone(cls, apex, direction, half_angle: float, length: float, name: str = "spray_zone"):
        """Solid cone, apex at the nozzle ``apex`` [m], opening along ``direction`` with
        ``half_angle`` [rad] in (0, pi/2) over ``length`` [m]."""
        if not 0.0 < half_angle < 0.5 * math.pi or not length > 0.0:
            raise GeometryError(f"spray cone half_angle = {half_angle} rad must lie in (0, pi/2) "
                                f"and length = {length} m be > 0")
        R = length * math.tan(half_angle)
        return cls(REVOLVED, apex, direction, [[0.0, 0.0], [R, length], [0.0, length]], name=name)

    @classmethod
    def frustum(cls, origin, direction, r0: float, r1: float, length: float, name: str = "spray_zone"):
        """Truncated cone: radius r0 at s = 0, r1 at s = length [m]."""
        return cls(REVOLVED, origin, direction, [[0.0, 0.0], [r0, 0.0], [r1, length], [0.0, length]],
                   name=name)

    @classmethod
    def from_region(cls, region) -> "SprayZone":
        """The zone of a geometry region: FrustumRegion, CylinderRegion (annulus too), BoxRegion."""
        from ..geometry.regions import BoxRegion, CylinderRegion, FrustumRegion

        name = getattr(region, "name", "") or "spray_zone"
        if isinstance(region, FrustumRegion):
            return cls.frustum(region.axis_point, region.axis_dir, region.r_bottom, region.r_top,
                               region.height, name=name)
        if isinstance(region, CylinderRegion):
            ri, ro, z0, z1 = region.inner_radius, region.radius, region.z_min, region.z_max
            return cls(REVOLVED, region.axis_point, region.axis_dir,
                       [[ri, z0], [ro, z0], [ro, z1], [ri, z1]], name=name)
        if isinstance(region, BoxRegion):
            lo, hi = np.asarray(region.lo, float), np.asarray(region.hi, float)
            return cls(EXTRUDED, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0],
                       [[lo[0], lo[2]], [hi[0], lo[2]], [hi[0], hi[2]], [lo[0], hi[2]]],
                       e1=[1.0, 0.0, 0.0], w_lo=float(lo[1]), w_hi=float(hi[1]), name=name)
        raise GeometryError(f"region {name!r} ({type(region).__name__}) cannot be a spray zone; "
                            "allowed: frustum/cone, cylinder, box regions, or a polygon zone")

    # ------------------------------------------------------------------ geometry
    def polygon_area(self) -> float:
        """Signed area of the section polygon [m^2] (shoelace)."""
        a, s = self.vertices[:, 0], self.vertices[:, 1]
        return 0.5 * float(np.sum(a * np.roll(s, -1) - np.roll(a, -1) * s))

    def volume(self) -> float:
        """Zone volume [m^3]: revolved, Pappus: 2 pi r_c A (r_c the section's centroid
        radius); extruded: A (w_hi - w_lo)."""
        a, s = self.vertices[:, 0], self.vertices[:, 1]
        cross = a * np.roll(s, -1) - np.roll(a, -1) * s
        A = 0.5 * float(np.sum(cross))
        if self.mode == EXTRUDED:
            return abs(A) * (self.w_hi - self.w_lo)
        r_c = float(np.sum((a + np.roll(a, -1)) * cross)) / (6.0 * A)
        return abs(2.0 * math.pi * r_c * A)

    def length(self) -> float:
        """Extent along the axis [m] (the characteristic spray-zone length)."""
        return float(np.ptp(self.vertices[:, 1]))

    def to_params(self) -> np.ndarray:
        """The packed row (ZONE_PARAM_LEN,) for :func:`zone_contains`."""
        p = np.zeros(ZONE_PARAM_LEN)
        p[P_MODE] = self.mode
        p[P_ORIGIN:P_ORIGIN + 3] = self.origin
        p[P_AXIS:P_AXIS + 3] = self.axis
        if self.mode == EXTRUDED:
            p[P_E1:P_E1 + 3] = self.e1
            p[P_WLO], p[P_WHI] = self.w_lo, self.w_hi
        p[P_NV] = len(self.vertices)
        p[P_VERT:P_VERT + 2 * len(self.vertices)] = self.vertices.reshape(-1)
        return p

    def section_coordinates(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a, s, w) of points (n, 3): section coordinates and the extrusion coordinate
        (w = 0 for a revolved zone)."""
        d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.origin
        s = d @ self.axis
        if self.mode == REVOLVED:
            a = np.sqrt(np.maximum(np.einsum("ij,ij->i", d, d) - s * s, 0.0))
            return a, s, np.zeros_like(s)
        return d @ self.e1, s, d @ np.cross(self.axis, self.e1)

    def contains(self, points) -> np.ndarray:
        """points (n, 3) [m] -> bool (n,): the test of :func:`zone_contains`, vectorised."""
        a, s, w = self.section_coordinates(points)
        inside = np.zeros(a.shape, dtype=bool)
        v = self.vertices
        for k in range(len(v)):
            ak, sk = v[k]
            aj, sj = v[k - 1]
            crosses = (sk > s) != (sj > s)
            with np.errstate(divide="ignore", invalid="ignore"):
                at = ak + (s - sk) * (aj - ak) / (sj - sk)
            inside ^= crosses & (a < at)
        if self.mode == EXTRUDED:
            inside &= (w >= self.w_lo) & (w <= self.w_hi)
        return inside


@physics
def zone_contains(zp, px, py, pz):
    """True when the point (px, py, pz) [m] lies inside the zone packed in ``zp``
    (ZONE_PARAM_LEN,): crossing-number test of the section polygon (an edge counts when
    it straddles s, half-open in s, and lies at larger a)."""
    dx = px - zp[1]
    dy = py - zp[2]
    dz = pz - zp[3]
    s = dx * zp[4] + dy * zp[5] + dz * zp[6]
    if zp[0] < 0.5:
        a2 = dx * dx + dy * dy + dz * dz - s * s
        a = math.sqrt(a2) if a2 > 0.0 else 0.0
    else:
        a = dx * zp[7] + dy * zp[8] + dz * zp[9]
        # e2 = axis x e1
        e2x = zp[5] * zp[9] - zp[6] * zp[8]
        e2y = zp[6] * zp[7] - zp[4] * zp[9]
        e2z = zp[4] * zp[8] - zp[5] * zp[7]
        w = dx * e2x + dy * e2y + dz * e2z
        if w < zp[10] or w > zp[11]:
            return False
    n = int(zp[12])
    inside = False
    j = n - 1
    for k in range(n):
        ak = zp[13 + 2 * k]
        sk = zp[14 + 2 * k]
        aj = zp[13 + 2 * j]
        sj = zp[14 + 2 * j]
        if (sk > s) != (sj > s):
            at = ak + (s - sk) * (aj - ak) / (sj - sk)
            if a < at:
                inside = not inside
        j = k
    return inside
