"""The gas-phase model: grid, gas properties, boundaries, jets, numerics (validated).

``GasModel`` is what the apparatus builders produce from a case; ``GasSolver(model,
backend)`` (solver.py) allocates the state on the device and steps it.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .boundary import BoundaryArrays, BoundarySpec, Jet, build_boundary_arrays
from .errors import CFDInputError
from .grid import StaggeredGrid, check_geometry_resolution, fluid_fraction_from
from .pressure import PressureSettings, check_periodic_shape
from .stencil import scheme_code
from .turbulence import make_turbulence_model

log = logging.getLogger(__name__)

TIME_SCHEMES = ("ab2", "euler", "semi_implicit")


def _in_range(value, key, lo, hi, unit, lo_open=True):
    v = float(value)
    ok = np.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        raise CFDInputError(key, value, f"{'>' if lo_open else '>='} {lo:g} and <= {hi:g} {unit}")
    return v


@dataclass
class GasProperties:
    """Constant gas properties (air at 20 °C by default).

    density [kg/m³], viscosity (dynamic) [Pa s], heat_capacity c_p [J/kg/K],
    thermal_conductivity [W/m/K], vapour_diffusivity [m²/s], turbulent Prandtl and
    Schmidt numbers [-].
    """

    density: float = 1.204
    viscosity: float = 1.81e-5
    heat_capacity: float = 1006.0
    thermal_conductivity: float = 0.0257
    vapour_diffusivity: float = 2.5e-5
    turbulent_prandtl: float = 0.85
    turbulent_schmidt: float = 0.7

    def validate(self) -> None:
        _in_range(self.density, "gas.density", 0.0, 1e4, "kg/m³")
        _in_range(self.viscosity, "gas.viscosity", 0.0, 1e3, "Pa s")
        _in_range(self.heat_capacity, "gas.heat_capacity", 0.0, 1e6, "J/kg/K")
        _in_range(self.thermal_conductivity, "gas.thermal_conductivity", 0.0, 1e4, "W/m/K",
                  lo_open=False)
        _in_range(self.vapour_diffusivity, "gas.vapour_diffusivity", 0.0, 1.0, "m²/s",
                  lo_open=False)
        _in_range(self.turbulent_prandtl, "gas.turbulent_prandtl", 0.0, 10.0, "")
        _in_range(self.turbulent_schmidt, "gas.turbulent_schmidt", 0.0, 10.0, "")

    @property
    def kinematic_viscosity(self) -> float:
        return self.viscosity / self.density

    @property
    def thermal_diffusivity(self) -> float:
        return self.thermal_conductivity / (self.density * self.heat_capacity)


@dataclass
class GasModel:
    """Everything the gas solver needs, validated on construction.

    geometry : (nx, ny, nz) open-volume fraction in [0, 1], a ``contains(points)->bool``
        callable, or None (all gas); cells below ``solid_below`` are solid.
    boundaries : InletZone / Outlet / Wall / MovingWall specs (boundary.py)
    jets : internal inlets (nozzle gas)
    gravity : [m/s²]
    turbulence : registry name ('laminar', 'smagorinsky') and its parameters
    momentum_scheme, scalar_scheme : 'central' | 'upwind' | 'tvd'
    time_scheme : 'ab2' (Adams-Bashforth 2 for advection + diffusion) | 'euler' |
        'semi_implicit' (backward Euler for upwind advection, diffusion and drag, the
        scheme's higher-order part deferred; cfd/momentum.py)
    cfl : target Courant number of the automatic time step of the explicit schemes
        (0 < cfl <= 1)
    implicit_cfl : target Courant number of 'semi_implicit' (0 < . <= 50)
    implicit_sweeps : most Jacobi sweeps of its momentum system per step
    implicit_tolerance : relative (Jacobi-preconditioned 2-norm) residual of that system
        relative to |u*| (2-norms, 1e-12 .. 1e-2).  Default 1e-4: on the nozzle jet of
        tests/test_semi_implicit.py at C = 2 it moves the velocity field by 7.2e-4
        (relative L2) from the 1e-8 solve, 1.4 % of the scheme's own time error there
        (5.2 % against AB2), with 5.8 instead of 13.7 sweeps a step; 1e-3 moves it by
        5.8e-3 (11 %), 1e-2 by 6.1e-2 (error 9.2 %).
    cfl_abort : a step whose Courant number exceeds this raises CFDDivergenceError
        ('semi_implicit': this times implicit_cfl / cfl)
    dt_max : upper bound of the automatic time step [s]
    transport_scalars : solve temperature and humidity
    """

    grid: StaggeredGrid
    gas: GasProperties = field(default_factory=GasProperties)
    boundaries: Sequence[BoundarySpec] = ()
    jets: Sequence[Jet] = ()
    geometry: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None
    gravity: Sequence[float] = (0.0, 0.0, -9.81)
    turbulence: str = "laminar"
    turbulence_params: dict[str, Any] = field(default_factory=dict)
    momentum_scheme: str = "tvd"
    scalar_scheme: str = "tvd"
    time_scheme: str = "ab2"
    pressure: PressureSettings = field(default_factory=PressureSettings)
    initial_velocity: Sequence[float] = (0.0, 0.0, 0.0)
    initial_temperature: float = 293.15
    initial_humidity: float = 0.0
    transport_scalars: bool = True
    cfl: float = 0.5
    cfl_abort: float = 2.0
    implicit_cfl: float = 2.0
    implicit_sweeps: int = 30
    implicit_tolerance: float = 1e-4
    dt_max: float = 1e-2
    solid_below: float = 0.01
    min_open_cells: int = 8
    arrays: BoundaryArrays = field(init=False, repr=False)
    open_fraction: np.ndarray = field(init=False, repr=False)

    @property
    def semi_implicit(self) -> bool:
        return self.time_scheme == "semi_implicit"

    @property
    def target_cfl(self) -> float:
        """Courant number the automatic time step aims at [-]."""
        return self.implicit_cfl if self.semi_implicit else self.cfl

    @property
    def abort_cfl(self) -> float:
        """Courant number above which a step aborts [-]."""
        return self.cfl_abort * (self.implicit_cfl / self.cfl if self.semi_implicit else 1.0)

    def __post_init__(self):
        self.gas.validate()
        self.pressure.validate()
        check_periodic_shape(self.grid)
        g = np.asarray(self.gravity, float)
        if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) > 1e3:
            raise CFDInputError("gravity", tuple(np.atleast_1d(g)), "a 3-vector, |g| <= 1000 m/s²")
        self.gravity = tuple(g)
        u0 = np.asarray(self.initial_velocity, float)
        if u0.shape != (3,) or not np.all(np.isfinite(u0)):
            raise CFDInputError("initial_velocity", self.initial_velocity, "a finite 3-vector")
        self.initial_velocity = tuple(u0)
        scheme_code(self.momentum_scheme, "numerics.momentum_scheme")
        scheme_code(self.scalar_scheme, "numerics.scalar_scheme")
        if self.time_scheme not in TIME_SCHEMES:
            raise CFDInputError("numerics.time_scheme", self.time_scheme, ", ".join(TIME_SCHEMES))
        make_turbulence_model(self.turbulence, **self.turbulence_params)
        _in_range(self.cfl, "numerics.cfl", 0.0, 1.0, "")
        _in_range(self.cfl_abort, "numerics.cfl_abort", self.cfl, 100.0, "")
        _in_range(self.implicit_cfl, "numerics.implicit_cfl", 0.0, 50.0, "")
        if not (isinstance(self.implicit_sweeps, int) and 1 <= self.implicit_sweeps <= 1000):
            raise CFDInputError("numerics.implicit_sweeps", self.implicit_sweeps,
                                "an integer in [1, 1000]")
        if not (1e-12 <= self.implicit_tolerance <= 1e-2):
            raise CFDInputError("numerics.implicit_tolerance", self.implicit_tolerance,
                                "1e-12 .. 1e-2")
        _in_range(self.dt_max, "numerics.dt_max", 0.0, 1e3, "s")
        _in_range(self.solid_below, "geometry.solid_below", 0.0, 0.5, "")
        _in_range(self.initial_temperature, "initial_temperature", 0.0, 5000.0, "K")
        _in_range(self.initial_humidity, "initial_humidity", 0.0, 1.0, "", lo_open=False)
        self.open_fraction = fluid_fraction_from(self.grid, self.geometry)
        check_geometry_resolution(self.grid, self.open_fraction, self.min_open_cells)
        self.arrays = build_boundary_arrays(
            self.grid, self.open_fraction, self.boundaries, self.jets, self.gas.density,
            self.initial_temperature, self.initial_humidity, self.solid_below)
        if not self.arrays.has_outlet and self.arrays.prescribed_inflow > 0.0:
            raise CFDInputError(
                "boundaries", [b.name for b in self.boundaries],
                "an Outlet whenever gas enters through inlets or jets",
                f"{self.arrays.prescribed_inflow:.3g} m³/s enter a closed domain")
