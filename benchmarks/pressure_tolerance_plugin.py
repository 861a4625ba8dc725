"""pytest plugin: every pressure solve of the session at the tolerance
GRANULAB_PRESSURE_TOLERANCE (issue 16: the validation tests at other tolerances).

    GRANULAB_PRESSURE_TOLERANCE=1e-6 PYTHONPATH=src:benchmarks \\
        python -m pytest -p pressure_tolerance_plugin tests/test_coupling.py -k "terminal or ergun"
"""
from __future__ import annotations

import os

from granulab.cfd import pressure

_TOL = float(os.environ["GRANULAB_PRESSURE_TOLERANCE"])
_init = pressure.PressureSolver.__init__


def _patched(self, grid, active, backend, settings, conductance, singular):
    settings.tolerance = _TOL
    _init(self, grid, active, backend, settings, conductance, singular)


pressure.PressureSolver.__init__ = _patched
