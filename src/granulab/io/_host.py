"""Bring arrays to the host before writing them (internal)."""
from __future__ import annotations

from typing import Any

import numpy as np


def to_host(a: Any) -> np.ndarray:
    """NumPy view/copy of ``a``: NumPy arrays pass through, CuPy arrays are copied with
    ``.get()``, numba device arrays with ``.copy_to_host()``, scalars/lists via
    ``np.asarray``."""
    if isinstance(a, np.ndarray):
        return a
    module = type(a).__module__ or ""
    if module.startswith("cupy") and hasattr(a, "get"):
        return a.get()
    if hasattr(a, "copy_to_host"):
        return a.copy_to_host()
    return np.asarray(a)


def check_name(kind: str, name: Any) -> str:
    """A dataset/array name: a non-empty string without ``/`` or control characters."""
    if not isinstance(name, str) or not name or "/" in name or any(ord(c) < 32 for c in name):
        raise ValueError(f"{kind} name {name!r} is not allowed: use a non-empty string "
                         "without '/' or control characters")
    return name
