"""Turn the ``[gas]`` section of a validated case into a :class:`~granulab.cfd.GasModel`.

The grid spans the case's ``[domain]`` box with ``gas.cells`` cells; gravity is
``dem.gravity``; the whole domain is gas (``geometry=None``) unless the case has an
``[apparatus]``, whose open gas volume (``Apparatus.gas_contains``) is voxelised into the
open fraction and whose boundaries and jets join ``gas.boundaries`` and ``gas.jets``.  A
boundary region (box / disk / annulus on a face) becomes a boolean mask over the face
cells (cell centres inside the region).  Errors the gas model raises while it is built come back as
:class:`~granulab.errors.CaseError` naming the case file and the ``gas.`` key.
"""
from __future__ import annotations

import logging
import math
import re

import numpy as np

from granulab.errors import CaseError

from .boundary import FACES, InletZone, Jet, MovingWall, Outlet, Wall, rotating_velocity
from .errors import CFDInputError
from .grid import StaggeredGrid
from .model import GasModel, GasProperties
from .pressure import PressureSettings

log = logging.getLogger(__name__)

_NUMPY_SCALAR = re.compile(r"np\.(?:float|int)\d+\(([^()]*)\)")

# keys of PressureSettings / the turbulence model -> keys of [gas] / [gas.numerics]
_RENAMED = {
    "pressure.tolerance": "gas.numerics.pressure_tolerance",
    "pressure.max_iterations": "gas.numerics.pressure_max_iterations",
    "pressure.preconditioner": "gas.numerics.preconditioner",
    "turbulence.model": "gas.turbulence",
    "turbulence.constant": "gas.smagorinsky_constant",
    "gravity": "dem.gravity",
}


def _face_axes(face: str) -> tuple[int, int, int]:
    """(normal axis, first in-plane axis, second in-plane axis) of a domain face."""
    if face not in FACES:
        raise CFDInputError("face", face, ", ".join(FACES))
    axis = "xyz".index(face[0])
    ta, tb = (a for a in range(3) if a != axis)
    return axis, ta, tb


def face_region_mask(grid: StaggeredGrid, face: str, region=None) -> np.ndarray:
    """Boolean mask of the face cells of ``face`` whose centres lie in ``region``.

    The mask has the face's shape with the axes in x, y, z order (e.g. (nx, ny) for
    'z-' / 'z+'), the layout :class:`~granulab.cfd.InletZone` and the other boundary
    specs take as ``region``.  ``region`` is a
    :class:`~granulab.config.gas_schema.FaceRegion` (or its dict), or None for the whole
    face.  Coordinates [m] are taken in the face plane (the normal one is ignored):
    box ``lo <= c < hi``; disk ``r < radius``; annulus ``inner_radius <= r < radius``.
    """
    axis, ta, tb = _face_axes(face)
    shape = (grid.shape[ta], grid.shape[tb])
    if region is None:
        return np.ones(shape, dtype=bool)
    if isinstance(region, dict):
        from granulab.config.gas_schema import FaceRegion

        region = FaceRegion.model_validate(region)
    A, B = np.meshgrid(grid.centres(ta), grid.centres(tb), indexing="ij")
    if region.type == "box":
        lo, hi = region.lo, region.hi
        return (A >= lo[ta]) & (A < hi[ta]) & (B >= lo[tb]) & (B < hi[tb])
    c = region.center
    r = np.hypot(A - c[ta], B - c[tb])
    mask = r < region.radius
    if region.type == "annulus":
        mask &= r >= region.inner_radius
    return mask


def _region_mask(grid: StaggeredGrid, spec) -> np.ndarray | None:
    """The solver ``region`` of a boundary spec: None (whole face) or a non-empty mask."""
    if spec.region is None:
        return None
    mask = face_region_mask(grid, spec.face, spec.region)
    if not mask.any():
        raise CFDInputError(
            f"boundaries.{spec.name}.region", spec.region.model_dump(exclude_none=True),
            f"a region containing at least one face-cell centre of face {spec.face}",
            f"cell size {grid.spacing} m; enlarge the region or refine gas.cells")
    return mask


