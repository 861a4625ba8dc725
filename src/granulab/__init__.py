"""granulab: GPU-native multi-scale simulator for fluidised-bed spray granulation.

Public API (see docs/): ``Case``, ``Simulation``, ``Results``, ``get_backend``.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .backend import get_backend  # noqa: E402

__all__ = ["__version__", "get_backend"]
