"""The case schema: pydantic models that a TOML case file maps onto one-to-one.

Every key has a type, a unit in its description and a range check; unknown keys are
errors (``extra='forbid'``).  ``granulab.Case`` is :class:`Case`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import Field, model_validator

from .apparatus_schema import ApparatusSection
from .base import Positive, Strict, Vec3
from .gas_schema import CouplingSection, GasSection
from .loader import dump_model, load_model, model_from_dict
from .spray_schema import AnalysisSection, SpraySection
from .thermal_schema import ThermalSection
from .wet_schema import WetSection


class CaseInfo(Strict):
    name: str = Field("case", description="short name of the case (used in reports)")
    description: str = Field("", description="free text")


class RunSettings(Strict):
    end_time: Positive = Field(..., description="simulated time to reach [s]")
    dt: Positive = Field(..., description="DEM time step [s]; checked against the contact duration")
    device: Literal["auto", "cpu", "cuda", "cudasim"] = Field("auto", description="execution target")
    seed: int = Field(12345, ge=0, description="random seed (insertion, spray)")
    max_impact_velocity: Positive = Field(
        3.0, description="largest expected impact speed [m/s], sets the Hertz contact duration in the dt check")
    output_interval: Positive = Field(0.01, description="interval between snapshots and stats rows [s]")
    checkpoint_interval: Positive = Field(0.1, description="interval between checkpoints [s]")
    checkpoints_kept: int = Field(3, ge=1, le=100, description="number of checkpoints kept")


class Domain(Strict):
    lo: Vec3 = Field(..., description="lower corner of the simulation box [m]")
    hi: Vec3 = Field(..., description="upper corner of the simulation box [m]")

    @model_validator(mode="after")
    def _ordered(self):
        for a in range(3):
            if not self.hi[a] > self.lo[a]:
                raise ValueError(f"hi[{a}] = {self.hi[a]} must be > lo[{a}] = {self.lo[a]}")
        return self


class DEMSettings(Strict):
    gravity: Vec3 = Field([0.0, 0.0, -9.81], description="gravitational acceleration [m/s^2]")
    normal: str = Field("hertz", description="normal contact model: hertz | linear")
    tangential: str = Field("mindlin", description="tangential model: none | mindlin | linear")
    rolling: str = Field("constant_torque", description="rolling model: none | constant_torque | epsd")
    cohesion: str = Field("none", description="cohesion model: none | van_der_waals "
                                                "(003 eq (28)) | liquid_bridge (001 eqs (15)-(25): capillary "
                                                "and viscous forces of bridges from the particles' liquid); "
                                                "parameters per [[interactions]]")
    skin: float | None = Field(None, gt=0, description="neighbour-list skin [m]; default 0.1 x smallest diameter")
    resort_every: int = Field(10, ge=0, description="re-sort particles by cell every N rebuilds (0 = never)")


class MaterialSpec(Strict):
    name: str = Field(..., min_length=1)
    density: Positive = Field(..., description="solid density [kg/m^3]")
    youngs_modulus: Positive = Field(..., description="Young's modulus [Pa]")
    poisson_ratio: float = Field(..., gt=-1.0, lt=0.5, description="Poisson ratio [-]")


class InteractionSpec(Strict):
    materials: Annotated[list[str], Field(min_length=2, max_length=2)] = Field(
        ..., description="the two material names of the pair")
    restitution: float = Field(..., gt=0.0, le=1.0, description="normal restitution coefficient [-]")
    friction: float = Field(..., ge=0.0, description="sliding friction coefficient [-]")
    rolling_friction: float = Field(0.0, ge=0.0, description="rolling friction coefficient [-]")
    stiffness: float | None = Field(None, gt=0, description="linear model normal stiffness k_n [N/m]")
    tangential_restitution: float | None = Field(None, gt=0.0, le=1.0, description="linear model e_t [-]")
    rolling_damping: float = Field(0.3, ge=0.0, description="epsd rolling damping ratio C_r [-]")
    hamaker: float = Field(0.0, ge=0.0, description="van der Waals Hamaker constant A [J] "
                           "(003 eq (28), 003 uses 1e-19; 0 = no cohesion for this pair)")
    min_separation: float = Field(4.0e-10, gt=0.0, description="van der Waals minimum separation s_min [m]: "
                                  "the force is capped at its value there (touching pairs); 0.4 nm usual (Israelachvili)")
    cutoff_gap: float = Field(4.0e-9, gt=0.0, description="van der Waals cut-off gap s_cut [m]: no force beyond; "
                              "> min_separation (default 10 s_min: the force is down to 1 %)")
    surface_tension: float = Field(0.0728, ge=0.0, description="liquid bridge: surface tension gamma [N/m] "
                                   "(001 eqs (15)-(16); water 0.0728, 001 table 3)")
    contact_angle: float = Field(0.0, ge=0.0, lt=90.0, description="liquid bridge: contact angle theta [deg] "
                                 "(001 table 2: 25 particle-particle, 45 particle-wall)")
    liquid_viscosity: float = Field(1.0e-3, ge=0.0, description="liquid bridge: dynamic viscosity eta [Pa s] "
                                    "(001 eqs (24)-(25))")
    liquid_density: float = Field(1000.0, gt=0.0, description="liquid bridge: liquid density [kg/m^3]")
    roughness: float = Field(2.5e-6, gt=0.0, description="liquid bridge: surface roughness h_a [m]; the "
                             "separation in the forces is at least 2 h_a (000 viscous-force slide)")
    rupture_constant_pp: float = Field(6.266, ge=0.0, description="liquid bridge: C_pp [s/m] of the "
                                       "particle-particle rupture length, 001 eq (23)")
    rupture_constant_pw: float = Field(4.424, ge=0.0, description="liquid bridge: C_pw [s/m] of the "
                                       "particle-wall rupture length, 001 eq (22)")
    wall_film_thickness: float = Field(0.0, ge=0.0, description="liquid bridge: initial liquid film thickness "
                                       "h_wall [m] on the wall film cells of this pair's wall material (001 eq "
                                       "(20)); the cells then gain and lose liquid with the bridges (a ledger "
                                       "stock); 0 = dry walls (001's start); particle-wall pairs only")
    max_bridge_length: float = Field(1.0e-3, gt=0.0, description="liquid bridge: largest bridge length [m], "
                                     "the interaction range; a bridge reaching it ruptures (counted as capped)")
    restitution_partly_wet: float = Field(0.0, ge=0.0, le=1.0, description="wet restitution e2 [-] of a "
                                          "dry-wet contact point (000: e = e1 (1-phi)^2 + 2 e2 phi (1-phi) + "
                                          "e3 phi^2, e1 = restitution); 0 = (e1 + e3) / 2")
    restitution_wet: float = Field(0.0, ge=0.0, le=1.0, description="wet restitution e3 [-] of a wet-wet "
                                   "contact point (000); > 0 switches e(phi) on for the pair (linear normal "
                                   "model), phi the wetted surface fraction; 0 = off")

    @model_validator(mode="after")
    def _gaps(self):
        if self.cutoff_gap <= self.min_separation:
            raise ValueError(f"cutoff_gap = {self.cutoff_gap} m must exceed min_separation = "
                             f"{self.min_separation} m")
        return self


class Motion(Strict):
    velocity: Vec3 = Field([0.0, 0.0, 0.0], description="translational velocity [m/s]")
    angular_velocity: Vec3 = Field([0.0, 0.0, 0.0], description="angular velocity vector [rad/s]")
    rpm: float | None = Field(
        None, description="rotation speed [1/min] about the wall's own axis (alternative to angular_velocity)")
    axis_point: Vec3 | None = Field(None, description="a point on the rotation axis [m] (default: the wall's centre)")


class WallBase(Strict):
    name: str = Field(..., min_length=1)
    material: str = Field(..., description="material name")
    motion: Motion = Field(default_factory=Motion)


class PlaneWall(WallBase):
    type: Literal["plane"]
    point: Vec3 = Field(..., description="a point on the plane [m]")
    normal: Vec3 = Field(..., description="normal pointing to the particle side")


class CylinderWall(WallBase):
    type: Literal["cylinder"]
    axis_point: Vec3 = Field(..., description="point on the axis at z = 0 [m]")
    axis: Vec3 = Field([0.0, 0.0, 1.0], description="axis direction")
    radius: Positive = Field(..., description="[m]")
    z_min: float = Field(..., description="start along the axis [m]")
    z_max: float = Field(..., description="end along the axis [m]")
    side: Literal["inside", "outside", "both"] = Field(
        "inside", description="which side the particles are on; 'both' = thin shell (draft tube)")


class FrustumWall(WallBase):
    type: Literal["frustum", "cone"]
    axis_point: Vec3 = Field(..., description="centre of the bottom circle [m]")
    axis: Vec3 = Field([0.0, 0.0, 1.0], description="axis direction")
    r_bottom: float = Field(..., ge=0, description="[m]")
    r_top: float = Field(..., ge=0, description="[m]")
    height: Positive = Field(..., description="[m]")
    side: Literal["inside", "outside", "both"] = Field(
        "inside", description="which side the particles are on; 'both' = thin shell")


class DiskWall(WallBase):
    type: Literal["disk"]
    center: Vec3
    normal: Vec3 = Field([0.0, 0.0, 1.0], description="normal pointing to the particle side")
    radius: Positive = Field(..., description="[m]")
    inner_radius: float = Field(0.0, ge=0, description="annulus inner radius [m]")


class BoxWall(WallBase):
    type: Literal["box"]
    lo: Vec3
    hi: Vec3
    side: Literal["inside", "outside"] = "inside"


class MeshWall(WallBase):
    type: Literal["mesh"]
    file: str = Field(..., description="STL file (binary or ASCII), relative to the case file")
    scale: Positive = Field(1.0, description="factor applied to the STL coordinates (e.g. 0.001 for mm)")
    offset: Vec3 = Field([0.0, 0.0, 0.0], description="translation after scaling [m]")


WallSpec = Annotated[Union[PlaneWall, CylinderWall, FrustumWall, DiskWall, BoxWall, MeshWall],
                     Field(discriminator="type")]


class SizeSpec(Strict):
    kind: Literal["mono", "normal", "lognormal", "table"] = "mono"
    diameter: float | None = Field(None, gt=0, description="mono: diameter [m]")
    mean: float | None = Field(None, gt=0, description="normal/lognormal: mean or median diameter [m]")
    std: float | None = Field(None, gt=0, description="normal: standard deviation [m]")
    sigma: float | None = Field(None, gt=1.0, description="lognormal: geometric standard deviation [-]")
    d_min: float | None = Field(None, gt=0, description="truncation [m]")
    d_max: float | None = Field(None, gt=0, description="truncation [m]")
    diameters: list[float] | None = Field(None, description="table: diameters [m]")
    cumulative: list[float] | None = Field(None, description="table: cumulative fraction 0..1")
    basis: Literal["number", "mass"] = "number"

    @model_validator(mode="after")
    def _complete(self):
        need = {"mono": ["diameter"], "normal": ["mean", "std"], "lognormal": ["mean", "sigma"],
                "table": ["diameters", "cumulative"]}[self.kind]
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"size kind {self.kind!r} needs {', '.join(missing)}")
        return self


class RegionSpec(Strict):
    type: Literal["box", "cylinder", "frustum", "sphere", "named"] = "box"
    name: str | None = Field(None, min_length=1, description="named: a region of the [apparatus] (e.g. \"bed\")")
    lo: Vec3 | None = None
    hi: Vec3 | None = None
    center: Vec3 | None = None
    axis: Vec3 = [0.0, 0.0, 1.0]
    radius: float | None = Field(None, gt=0)
    r_bottom: float | None = Field(None, ge=0)
    r_top: float | None = Field(None, ge=0)
    z_min: float | None = None
    z_max: float | None = None

    @model_validator(mode="after")
    def _named(self):
        if (self.type == "named") != (self.name is not None):
            raise ValueError("give name exactly when type = \"named\" (a region of the [apparatus])")
        return self


class TransformSpec(Strict):
    """Placement of the particles read from a file, applied after the length unit in this
    order: scale about the origin, rotate about an axis through a centre, shift."""

    scale: Positive = Field(1.0, description="factor on positions, diameters and velocities [-]")
    rotate_axis: Vec3 = Field([0.0, 0.0, 1.0], description="rotation axis (right-handed)")
    rotate_angle: float = Field(0.0, description="rotation angle [deg]")
    rotate_center: Vec3 = Field([0.0, 0.0, 0.0], description="a point on the rotation axis [m]")
    shift: Vec3 = Field([0.0, 0.0, 0.0], description="translation applied last [m]")

    @model_validator(mode="after")
    def _axis(self):
        if self.rotate_angle != 0.0 and not any(c != 0.0 for c in self.rotate_axis):
            raise ValueError("rotate_axis must not be the zero vector")
        return self


PARTICLE_FILE_FORMATS = ("auto", "csv", "tsv", "vtp", "results", "liggghts")


class ParticleBlock(Strict):
    """A group of particles: either a fill of ``region`` (``count``, ``size``, ``method``)
    or the particles of ``file`` (then ``region``, if given, keeps only those whose
    centre lies in it)."""

    name: str = "particles"
    material: str = Field(..., description="material of the group (file: of the particles "
                          "without a material column)")
    count: int | None = Field(None, ge=1, le=100_000_000, description="number of particles "
                              "(a lattice fill without it fills the whole region)")
    size: SizeSpec | None = Field(None, description="size distribution (fill only)")
    region: RegionSpec | None = Field(None, description="region to fill; with file: a filter "
                                      "on the particle centres (optional)")
    method: Literal["random", "lattice"] = Field("random", description="random non-overlapping or lattice fill")
    lattice: Literal["sc", "hcp"] = Field("sc", description="lattice fill: simple cubic or "
                                          "hexagonal close packed (ABAB along z)")
    spacing: float | None = Field(None, gt=0, description="lattice fill: nearest-neighbour centre "
                                  "distance [m] (>= the largest diameter); default 1.02 x it")
    velocity: Vec3 = Field([0.0, 0.0, 0.0], description="initial velocity [m/s] (file: of the "
                           "particles without velocity columns)")
    fixed: bool = Field(False, description="the particles never move (a fixed packed bed)")
    file: str | None = Field(None, min_length=1, description="particle file, relative to the case "
                             "file: CSV/TSV, .vtp, a results directory or results.h5, a LIGGGHTS dump")
    format: Literal["auto", "csv", "tsv", "vtp", "results", "liggghts"] = Field(
        "auto", description="file format (auto: from the extension)")
    time: float | None = Field(None, ge=0, description="results file: snapshot time [s] "
                               "(default: the last)")
    unit: Literal["m", "cm", "mm", "um"] = Field("m", description="length unit of the file")
    transform: TransformSpec | None = Field(
        None, description="scale, rotation and shift of the file's particles (default: none)")
    type_materials: list[str] | None = Field(
        None, min_length=1, description="LIGGGHTS dump: material of atom type 1, 2, ... "
        "(default: all of the group's material)")
    max_overlap: float = Field(0.05, ge=0.0, le=1.0, description="file: largest accepted "
                               "overlap of two particles or a particle and a wall, as a "
                               "fraction of the smaller diameter [-] (larger: error)")

    @model_validator(mode="after")
    def _fill_or_file(self):
        # keys set to other than their defaults (a resolved case written by dump_case
        # holds every key, so "given" cannot be told from "set to the default")
        fill = [k for k, default in (("count", None), ("size", None), ("method", "random"),
                                     ("lattice", "sc"), ("spacing", None))
                if getattr(self, k) != default]
        if self.file is not None:
            if fill:
                raise ValueError(f"{', '.join(fill)}: not used with file (the particles come "
                                 "from the file; region filters them)")
            if self.time is not None and self.format not in ("auto", "results"):
                raise ValueError(f"time selects a snapshot of a results file; format "
                                 f"{self.format!r} has none")
            return self
        bad = [k for k, default in (("format", "auto"), ("time", None), ("unit", "m"),
                                    ("transform", None), ("type_materials", None))
               if getattr(self, k) != default]
        if bad:
            raise ValueError(f"{', '.join(bad)}: only used with file = \"...\"")
        missing = [k for k in ("size", "region") if getattr(self, k) is None]
        if self.count is None and self.method != "lattice":
            missing.insert(0, "count")
        if missing:
            raise ValueError(f"a fill needs {', '.join(missing)} (or give file = \"...\")")
        if self.method != "lattice" and (self.lattice != "sc" or self.spacing is not None):
            raise ValueError("lattice and spacing are options of method = \"lattice\"")
        return self


class FromRunSpec(Strict):
    """Start from another run's particles (``granulab run CASE --from DIR[:TIME]``)."""

    dir: str = Field(..., min_length=1, description="results directory of the earlier run "
                     "(relative to the case file)")
    time: float | None = Field(None, ge=0, description="snapshot time [s] (default: the last)")
    contacts: bool = Field(False, description="also take the contact history (tangential "
                           "and rolling springs) from the run's checkpoint at that time")


