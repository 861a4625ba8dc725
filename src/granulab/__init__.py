"""granulab: GPU-native multi-scale simulator for fluidised-bed spray granulation.

Public API (see docs/): ``Case``, ``Simulation``, ``Results``, ``get_backend``.
"""
from __future__ import annotations

from .parallel import one_blas_thread_per_rank

one_blas_thread_per_rank()  # before numpy loads its BLAS

from ._version import __version__  # noqa: E402
from .backend import get_backend  # noqa: E402
from .config import Case, load_case  # noqa: E402

__all__ = ["__version__", "Case", "Results", "get_backend", "load_case"]


def __getattr__(name):  # lazy: importing granulab stays cheap
    if name == "Simulation":
        from .simulation import Simulation

        return Simulation
    if name == "Results":
        from .results import Results

        return Results
    raise AttributeError(name)
