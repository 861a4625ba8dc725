"""The :class:`Apparatus` description and the small helpers its builders share.

An apparatus is one geometry for every consumer (DESIGN.md principle 5): the DEM walls
(the case-schema wall models, so ``dem.build`` packs them like ``[[walls]]``), the gas
boundaries on the domain faces and the nozzle jets (the ``[gas]`` schema models, so
``cfd.build`` masks them like ``[[gas.boundaries]]``), the open gas volume
(``gas_contains``, voxelised into the CFD open fraction) and named regions (insertion,
spray zone, compartments) all come from the same dimensions.

Conventions shared by every builder: SI units; the vessel axis is +z through x = y = 0;
the gas distributor lies in the plane z = 0, which must be the z- face of the case
domain, and the gas outlet is the z+ face at the vessel top (inlets and outlets of the
gas grid live on domain faces).  Inlets are mass-flow inlets with the seed's flow
rho_g U A (A the analytic zone area), so a zone delivers the seed's gas flow however
coarsely the grid resolves it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..config.gas_schema import FaceRegion, GasOutletSpec, InletSpec, JetSpec, MovingWallSpec
from ..config.schema import BoxWall, CylinderWall, DiskWall, FrustumWall, Motion, PlaneWall
from ..errors import CaseError
from ..geometry.regions import Region

AIR_DENSITY = 1.204        # air at 20 °C and 1 atm [kg/m^3]
AIR_TEMPERATURE = 293.15   # [K]
UP = (0.0, 0.0, 1.0)
DOWN = (0.0, 0.0, -1.0)


class ApparatusError(CaseError):
    """An apparatus parameter out of range; ``key`` is ``apparatus.params.<name>``."""

    def __init__(self, param: str, message: str):
        super().__init__(message, key=f"apparatus.params.{param}")
        self.param = param
        self.message = message


@dataclass
class Apparatus:
    """A granulator built from its dimensions and operating point.

    name : registry keyword of the builder (``[apparatus] type``)
    walls : DEM walls (case-schema ``WallSpec`` models: plane, cylinder, frustum, disk,
        box, mesh; moving parts carry their ``motion``)
    gas_boundaries : ``InletSpec`` / ``GasOutletSpec`` / ``MovingWallSpec`` on domain faces
    jets : ``JetSpec`` nozzle gas sources
    gas_region : the open gas volume inside the vessel (a geometry region)
    regions : named regions ("bed" = where a case inserts its particles, "spray_zone",
        compartments ...), geometry regions with contains / bounds / sample
    domain_lo, domain_hi : (3,) [m] bounding box the case ``[domain]`` must cover; its
        z range is the domain's (distributor on the z- face, outlet on the z+ face)
    open_volume : analytic gas volume of the vessel [m^3]
    description : the key dimensions and the operating point (builder parameters and
        derived values such as zone areas and mass flows); ``units`` gives their units
    """

    name: str
    walls: list
    gas_boundaries: list
    jets: list
    gas_region: Region
    regions: dict[str, Region]
    domain_lo: np.ndarray
    domain_hi: np.ndarray
    open_volume: float
    description: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)

    def gas_contains(self, points) -> np.ndarray:
        """points (n, 3) [m] -> bool (n,): True where the point is open gas volume."""
        return np.asarray(self.gas_region.contains(points), dtype=bool)

    def inlet_mass_flows(self) -> dict[str, float]:
        """Configured mass flow [kg/s] of each inlet zone and jet, by name."""
        out = {b.name: float(b.mass_flow) for b in self.gas_boundaries
               if b.type == "inlet" and b.mass_flow is not None}
        out.update({j.name: float(j.mass_flow) for j in self.jets})
        return out

    def region(self, name: str) -> Region:
        """The named region; an unknown name is a CaseError listing the names."""
        if name not in self.regions:
            raise CaseError(f"unknown region {name!r} of apparatus {self.name!r}; defined: "
                            f"{', '.join(sorted(self.regions))}", key="region.name")
        return self.regions[name]


# --------------------------------------------------------------------------- checks
def positive(name: str, value) -> float:
    """``value`` as a finite float > 0, else ApparatusError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ApparatusError(name, f"{name} = {value!r} must be a number")
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ApparatusError(name, f"{name} = {value!r} must be finite and > 0")
    return v