class PourSpec(Strict):
    """Continuous insertion of particles into a region at a rate."""

    name: str = "pour"
    material: str
    size: SizeSpec
    region: RegionSpec
    rate: float | None = Field(None, gt=0, description="particles per second [1/s]")
    mass_rate: float | None = Field(None, gt=0, description="mass flow [kg/s] (alternative to rate)")
    velocity: Vec3 = Field([0.0, 0.0, 0.0], description="velocity of inserted particles [m/s]")
    start: float = Field(0.0, ge=0, description="start time [s]")
    stop: float | None = Field(None, gt=0, description="stop time [s] (default: never)")
    interval: Positive = Field(1e-3, description="insertion is attempted every interval [s]")

    @model_validator(mode="after")
    def _one_rate(self):
        if (self.rate is None) == (self.mass_rate is None):
            raise ValueError("give exactly one of rate [1/s] or mass_rate [kg/s]")
        return self


class OutletSpec(Strict):
    """Particles whose centre enters the region are removed and counted."""

    name: str = "outlet"
    region: RegionSpec
    interval: Positive = Field(1e-3, description="removal is checked every interval [s]")


class OutputSettings(Strict):
    vtk: bool = Field(True, description="write particles/*.vtp (+ fluid/*.vtr) with .pvd series")
    hdf5: bool = Field(True, description="write results.h5 (series, snapshots, events)")
    report: bool = Field(True, description="write report.html at the end")


