"""Errors raised by the gas-phase solver.

* :class:`CFDInputError` (a :class:`granulab.errors.CaseError`, hence a ``ValueError``):
  bad input; names the key, the value and the allowed range.  The CLI maps it to exit
  code 2.
* :class:`GridResolutionError`: the grid is too coarse for a geometric feature.
* :class:`CFDDivergenceError`: NaN or a CFL blow-up during a step (exit code 3).
* :class:`PressureSolveError`: the pressure solve did not reach its tolerance.
"""
from __future__ import annotations

from typing import Any

from granulab.errors import CaseError, SimulationDiverged


class CFDInputError(CaseError):
    """Invalid CFD input: ``key`` = ``value`` is outside ``allowed``."""

    def __init__(self, key: str, value: Any, allowed: str, detail: str = ""):
        self.value = value
        self.allowed = allowed
        msg = f"{key} = {value!r} is not allowed; allowed: {allowed}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg, key=key)


class GridResolutionError(CFDInputError):
    """The grid spacing is too coarse to represent a geometric feature."""


class CFDDivergenceError(SimulationDiverged):
    """The gas solution diverged (NaN or CFL far above the stable limit)."""

    def __init__(self, message: str, *, step: int, time: float, max_cfl: float):
        self.step = step
        self.time = time
        self.max_cfl = max_cfl
        super().__init__(f"gas solver diverged at step {step} (t = {time:.6g} s, "
                         f"max CFL = {max_cfl:.3g}): {message}")


class PressureSolveError(SimulationDiverged):
    """The pressure equation did not converge within the iteration limit."""

    def __init__(self, *, iterations: int, residual: float, tolerance: float, step: int = -1):
        self.iterations = iterations
        self.residual = residual
        self.tolerance = tolerance
        self.step = step
        super().__init__(
            f"pressure solve did not converge at step {step}: relative residual "
            f"{residual:.3e} after {iterations} iterations (tolerance {tolerance:.1e}); "
            "reduce dt, check the boundary conditions (an outlet is needed when gas "
            "enters), or raise pressure.max_iterations")
