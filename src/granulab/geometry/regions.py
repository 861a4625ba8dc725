"""Named regions: insertion zones, inlet patches, spray zones, compartments, vessels.

Host-side, vectorised NumPy.  Every region has ``contains(points (n, 3)) -> bool (n,)``
(closed: boundary points count as inside), ``bounds() -> (lo (3,), hi (3,))`` [m] (an
axis-aligned box enclosing it; +-inf for unbounded ones) and ``sample(n, rng)``
(uniform points, by rejection in the bounds).  The finite primitives also have an
analytic ``volume()`` [m^3].  Regions combine with ``a & b`` (intersection), ``a | b``
(union), ``a - b`` (difference) and ``~a`` (complement), e.g. the gas volume of a
Wurster coater is ``CylinderRegion(...) & HalfSpaceRegion(plate point, up)``.
"""
from __future__ import annotations

import math

import numpy as np

from .validation import GeometryError, as_float, as_point, as_unit_vector


def _points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1 and p.shape == (3,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise GeometryError(f"region points must have shape (n, 3), got {p.shape}")
    return p


class Region:
    """Base class: set operators and uniform sampling (subclasses: contains, bounds)."""

    name: str = ""

    def contains(self, points) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __and__(self, other: Region) -> Intersection:
        return Intersection(self, other)

    def __or__(self, other: Region) -> Union:
        return Union(self, other)

    def __sub__(self, other: Region) -> Intersection:
        return Intersection(self, Complement(other))

    def __invert__(self) -> Complement:
        return Complement(self)

    def sample(self, n: int, rng: np.random.Generator | None = None, max_rounds: int = 1000) -> np.ndarray:
        """``n`` points (n, 3) [m] uniformly distributed in the region (rejection sampling)."""
        rng = np.random.default_rng() if rng is None else rng
        lo, hi = self.bounds()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise GeometryError(f"region {self.name or type(self).__name__} is unbounded; cannot sample it")
        out = []
        have = 0
        for _ in range(max_rounds):
            cand = lo + (hi - lo) * rng.random((max(64, 2 * (n - have)), 3))
            cand = cand[self.contains(cand)]
            out.append(cand)
            have += cand.shape[0]
            if have >= n:
                return np.concatenate(out)[:n]
        raise GeometryError(f"region {self.name or type(self).__name__}: found only {have} of {n} "
                            "sample points; is it (nearly) empty?")


class BoxRegion(Region):
    """Axis-aligned box lo <= p <= hi [m]."""

    def __init__(self, lo, hi, name: str = ""):
        self.lo = as_point(lo, "lo", "BoxRegion")
        self.hi = as_point(hi, "hi", "BoxRegion")
        if not np.all(self.hi > self.lo):
            raise GeometryError(f"BoxRegion.hi = {self.hi.tolist()} must exceed "
                                f"BoxRegion.lo = {self.lo.tolist()} in every component")
        self.name = name

    def contains(self, points) -> np.ndarray:
        p = _points(points)
        return np.all((p >= self.lo) & (p <= self.hi), axis=1)

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def volume(self) -> float:
        return float(np.prod(self.hi - self.lo))


def combine_tests(points: np.ndarray, inside: np.ndarray, region, op: str) -> None:
    """Update ``inside`` (n,) bool in place with ``region``'s test of ``points`` (n, 3):
    ``op`` "or" (a union), "and" (an intersection) or "and not" (a solid removed).  Only
    the points whose answer the test can still change are tested (not yet inside for
    "or", still inside for the others): the same booleans as testing every point, fewer
    tests (a seed-size lattice fill tests 48 points per site; CI time and case builds)."""
    if op not in ("or", "and", "and not"):
        raise ValueError(f"combine_tests: op = {op!r}; allowed 'or', 'and', 'and not'")
    todo = np.flatnonzero(~inside if op == "or" else inside)
    if todo.size == 0:
        return
    every = todo.size == inside.size  # every point open: no gather, no scatter
    got = np.asarray(region.contains(points if every else points[todo]), dtype=bool)
    if op == "and not":
        got = ~got
    # a point tested had inside False ("or") or True (the others): its answer is got
    if every:
        inside[...] = got
    else:
        inside[todo] = got


def _axial_radial(points, origin, axis):
    """Axial coordinate z (n,) and squared distance from the axis rho^2 (n,)."""
    v = _points(points) - origin
    z = v @ axis
    rho2 = np.maximum(np.einsum("ij,ij->i", v, v) - z * z, 0.0)
    return z, rho2


def _disc_extent(axis, r):
    """Half extents (3,) of the bounding box of a disc of radius r with unit normal axis."""
    return r * np.sqrt(np.maximum(0.0, 1.0 - axis * axis))


class CylinderRegion(Region):
    """z_min <= z <= z_max, inner_radius <= rho <= radius around the axis (an annulus
    when inner_radius > 0, e.g. the up-bed / down-bed compartments of a Wurster coater)."""

    def __init__(self, axis_point, axis_dir, radius, z_min, z_max, inner_radius=0.0, name: str = ""):
        o = "CylinderRegion"
        self.axis_point = as_point(axis_point, "axis_point", o)
        self.axis_dir = as_unit_vector(axis_dir, "axis_dir", o)
        self.radius = as_float(radius, "radius", o, low=0.0, low_open=True)
        self.z_min = as_float(z_min, "z_min", o)
        self.z_max = as_float(z_max, "z_max", o, low=self.z_min, low_open=True)
        self.inner_radius = as_float(inner_radius, "inner_radius", o, low=0.0, high=self.radius,
                                     high_open=True)
        self.name = name

    def contains(self, points) -> np.ndarray:
        z, rho2 = _axial_radial(points, self.axis_point, self.axis_dir)
        return ((z >= self.z_min) & (z <= self.z_max) & (rho2 <= self.radius ** 2)
                & (rho2 >= self.inner_radius ** 2))

    def bounds(self):
        c0 = self.axis_point + self.z_min * self.axis_dir
        c1 = self.axis_point + self.z_max * self.axis_dir
        e = _disc_extent(self.axis_dir, self.radius)
        return np.minimum(c0, c1) - e, np.maximum(c0, c1) + e

    def volume(self) -> float:
        return math.pi * (self.radius ** 2 - self.inner_radius ** 2) * (self.z_max - self.z_min)


class FrustumRegion(Region):
    """Solid truncated cone: 0 <= z <= height, rho <= r_bottom + (r_top - r_bottom) z / height
    (z from ``axis_point`` = centre of the bottom circle); a cone when one radius is 0,
    e.g. a spray cone with its apex at the nozzle."""

    def __init__(self, axis_point, axis_dir, r_bottom, r_top, height, name: str = ""):
        o = "FrustumRegion"
        self.axis_point = as_point(axis_point, "axis_point", o)
        self.axis_dir = as_unit_vector(axis_dir, "axis_dir", o)
        self.r_bottom = as_float(r_bottom, "r_bottom", o, low=0.0)
        self.r_top = as_float(r_top, "r_top", o, low=0.0)
        self.height = as_float(height, "height", o, low=0.0, low_open=True)
        if self.r_bottom == 0.0 and self.r_top == 0.0:
            raise GeometryError("FrustumRegion.r_bottom and r_top are both 0; at least one must be > 0 [m]")
        self.name = name

    @classmethod
    def spray_cone(cls, apex, direction, half_angle: float, length: float, name: str = "") -> FrustumRegion:
        """Cone with its apex at ``apex`` [m], opening along ``direction`` with
        ``half_angle`` in (0, pi/2) [rad] over ``length`` [m]."""
        ha = as_float(half_angle, "half_angle", "FrustumRegion.spray_cone", low=0.0,
                      high=0.5 * math.pi, low_open=True, high_open=True)
        return cls(apex, direction, 0.0, float(length) * math.tan(ha), length, name=name)

    def radius_at(self, z):
        return self.r_bottom + (self.r_top - self.r_bottom) * np.asarray(z) / self.height

    def contains(self, points) -> np.ndarray:
        z, rho2 = _axial_radial(points, self.axis_point, self.axis_dir)
        r = self.radius_at(np.clip(z, 0.0, self.height))
        return (z >= 0.0) & (z <= self.height) & (rho2 <= r * r)

    def bounds(self):
        c0 = self.axis_point
        c1 = self.axis_point + self.height * self.axis_dir
        e0 = _disc_extent(self.axis_dir, self.r_bottom)
        e1 = _disc_extent(self.axis_dir, self.r_top)
        return np.minimum(c0 - e0, c1 - e1), np.maximum(c0 + e0, c1 + e1)

    def volume(self) -> float:
        """pi h (R^2 + R r + r^2) / 3."""
        rb, rt = self.r_bottom, self.r_top
        return math.pi * self.height * (rb * rb + rb * rt + rt * rt) / 3.0


class SphereRegion(Region):
    """|p - center| <= radius."""

    def __init__(self, center, radius, name: str = ""):
        self.center = as_point(center, "center", "SphereRegion")
        self.radius = as_float(radius, "radius", "SphereRegion", low=0.0, low_open=True)
        self.name = name

    def contains(self, points) -> np.ndarray:
        d = _points(points) - self.center
        return np.einsum("ij,ij->i", d, d) <= self.radius ** 2

    def bounds(self):
        return self.center - self.radius, self.center + self.radius

    def volume(self) -> float:
        return 4.0 / 3.0 * math.pi * self.radius ** 3


class HalfSpaceRegion(Region):
    """(p - point)·normal >= 0: the side a :class:`~granulab.geometry.Plane` wall keeps
    particles on (unbounded; combine it with a bounded region)."""

    def __init__(self, point, normal, name: str = ""):
        self.point = as_point(point, "point", "HalfSpaceRegion")
        self.normal = as_unit_vector(normal, "normal", "HalfSpaceRegion")
        self.name = name

    def contains(self, points) -> np.ndarray:
        return (_points(points) - self.point) @ self.normal >= 0.0

    def bounds(self):
        lo = np.full(3, -np.inf)
        hi = np.full(3, np.inf)
        for k in range(3):  # an axis-aligned half space is bounded on one side
            if abs(self.normal[k]) == 1.0:
                (lo if self.normal[k] > 0 else hi)[k] = self.point[k]
        return lo, hi


class Complement(Region):
    """Everything not in ``region`` (unbounded)."""

    def __init__(self, region: Region, name: str = ""):
        self.region = region
        self.name = name

    def contains(self, points) -> np.ndarray:
        return ~self.region.contains(points)

    def bounds(self):
        return np.full(3, -np.inf), np.full(3, np.inf)


class Intersection(Region):
    """Points inside every part."""

    def __init__(self, *parts: Region, name: str = ""):
        if not parts:
            raise GeometryError("Intersection needs at least one region")
        self.parts = parts
        self.name = name

    def contains(self, points) -> np.ndarray:
        p = _points(points)
        inside = np.asarray(self.parts[0].contains(p), dtype=bool).copy()
        for r in self.parts[1:]:
            combine_tests(p, inside, r, "and")
        return inside

    def bounds(self):
        b = [r.bounds() for r in self.parts]
        return np.max([x[0] for x in b], axis=0), np.min([x[1] for x in b], axis=0)


class Union(Region):
    """Points inside any part."""

    def __init__(self, *parts: Region, name: str = ""):
        if not parts:
            raise GeometryError("Union needs at least one region")
        self.parts = parts
        self.name = name

    def contains(self, points) -> np.ndarray:
        p = _points(points)
        inside = np.asarray(self.parts[0].contains(p), dtype=bool).copy()
        for r in self.parts[1:]:
            combine_tests(p, inside, r, "or")
        return inside

    def bounds(self):
        b = [r.bounds() for r in self.parts]
        return np.min([x[0] for x in b], axis=0), np.max([x[1] for x in b], axis=0)
