"""Case schema of ``[spray]`` (spray zone, nozzles, droplets) and ``[analysis]``
(compartments, sampling) -- issue 6."""
from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from .base import FiniteVec3, Positive, Strict

SPRAY_MODELS = ("none", "zone", "nozzle_zone", "raycast", "droplets")


class ZoneSpec(Strict):
    """The spray zone: where residence times are tracked and (model ``zone``) liquid lands."""

    type: Literal["named", "cone", "frustum", "polygon"] = Field(
        "named", description="named: a region of the [apparatus] (default its \"spray_zone\"); "
        "cone / frustum: about an axis from apex/origin; polygon: a revolved or extruded section")
    name: str = Field("spray_zone", min_length=1, description="named: the apparatus region")
    origin: FiniteVec3 | None = Field(None, description="cone: apex (the nozzle tip); frustum/polygon: where s = 0 [m]")
    direction: FiniteVec3 = Field([0.0, 0.0, -1.0], description="axis direction (s grows along it) [-]")
    half_angle: float | None = Field(None, gt=0, lt=90, description="cone: half opening angle [deg]")
    length: float | None = Field(None, gt=0, description="cone / frustum: length along the axis [m]")
    r0: float | None = Field(None, ge=0, description="frustum: radius at s = 0 [m]")
    r1: float | None = Field(None, ge=0, description="frustum: radius at s = length [m]")
    section: Literal["revolved", "extruded"] = Field(
        "revolved", description="polygon: revolved about the axis ((r, s) points) or extruded along "
        "axis x e1 ((u, s) points, w_lo <= w <= w_hi)")
    points: list[list[float]] | None = Field(
        None, description="polygon: 3..24 vertices [[a, s], ...] [m] (a = r or u), e.g. the "
        "corner points of the spray-zone sub-geometry of seed 004 Fig. 8")
    e1: FiniteVec3 = Field([1.0, 0.0, 0.0], description="extruded polygon: the u direction [-]")
    w_lo: float | None = Field(None, description="extruded polygon: lower extent along axis x e1 [m]")
    w_hi: float | None = Field(None, description="extruded polygon: upper extent along axis x e1 [m]")

    @model_validator(mode="after")
    def _complete(self):
        need = {"cone": ("origin", "half_angle", "length"), "frustum": ("origin", "r0", "r1", "length"),
                "polygon": ("origin", "points")}.get(self.type, ())
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"spray zone type {self.type!r} needs {', '.join(missing)}")
        if self.type == "polygon":
            if not 3 <= len(self.points) <= 24 or any(len(p) != 2 for p in self.points):
                raise ValueError("points: 3..24 vertices [a, s] [m] are needed")
            if self.section == "extruded" and (self.w_lo is None or self.w_hi is None):
                raise ValueError("an extruded polygon needs w_lo and w_hi [m]")
        return self


class NozzleSpec(Strict):
    name: str = "nozzle"
    position: FiniteVec3 = Field(..., description="nozzle tip [m]")
    direction: FiniteVec3 = Field([0.0, 0.0, -1.0], description="spray direction [-]")
    spray_angle: float = Field(30.0, gt=0, lt=180, description="full cone angle of the spray [deg]")
    mass_flow: float = Field(..., ge=0, description="liquid (suspension) mass flow [kg/s]")
    length: Positive = Field(0.1, description="length of the spray cone (nozzle_zone, raycast) [m]")
    levels: int = Field(10, ge=1, le=1000, description="nozzle_zone: levels along the cone")
    rays: int = Field(2000, ge=1, le=10_000_000, description="raycast: rays per step")


class DropletSpec(Strict):
    diameter: Positive = Field(..., description="droplet diameter (scaled: 004 eq (16)) [m]")
    density: Positive = Field(1000.0, description="droplet density (scaled: 004 eq (17)) [kg/m^3]")
    rate: Positive = Field(..., description="droplets created per second, per nozzle [1/s]")
    speed: Positive = Field(20.0, description="initial droplet speed at the nozzle [m/s]")
    release_radius: Positive = Field(
        1e-3, description="radius of the release sphere, centred this far ahead of the nozzle tip [m]")
    spread_factor: Positive = Field(1.0, description="droplet footprint diameter / droplet diameter [-]")


class SpraySection(Strict):
    model: Literal[SPRAY_MODELS] = Field(  # type: ignore[valid-type]
        "zone", description="liquid deposition: none | zone (mass_flow shared by the particles in "
        "the zone by cross-section) | nozzle_zone (000) | raycast (003 §3.4) | droplets (004 §2.3.1)")
    zone: ZoneSpec = Field(default_factory=ZoneSpec, description="the spray zone tracked for residence times")
    track: bool = Field(True, description="track spray-zone passes and residence times (seed 004 table 4)")
    mass_flow: float = Field(0.0, ge=0, description="zone model: liquid mass flow [kg/s]")
    liquid_density: Positive = Field(1000.0, description="liquid density [kg/m^3]")
    nozzles: list[NozzleSpec] = Field(default_factory=list, description="nozzle_zone / raycast / droplets")
    droplets: DropletSpec | None = Field(None, description="droplets model: the droplet phase")
    deposit_every: int = Field(1, ge=1, le=10_000, description="DEM steps between deposition "
                               "calls (each deposits the liquid of its interval)")
    film_thickness: Positive = Field(60e-6, description="zone / nozzle_zone / raycast: liquid film "
                                     "thickness for the wetted area m / (rho_l h_f) [m] (000: h_m ~ 60 um)")
    all_hits: bool = Field(False, description="raycast: count every particle a ray crosses as sprayed (mass to the first)")
    solids_fraction: float = Field(0.0, ge=0.0, lt=1.0, description="suspension solids mass "
                                   "fraction 1 - x_w (x_w: water part, 000 PBM slide) [-]; with "
                                   "[thermal] growth the solids stay on the particle as it dries")
    solids_density: Positive | None = Field(None, description="density of the dried layer rho_s "
                                            "[kg/m^3]; default: the particle material's")

    @model_validator(mode="after")
    def _model_inputs(self):
        if self.model in ("nozzle_zone", "raycast", "droplets") and not self.nozzles:
            raise ValueError(f"spray model {self.model!r} needs at least one [[spray.nozzles]]")
        if self.model == "droplets" and self.droplets is None:
            raise ValueError("spray model 'droplets' needs [spray.droplets] (diameter, rate)")
        return self


class CompartmentSpec(Strict):
    name: str = Field(..., min_length=1, description="compartment name (and, by default, the apparatus region)")
    region: str | None = Field(None, min_length=1, description="apparatus region name (default: name)")
    z_min: float | None = Field(None, description="instead of a region: horizontal slab from z_min [m]")
    z_max: float | None = Field(None, description="... to z_max [m]")


class AnalysisSection(Strict):
    compartments: list[CompartmentSpec] = Field(
        default_factory=list, description="named compartments (first match wins, in order); "
        "default: the apparatus's \"top\"/\"bottom\" or bed thirds")
    sample_interval: Positive = Field(
        1e-3, description="compartment membership, fluxes and per-compartment collisions are "
        "sampled every interval [s]")