def _moving_wall_velocity(case, spec):
    """Constant velocity tuple [m/s] or ω × r of a rotation at ``rpm`` about the face normal."""
    if spec.velocity is not None:
        return tuple(spec.velocity)
    axis = "xyz".index(spec.face[0])
    centre = spec.axis_centre
    if centre is None:
        centre = [0.5 * (lo + hi) for lo, hi in zip(case.domain.lo, case.domain.hi)]
    return rotating_velocity(spec.rpm * 2.0 * math.pi / 60.0, centre, axis)


def _boundary(case, grid: StaggeredGrid, spec):
    """Translate one [[gas.boundaries]] entry into an InletZone / Outlet / Wall / MovingWall."""
    region = _region_mask(grid, spec)
    if spec.type == "inlet":
        return InletZone(spec.name, spec.face, region, velocity=spec.velocity,
                         mass_flow=spec.mass_flow, temperature=spec.temperature,
                         humidity=spec.humidity,
                         schedule=tuple((float(t), float(v)) for t, v in spec.schedule))
    if spec.type == "outlet":
        return Outlet(spec.name, spec.face, region, pressure=spec.pressure,
                      backflow_temperature=spec.backflow_temperature,
                      backflow_humidity=spec.backflow_humidity)
    if spec.type == "moving_wall":
        return MovingWall(spec.name, spec.face, region, velocity=_moving_wall_velocity(case, spec))
    return Wall(spec.name, spec.face, region)


def _check_inlets_disjoint(grid: StaggeredGrid, zones) -> None:
    """Inlet zones on one face must not share face cells (their fluxes would add up)."""
    for face in FACES:
        seen: list[tuple[str, np.ndarray]] = []
        for z in (z for z in zones if z.face == face):
            mask = face_region_mask(grid, face) if z.region is None else z.region
            for other, m in seen:
                shared = int(np.count_nonzero(mask & m))
                if shared:
                    raise CFDInputError(
                        f"boundaries.{z.name}.region", face, "inlet zones that do not overlap",
                        f"it shares {shared} face cells of {face} with inlet '{other}'")
            seen.append((z.name, mask))


def _jet(spec) -> Jet:
    return Jet(spec.name, position=tuple(spec.position), direction=tuple(spec.direction),
               mass_flow=spec.mass_flow, diameter=spec.diameter, temperature=spec.temperature,
               humidity=spec.humidity, radius=spec.radius)


def _properties(section) -> GasProperties:
    return GasProperties(density=section.density, viscosity=section.viscosity,
                         heat_capacity=section.heat_capacity,
                         thermal_conductivity=section.thermal_conductivity,
                         vapour_diffusivity=section.vapour_diffusivity)


def _build(case, section, app) -> GasModel:
    grid = StaggeredGrid.from_bounds(case.domain.lo, case.domain.hi, section.cells,
                                     tuple(section.periodic))
    specs = list(section.boundaries) + (list(app.gas_boundaries) if app is not None else [])
    jets = list(section.jets) + (list(app.jets) if app is not None else [])
    boundaries = [_boundary(case, grid, b) for b in specs]
    _check_inlets_disjoint(grid, [b for b in boundaries if isinstance(b, InletZone)])
    num = section.numerics
    params = {"constant": section.smagorinsky_constant} if section.turbulence == "smagorinsky" else {}
    model = GasModel(
        grid, gas=_properties(section), boundaries=boundaries,
        jets=[_jet(j) for j in jets], geometry=app.gas_contains if app is not None else None,
        gravity=tuple(case.dem.gravity),
        turbulence=section.turbulence, turbulence_params=params,
        momentum_scheme=num.momentum_scheme, scalar_scheme=num.scalar_scheme,
        time_scheme=num.time_scheme,
        pressure=PressureSettings(tolerance=num.pressure_tolerance,
                                  max_iterations=num.pressure_max_iterations,
                                  preconditioner=num.preconditioner),
        initial_velocity=tuple(section.initial_velocity),
        initial_temperature=section.initial_temperature,
        initial_humidity=section.initial_humidity, transport_scalars=section.transport_scalars,
        cfl=num.cfl, cfl_abort=num.cfl_abort, dt_max=num.dt_max,
        implicit_cfl=num.implicit_cfl, implicit_sweeps=num.implicit_sweeps,
        implicit_tolerance=num.implicit_tolerance)
    log.info("gas grid %s cells of %s m, %d boundaries, %d jets", grid.shape,
             tuple(f"{h:.3g}" for h in grid.spacing), len(boundaries), len(jets))
    return model