def non_negative(name: str, value) -> float:
    """``value`` as a finite float >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ApparatusError(name, f"{name} = {value!r} must be a number")
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ApparatusError(name, f"{name} = {value!r} must be finite and >= 0")
    return v


def angle(name: str, value, lo: float = 0.0, hi: float = 90.0) -> float:
    """An angle in degrees strictly between ``lo`` and ``hi``; returned in radians."""
    v = positive(name, value) if lo >= 0.0 else float(value)
    if not lo < v < hi:
        raise ApparatusError(name, f"{name} = {value!r} deg must lie in ({lo:g}, {hi:g}) deg")
    return math.radians(v)


def less(name: str, value: float, limit_name: str, limit: float) -> None:
    """Refuse ``value >= limit`` (e.g. a draft tube as wide as the vessel)."""
    if not value < limit:
        raise ApparatusError(name, f"{name} = {value:g} must be < {limit_name} = {limit:g}")


def increasing(name: str, values: Sequence[float], lo: float, hi: float, what: str) -> list[float]:
    """A list of numbers strictly increasing inside (lo, hi)."""
    if isinstance(values, (int, float)) or not hasattr(values, "__len__"):
        raise ApparatusError(name, f"{name} = {values!r} must be a list of numbers ({what})")
    vals = [positive(name, v) for v in values]
    pts = [lo] + vals + [hi]
    if not all(a < b for a, b in zip(pts, pts[1:])):
        raise ApparatusError(name, f"{name} = {list(values)!r} must increase strictly between "
                                   f"{lo:g} and {hi:g} ({what})")
    return vals


def material(name: str, value) -> str:
    if not isinstance(value, str) or not value:
        raise ApparatusError(name, f"{name} = {value!r} must be a material name")
    return value


# --------------------------------------------------------------------------- gas specs
def face_disk(radius: float) -> FaceRegion:
    """Disk r < radius about the vessel axis on a z face."""
    return FaceRegion(type="disk", center=[0.0, 0.0, 0.0], radius=radius)


def face_annulus(inner: float, outer: float) -> FaceRegion:
    """Annulus inner <= r < outer about the vessel axis on a z face."""
    return FaceRegion(type="annulus", center=[0.0, 0.0, 0.0], radius=outer, inner_radius=inner)


def face_box(lo, hi) -> FaceRegion:
    """Box lo <= (x, y) < hi on a z face (the z components are ignored)."""
    return FaceRegion(type="box", lo=[lo[0], lo[1], 0.0], hi=[hi[0], hi[1], 0.0])


def inlet(name: str, mass_flow: float, region: FaceRegion | None,
          temperature: float = AIR_TEMPERATURE) -> InletSpec:
    """Mass-flow inlet [kg/s] on the z- face (the distributor)."""
    return InletSpec(type="inlet", name=name, face="z-", region=region, mass_flow=mass_flow,
                     temperature=temperature)


def outlet(name: str = "outlet") -> GasOutletSpec:
    """Pressure outlet (gauge 0 Pa) over the whole z+ face; the face cells outside the
    vessel are solid and take no part."""
    return GasOutletSpec(type="outlet", name=name, face="z+")


def rotating_floor(name: str, radius: float, rpm: float) -> MovingWallSpec:
    """Gas no-slip wall on z- rotating at ``rpm`` [1/min] about +z (r < radius)."""
    return MovingWallSpec(type="moving_wall", name=name, face="z-", region=face_disk(radius),
                          rpm=rpm, axis_centre=[0.0, 0.0, 0.0])


def jet(name: str, position, direction, mass_flow: float, diameter: float,
        temperature: float = AIR_TEMPERATURE) -> JetSpec:
    return JetSpec(name=name, position=list(position), direction=list(direction),
                   mass_flow=mass_flow, diameter=diameter, temperature=temperature)


# --------------------------------------------------------------------------- DEM walls
def plane(name: str, mat: str, point, normal) -> PlaneWall:
    return PlaneWall(type="plane", name=name, material=mat, point=list(point), normal=list(normal))


def floor_and_lid(mat: str, height: float) -> list[PlaneWall]:
    """The distributor (z = 0, particle-impermeable) and the lid (z = height)."""
    return [plane("distributor", mat, (0.0, 0.0, 0.0), UP),
            plane("lid", mat, (0.0, 0.0, height), DOWN)]


def cylinder(name: str, mat: str, radius: float, z_min: float, z_max: float,
             side: str = "inside") -> CylinderWall:
    return CylinderWall(type="cylinder", name=name, material=mat, axis_point=[0.0, 0.0, 0.0],
                        axis=list(UP), radius=radius, z_min=z_min, z_max=z_max, side=side)


def frustum(name: str, mat: str, r_bottom: float, r_top: float, z0: float, height: float,
            side: str = "inside") -> FrustumWall:
    return FrustumWall(type="frustum", name=name, material=mat, axis_point=[0.0, 0.0, z0],
                       axis=list(UP), r_bottom=r_bottom, r_top=r_top, height=height, side=side)


def disk(name: str, mat: str, z: float, radius: float, inner_radius: float = 0.0,
         rpm: float | None = None) -> DiskWall:
    motion = Motion(rpm=rpm, axis_point=[0.0, 0.0, z]) if rpm is not None else Motion()
    return DiskWall(type="disk", name=name, material=mat, center=[0.0, 0.0, z], normal=list(UP),
                    radius=radius, inner_radius=inner_radius, motion=motion)


def box(name: str, mat: str, lo, hi) -> BoxWall:
    return BoxWall(type="box", name=name, material=mat, lo=list(lo), hi=list(hi), side="inside")


# --------------------------------------------------------------------------- volumes
def cylinder_volume(radius: float, length: float) -> float:
    return math.pi * radius * radius * length


def frustum_volume(r_bottom: float, r_top: float, height: float) -> float:
    """pi h (R^2 + R r + r^2) / 3 [m^3]."""
    return math.pi * height * (r_bottom ** 2 + r_bottom * r_top + r_top ** 2) / 3.0


def mass_flow(density: float, velocity: float, area: float) -> float:
    """rho U A [kg/s]."""
    return density * velocity * area


def square_domain(radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of a vessel of ``radius`` about the z axis from z = 0 to ``height``."""
    return np.array([-radius, -radius, 0.0]), np.array([radius, radius, height])
