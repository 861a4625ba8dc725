"""Gas phase: volume-averaged incompressible flow on a staggered grid (DESIGN.md §3).

Public API::

    grid = StaggeredGrid((nx, ny, nz), spacing)
    model = GasModel(grid, boundaries=[InletZone(...), Outlet(...)], jets=[Jet(...)])
    solver = GasSolver(model, get_backend("cpu"))
    diag = solver.step()          # -> Diagnostics
    solver.fields()               # -> dict of cell-centred host arrays
"""
from .boundary import FACES, InletZone, Jet, MovingWall, Outlet, Wall, rotating_velocity
from .errors import CFDDivergenceError, CFDInputError, GridResolutionError, PressureSolveError
from .grid import StaggeredGrid, fluid_fraction_from
from .model import TIME_SCHEMES, GasModel, GasProperties
from .pressure import PRECONDITIONERS, PressureSettings, PressureSolver
from .solver import Diagnostics, FluidState, GasSolver
from .stencil import ADVECTION_SCHEMES
from .turbulence import TURBULENCE_MODELS, make_turbulence_model

__all__ = [
    "ADVECTION_SCHEMES", "CFDDivergenceError", "CFDInputError", "Diagnostics", "FACES",
    "FluidState",
    "GasModel", "GasProperties", "GasSolver", "GridResolutionError", "InletZone", "Jet",
    "MovingWall", "Outlet", "PRECONDITIONERS", "PressureSettings", "PressureSolveError",
    "PressureSolver", "StaggeredGrid", "TIME_SCHEMES", "TURBULENCE_MODELS", "Wall",
    "fluid_fraction_from", "make_turbulence_model", "rotating_velocity",
]
