"""Case schema of the gas phase (``[gas]``) and of the gas-particle coupling (``[coupling]``).

The gas grid spans the case's ``[domain]`` box; ``gas.cells`` sets its resolution.
Boundaries apply to a region of one domain face (the whole face when the region is
omitted); faces no boundary covers are no-slip walls.  :func:`granulab.cfd.build.
build_gas_model` turns a validated :class:`~granulab.config.schema.Case` into a
:class:`granulab.cfd.GasModel`.

The schema checks types and ranges (the domain faces are its own names, :data:`FACES`);
the names of models (drag closures, void-fraction models) are checked by the builder that
owns their registry (:func:`granulab.coupling.build.coupling_settings`), with errors worded
as the loader's.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, ValidationInfo, field_validator, model_validator

from .base import FiniteVec3, Strict

Name = Annotated[str, Field(min_length=1, max_length=64)]
Temperature = Annotated[float, Field(gt=0.0, lt=5000.0)]
Humidity = Annotated[float, Field(ge=0.0, le=1.0)]
CellCount = Annotated[int, Field(ge=1, le=4096)]
Scheme = Literal["central", "upwind", "tvd"]

FACES = ("x-", "x+", "y-", "y+", "z-", "z+")
FACE_HELP = "domain face: x- | x+ | y- | y+ | z- | z+"


def _check_face(value: str) -> str:
    if value not in FACES:
        raise ValueError(f"unknown face {value!r}; allowed: {', '.join(FACES)}")
    return value


def _face_axis(face: str) -> int:
    return "xyz".index(face[0])


# --------------------------------------------------------------------------- coupling
class CouplingSection(Strict):
    """Gas-particle coupling: drag closure, void fraction, sub-stepping."""

    drag: str = Field("gidaspow", min_length=1,
                      description="drag closure [-] (registry granulab.coupling.drag.DRAG_MODELS, "
                                  "e.g. gidaspow, di_felice, beetstra, lb_polydisperse, none)")
    void_fraction: str = Field("divided", min_length=1,
                               description="void-fraction model [-]: centre | divided | smoothed")
    substeps: int = Field(50, ge=1, le=100_000,
                          description="largest number of DEM steps per gas step [-]; fewer when "
                                      "the gas CFL needs it")
    eps_min: float = Field(0.3, gt=0.05, lt=0.95, description="lower clip of the gas fraction [-]")
    pressure_force: bool = Field(True, description="apply -V_p grad p (buoyancy included) to the "
                                                   "particles [-]")
    mean_diameter: float | None = Field(None, gt=0.0,
                                        description="<d> for lb_polydisperse [m]; default: the "
                                                    "number mean of the particles at the start, or "
                                                    "at the first gas step with particles when the "
                                                    "case starts empty (a pour)")


# --------------------------------------------------------------------------- numerics
class GasNumerics(Strict):
    """Discretisation, time step and pressure-solver settings of the gas phase."""

    momentum_scheme: Scheme = Field("tvd", description="advection scheme of the momentum [-]")
    scalar_scheme: Scheme = Field("tvd", description="advection scheme of temperature and "
                                                     "humidity [-]")
    time_scheme: Literal["ab2", "euler", "semi_implicit"] = Field(
        "ab2", description="gas momentum in time [-]: explicit advection and diffusion by "
                           "Adams-Bashforth 2 or forward Euler (time step: cfl), or "
                           "semi_implicit: backward Euler for upwind advection, diffusion and "
                           "drag with the momentum_scheme's higher-order part deferred, solved "
                           "by GMRES on the Jacobi-preconditioned system (time step: "
                           "implicit_cfl)")
    cfl: float = Field(0.5, gt=0.0, le=1.0, description="target Courant number of the "
                                                         "automatic gas time step [-]")
    implicit_cfl: float = Field(2.0, gt=0.0, le=50.0,
                                description="semi_implicit: target Courant number of the "
                                            "automatic gas time step (accuracy, not "
                                            "stability, bounds it) [-]")
    implicit_tolerance: float = Field(1e-4, ge=1e-12, le=1e-2,
                                      description="semi_implicit: relative residual of the "
                                                  "momentum system (Jacobi-preconditioned) [-]")
    implicit_sweeps: int = Field(30, ge=1, le=1000,
                                 description="semi_implicit: most operator applications of the "
                                             "momentum system per gas step (its first sweep "
                                             "and the GMRES products) [-]")
    cfl_abort: float = Field(2.0, gt=0.0, le=100.0, description="a gas step above this Courant "
                                                                 "number aborts the run (exit 3) [-]")
    dt_max: float = Field(1e-2, gt=0.0, le=1e3, description="upper bound of the gas time step [s]")
    pressure_tolerance: float = Field(1e-6, ge=1e-14, le=1e-2,
                                      description="relative residual of the pressure solve [-]")
    pressure_max_iterations: int = Field(300, ge=1, le=10_000,
                                         description="CG iterations of the pressure solve [-]")
    preconditioner: Literal["multigrid", "none"] = Field(
        "multigrid", description="pressure-solver preconditioner [-]")

    @model_validator(mode="after")
    def _abort_above_target(self):
        if not self.cfl_abort > self.cfl:
            raise ValueError(f"cfl_abort = {self.cfl_abort} must be > cfl = {self.cfl}")
        return self


# --------------------------------------------------------------------------- regions
class FaceRegion(Strict):
    """Part of a domain face (coordinates in the face plane; the normal one is ignored).

    box: the face cells whose centres c satisfy lo <= c < hi on the two in-plane axes;
    disk: centres at distance r < radius from ``center``; annulus: inner_radius <= r < radius.
    """

    type: Literal["box", "disk", "annulus"] = Field(..., description="region shape [-]")
    lo: FiniteVec3 | None = Field(None, description="box: lower corner [m]")
    hi: FiniteVec3 | None = Field(None, description="box: upper corner [m]")
    center: FiniteVec3 | None = Field(None, description="disk/annulus: centre [m]")
    radius: float | None = Field(None, gt=0.0, le=1e4, description="disk/annulus: outer radius [m]")
    inner_radius: float | None = Field(None, ge=0.0, le=1e4,
                                       description="annulus: inner radius [m] (< radius)")

    @model_validator(mode="after")
    def _complete(self):
        need = {"box": ("lo", "hi"), "disk": ("center", "radius"),
                "annulus": ("center", "radius", "inner_radius")}[self.type]
        used = {"lo", "hi", "center", "radius", "inner_radius"}
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"region type {self.type!r} needs {', '.join(missing)}")
        extra = [k for k in sorted(used - set(need)) if getattr(self, k) is not None]
        if extra:
            raise ValueError(f"region type {self.type!r} does not use {', '.join(extra)}")
        if self.type == "annulus" and not self.inner_radius < self.radius:
            raise ValueError(f"inner_radius = {self.inner_radius} m must be < radius = {self.radius} m")
        return self

    def check_on_face(self, face: str) -> None:
        """A box must have hi > lo on both in-plane axes of ``face``."""
        if self.type != "box":
            return
        axis = _face_axis(face)
        for a in range(3):
            if a != axis and not self.hi[a] > self.lo[a]:
                raise ValueError(f"region hi[{a}] = {self.hi[a]} must be > lo[{a}] = {self.lo[a]} "
                                 f"(an in-plane axis of face {face})")


# --------------------------------------------------------------------------- boundaries
class _FaceBoundary(Strict):
    name: Name = Field(..., description="unique boundary name [-] (reported mass flows use it)")
    face: str = Field(..., description=FACE_HELP)
    region: FaceRegion | None = Field(None, description="part of the face [-]; omitted: the whole face")

    @field_validator("face")
    @classmethod
    def _known_face(cls, v: str) -> str:
        return _check_face(v)

    @model_validator(mode="after")
    def _region_fits_face(self):
        if self.region is not None:
            self.region.check_on_face(self.face)
        return self


class InletSpec(_FaceBoundary):
    """Velocity or mass-flow inlet on (a region of) a domain face."""

    type: Literal["inlet"]
    velocity: float | None = Field(None, ge=0.0, le=1e3,
                                   description="superficial gas velocity into the domain [m/s]")
    mass_flow: float | None = Field(None, ge=0.0, le=1e3, description="gas mass flow [kg/s]")
    temperature: Temperature = Field(293.15, description="temperature of the entering gas [K]")
    humidity: Humidity = Field(0.0, description="water-vapour mass fraction of the entering gas [-]")
    schedule: list[Annotated[list[float], Field(min_length=2, max_length=2)]] = Field(
        default_factory=list,
        description="steps [[t_start s, value], ...], t_start increasing: from t_start on the zone "
                    "delivers value (m/s or kg/s, as velocity / mass_flow) [-]")

    @model_validator(mode="after")
    def _one_flow(self):
        if (self.velocity is None) == (self.mass_flow is None):
            raise ValueError("give exactly one of velocity [m/s] or mass_flow [kg/s]")
        last = -1.0
        for k, (t_start, value) in enumerate(self.schedule):
            if not (t_start >= 0.0 and t_start > last):
                raise ValueError(f"schedule.{k}: t_start = {t_start} must be >= 0 s and "
                                 "larger than the previous entry's")
            if not (0.0 <= value <= 1e3):
                raise ValueError(f"schedule.{k}: value = {value} must be in 0 .. 1000 (m/s or kg/s)")
            last = t_start
        return self


class GasOutletSpec(_FaceBoundary):
    """Pressure outlet: gauge pressure at (a region of) a domain face."""

    type: Literal["outlet"]
    pressure: float = Field(0.0, ge=-1e7, le=1e7, description="gauge pressure at the outlet [Pa]")
    backflow_temperature: Temperature | None = Field(
        None, description="temperature of gas flowing back in [K]; default: gas.initial_temperature")
    backflow_humidity: Humidity | None = Field(
        None, description="humidity of gas flowing back in [-]; default: gas.initial_humidity")


class GasWallSpec(_FaceBoundary):
    """No-slip, adiabatic wall (what an uncovered face is anyway)."""

    type: Literal["wall"]


class MovingWallSpec(_FaceBoundary):
    """No-slip wall moving in its plane: a constant velocity or a rotation (rotor plate)."""

    type: Literal["moving_wall"]
    velocity: FiniteVec3 | None = Field(
        None, description="wall velocity [m/s]; the component normal to the face is ignored")
    rpm: float | None = Field(None, ge=-1e5, le=1e5,
                              description="rotation speed [1/min] about the face normal through "
                                          "axis_centre (right-hand rule about +axis)")
    axis_centre: FiniteVec3 | None = Field(
        None, description="a point on the rotation axis [m]; default: the centre of the face")

    @model_validator(mode="after")
    def _one_motion(self):
        if (self.velocity is None) == (self.rpm is None):
            raise ValueError("give exactly one of velocity [m/s] or rpm [1/min]")
        if self.axis_centre is not None and self.rpm is None:
            raise ValueError("axis_centre is only used with rpm")
        return self


BoundaryEntry = Annotated[Union[InletSpec, GasOutletSpec, GasWallSpec, MovingWallSpec],
                          Field(discriminator="type")]


class JetSpec(Strict):
    """Internal gas inlet (nozzle gas): mass, momentum and scalar sources near a point."""

    name: Name = Field(..., description="unique jet name [-]")
    position: FiniteVec3 = Field(..., description="nozzle outlet position, inside [domain] [m]")
    direction: FiniteVec3 = Field(..., description="jet direction (normalised; non-zero) [-]")
    mass_flow: float = Field(..., gt=0.0, le=1e3, description="gas mass flow of the jet [kg/s]")
    diameter: float = Field(..., gt=0.0, le=10.0, description="nozzle outlet diameter [m]; sets "
                                                              "the jet velocity and momentum flux")
    temperature: Temperature = Field(293.15, description="jet gas temperature [K]")
    humidity: Humidity = Field(0.0, description="jet water-vapour mass fraction [-]")
    radius: float | None = Field(None, gt=0.0, le=1e3, description="sources spread over the cells "
                                 "within this distance [m]; default: diameter / 2")

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, v):
        if not any(c != 0.0 for c in v):
            raise ValueError("direction must be a non-zero 3-vector")
        return v


# --------------------------------------------------------------------------- [gas]
class GasSection(Strict):
    """Gas phase: grid, properties, initial state, boundaries, jets and numerics."""

    cells: Annotated[list[CellCount], Field(min_length=3, max_length=3)] = Field(
        ..., description="gas cells along x, y, z, each 1 .. 4096 [-]; the grid spans [domain] lo .. hi")
    periodic: Annotated[list[bool], Field(min_length=3, max_length=3)] = Field(
        [False, False, False], description="periodic axes x, y, z [-] (even cell count or 1)")
    density: float = Field(1.204, gt=0.0, le=1e4, description="gas density [kg/m^3]")
    viscosity: float = Field(1.81e-5, gt=0.0, le=1e3, description="dynamic viscosity [Pa s]")
    heat_capacity: float = Field(1006.0, gt=0.0, le=1e6, description="heat capacity c_p [J/kg/K]")
    thermal_conductivity: float = Field(0.0257, ge=0.0, le=1e4,
                                        description="thermal conductivity [W/m/K]")
    vapour_diffusivity: float = Field(2.5e-5, ge=0.0, le=1.0,
                                      description="water-vapour diffusivity [m^2/s]")
    initial_velocity: FiniteVec3 = Field([0.0, 0.0, 0.0], description="initial gas velocity [m/s]")
    initial_temperature: Temperature = Field(293.15, description="initial gas temperature [K]")
    initial_humidity: Humidity = Field(0.0, description="initial water-vapour mass fraction [-]")
    transport_scalars: bool = Field(False, description="solve temperature and humidity [-]")
    turbulence: Literal["laminar", "smagorinsky"] = Field("laminar", description="turbulence model [-]")
    smagorinsky_constant: float = Field(0.17, gt=0.0, le=0.5,
                                        description="Smagorinsky constant C_s [-] (smagorinsky only)")
    numerics: GasNumerics = Field(default_factory=GasNumerics, description="numerics [-]")
    jets: list[JetSpec] = Field(default_factory=list, description="internal inlets (nozzle gas) [-]")
    boundaries: list[BoundaryEntry] = Field(
        default_factory=list, validate_default=True,
        description="face boundaries [-]; uncovered faces are walls")
    write_fields: bool = Field(True, description="write fluid/*.vtr with each snapshot [-]")

    @field_validator("periodic")
    @classmethod
    def _even_periodic(cls, v: list[bool], info: ValidationInfo):
        cells = info.data.get("cells")
        for a, p in enumerate(v):
            if p and cells is not None and cells[a] > 1 and cells[a] % 2:
                raise ValueError(f"periodic axis {'xyz'[a]} needs an even number of cells (or 1); "
                                 f"cells[{a}] = {cells[a]}")
        return v

    @field_validator("jets")
    @classmethod
    def _unique_jets(cls, v: list[JetSpec]):
        names = [j.name for j in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate jet names: {', '.join(dup)}")
        return v

    @field_validator("boundaries")
    @classmethod
    def _consistent_boundaries(cls, v: list, info: ValidationInfo):
        names = [b.name for b in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate boundary names: {', '.join(dup)}")
        periodic = info.data.get("periodic") or [False] * 3
        for k, b in enumerate(v):
            if periodic[_face_axis(b.face)]:
                raise ValueError(f"boundary {k} ({b.name!r}) is on face {b.face} of the periodic "
                                 f"axis {b.face[0]}; a periodic axis has no boundary faces")
        feeds = [b.name for b in v if b.type == "inlet"] + [j.name for j in info.data.get("jets", [])]
        if feeds and not any(b.type == "outlet" for b in v):
            raise ValueError(f"gas enters through {', '.join(feeds)} but no boundary has "
                             "type = \"outlet\"; add one (the domain would be closed)")
        return v