def _item_key(key: str, section) -> tuple[str, str] | None:
    """('gas.boundaries.<index>...', "boundary '<name>'") for a key naming a boundary or
    jet by name, else None.  Longest names first: a name may itself contain dots."""
    for head, what, items in (("boundaries", "boundary", section.boundaries),
                              ("jets", "jet", section.jets)):
        for k, item in sorted(enumerate(items), key=lambda kv: -len(kv[1].name)):
            stem = f"{head}.{item.name}"
            if key == stem or key.startswith(stem + "."):
                return f"gas.{head}.{k}" + key[len(stem):], f"{what} {item.name!r}"
    return None


def case_key(key: str, section) -> str:
    """The case-file key of a gas-model error key: 'boundaries.<name>.x' ->
    'gas.boundaries.<index>.x', 'grid.*' -> 'gas.cells', 'pressure.tolerance' ->
    'gas.numerics.pressure_tolerance', 'gravity' -> 'dem.gravity', else 'gas.<key>'."""
    if key in _RENAMED:
        return _RENAMED[key]
    item = _item_key(key, section)
    if item is not None:
        return item[0]
    if key == "grid" or key.startswith("grid."):
        return "gas.cells"
    return key if key.startswith("gas.") else "gas." + key


def _case_error(case, section, err: CFDInputError) -> CaseError:
    key = err.key or ""
    text = str(err).removeprefix(f"[{key}] ").removeprefix(f"{key} = ")
    text = _NUMPY_SCALAR.sub(r"\1", text)          # np.float64(0.5) -> 0.5
    item = _item_key(key, section)
    if item is not None:
        text = f"({item[1]}) {text}"
    return CaseError(text, key=case_key(key, section), file=case.source)


def build_gas_model(case) -> GasModel | None:
    """The gas model of ``case`` (a validated :class:`~granulab.config.schema.Case`), or
    None when the case has no ``[gas]`` section.

    Raises :class:`~granulab.errors.CaseError` ("<case file>: [gas.<key>] ...") when
    the gas model refuses the input (e.g. a region outside the face, a jet outside the
    domain, a grid too coarse for an inlet zone).
    """
    section = case.gas
    if section is None:
        return None
    from granulab.apparatus import resolve_apparatus

    app = resolve_apparatus(case)
    try:
        return _build(case, section, app)
    except CFDInputError as err:
        raise _apparatus_error(case, app, err) or _case_error(case, section, err) from err


def _apparatus_error(case, app, err: CFDInputError) -> CaseError | None:
    """A gas-model error about an apparatus boundary or jet, keyed 'apparatus'."""
    if app is None or not err.key:
        return None
    for head, what, items in (("boundaries", "boundary", app.gas_boundaries),
                              ("jets", "jet", app.jets)):
        for item in items:
            stem = f"{head}.{item.name}"
            if err.key == stem or err.key.startswith(stem + "."):
                text = _NUMPY_SCALAR.sub(r"\1", str(err).removeprefix(f"[{err.key}] "))
                return CaseError(f"(apparatus {app.name!r}, {what} {item.name!r}) {text}",
                                 key="apparatus", file=case.source)
    return None