class ParallelSettings(Strict):
    """How `mpirun -n N granulab run` splits the particles over the ranks (docs/parallel.md)."""

    axis: Literal["x", "y", "z"] = Field("z", description="axis the slabs are cut along (at particle-count quantiles)")
    rebalance: Positive = Field(
        0.1, description="count imbalance max/mean - 1 above which the cuts move to the current quantiles "
        "(checked at every neighbour rebuild) [-]")
    check: bool = Field(False, description="assert the exact totals of particles, mass and liquid at every "
                        "rebuild (an allgather of the owned arrays: for debugging)")
    gas: Literal["replicated", "slabs"] = Field(
        "replicated", description="the gas cells: \"replicated\" (every rank steps the whole gas grid) or "
        "\"slabs\" (each rank steps its slab of cells, the particle slabs' cuts moved to the cell edges, "
        "the gas moving with them; docs/parallel.md)")
    cell_weight: float = Field(
        3.0, ge=0.0, le=1e6, description="gas = \"slabs\": the work of one gas cell per DEM step in particles' (the cuts "
        "split particles + cell_weight x cells evenly; 0: the particle counts alone; measured 3-5 on "
        "the seed top spray and a coupled bed, 2 cores) [-]")


class Case(Strict):
    """A complete simulation case (the TOML file maps onto this one-to-one)."""

    case: CaseInfo = Field(default_factory=CaseInfo)
    run: RunSettings
    domain: Domain
    dem: DEMSettings = Field(default_factory=DEMSettings)
    materials: list[MaterialSpec] = Field(..., min_length=1)
    interactions: list[InteractionSpec] = Field(..., min_length=1)
    walls: list[WallSpec] = Field(default_factory=list)
    particles: list[ParticleBlock] = Field(default_factory=list)
    from_run: FromRunSpec | None = Field(
        None, description="initial particles (positions, velocities, spins, materials) from "
        "another run; [[particles]] groups are added to them")
    pour: list[PourSpec] = Field(default_factory=list)
    outlets: list[OutletSpec] = Field(default_factory=list)
    output: OutputSettings = Field(default_factory=OutputSettings)
    gas: GasSection | None = Field(
        None, description="gas phase on a Cartesian grid over [domain] (omit for a DEM-only run)")
    coupling: CouplingSection = Field(
        default_factory=CouplingSection, description="gas-particle coupling (used when [gas] is given)")
    apparatus: ApparatusSection | None = Field(
        None, description="a parametrised granulator whose walls, gas boundaries and regions join the case's")
    spray: SpraySection | None = Field(None, description="spray zone, nozzles and liquid deposition (omit: no spray)")
    analysis: AnalysisSection = Field(default_factory=AnalysisSection, description="online analytics: compartments, sampling")
    wet: WetSection | None = Field(None, description="liquid on the particles for wet contacts (liquid "
                                   "bridges: [dem] cohesion = \"liquid_bridge\"; wet restitution)")
    parallel: ParallelSettings | None = Field(
        None, description="MPI domain decomposition settings (omit: the defaults; used only under mpirun)")
    thermal: ThermalSection | None = Field(
        None, description="heat and mass transfer, film drying, layering growth (omit: isothermal, no drying)")

    # set by the loader: where relative paths are resolved and errors are reported
    source: str | None = Field(None, exclude=True, description="file the case was read from")

    @classmethod
    def from_toml(cls, path) -> "Case":
        """Read a TOML case file (errors name the file, key, value and allowed range)."""
        return load_case(path)

    def to_toml(self) -> str:
        """The resolved case as TOML text."""
        return dump_case(self)

    @model_validator(mode="after")
    def _cross_refs(self):
        names = [m.name for m in self.materials]
        if len(set(names)) != len(names):
            raise ValueError(f"materials: duplicate material names {names}")
        for k, it in enumerate(self.interactions):
            for m in it.materials:
                if m not in names:
                    raise ValueError(f"interactions.{k}.materials: unknown material {m!r}; defined: {', '.join(names)}")
        for k, w in enumerate(self.walls):
            if w.material not in names:
                raise ValueError(f"walls.{k}.material: unknown material {w.material!r}; defined: {', '.join(names)}")
        for k, p in enumerate(self.particles):
            if p.material not in names:
                raise ValueError(f"particles.{k}.material: unknown material {p.material!r}; defined: {', '.join(names)}")
            for m in p.type_materials or ():
                if m not in names:
                    raise ValueError(f"particles.{k}.type_materials: unknown material {m!r}; defined: {', '.join(names)}")
        for k, p in enumerate(self.pour):
            if p.material not in names:
                raise ValueError(f"pour.{k}.material: unknown material {p.material!r}; defined: {', '.join(names)}")
        pairs = {frozenset(it.materials) for it in self.interactions}
        used = sorted({p.material for p in self.particles} | {p.material for p in self.pour}
                      | {m for p in self.particles for m in (p.type_materials or ())})
        partners = set(used) | {w.material for w in self.walls}
        for a in used:
            for b in sorted(partners):
                if frozenset((a, b)) not in pairs:
                    raise ValueError(
                        f"interactions: missing material pair [{a!r}, {b!r}]; every particle "
                        "material needs an [[interactions]] entry with every particle and wall material")
        if self.dem.normal == "linear":
            for k, it in enumerate(self.interactions):
                if it.stiffness is None:
                    raise ValueError(f"interactions.{k}.stiffness: required by the linear normal model (k_n > 0 N/m)")
        return self


def _resolve_paths(case: Case, file: str | None) -> Case:
    """Particle files and the ``from_run`` directory relative to the case file become
    absolute, so the resolved case stored in a results directory (and ``--resume``)
    finds them again."""
    if not file:
        return case
    case_dir = Path(file).parent
    for blk in case.particles:
        if blk.file is not None and not Path(blk.file).is_absolute():
            blk.file = str((case_dir / blk.file).resolve())
    fr = case.from_run
    if fr is not None and not Path(fr.dir).is_absolute():
        fr.dir = str((case_dir / fr.dir).resolve())
    return case


def case_from_dict(data: dict, file: str | None = None) -> Case:
    """A :class:`Case` from a parsed TOML dict (errors name ``file``, the key and value)."""
    return _resolve_paths(model_from_dict(Case, data, file), file)


def load_case(path) -> Case:
    """Parse a TOML case file; raises :class:`~granulab.errors.CaseError` with
    file/key/value on error."""
    return _resolve_paths(load_model(Case, path), str(path))


def dump_case(case: Case) -> str:
    """The resolved case as TOML text (round-trips through :func:`load_case`)."""
    return dump_model(case)
