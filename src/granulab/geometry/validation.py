"""Input checks shared by the geometry classes; every failure names the field and range."""
from __future__ import annotations

import math

import numpy as np

from ..errors import CaseError


class GeometryError(CaseError):
    """An invalid geometric parameter (the message names the field and allowed range).

    A :class:`~granulab.errors.CaseError`, hence a ``ValueError`` (bad input, exit code 2).
    """


def as_point(value, field: str, owner: str) -> np.ndarray:
    """``value`` as a finite float64 array of shape (3,)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{owner}.{field} must be 3 finite numbers, got {value!r}") from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"{owner}.{field} must be 3 finite numbers, got {value!r}")
    return arr


def as_unit_vector(value, field: str, owner: str) -> np.ndarray:
    """``value`` normalised to unit length; a zero (or non-finite) vector is an error."""
    arr = as_point(value, field, owner)
    norm = float(np.linalg.norm(arr))
    if not norm > 1e-300:
        raise GeometryError(f"{owner}.{field} must be a non-zero vector, got {value!r}")
    return arr / norm


def as_float(value, field: str, owner: str, *, low: float = -math.inf, high: float = math.inf,
             low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a finite float inside [low, high] (or the open variants)."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{owner}.{field} must be a number, got {value!r}") from exc
    lo_ok = (x > low) if low_open else (x >= low)
    hi_ok = (x < high) if high_open else (x <= high)
    if not (math.isfinite(x) and lo_ok and hi_ok):
        lb = "(" if low_open else "["
        rb = ")" if high_open else "]"
        raise GeometryError(f"{owner}.{field} = {value!r} is outside the allowed range {lb}{low}, {high}{rb}")
    return x


SIDES = ("inside", "outside", "both")


def as_side(value, owner: str, allowed: tuple[str, ...] = SIDES) -> str:
    """One of ``allowed`` (default 'inside' | 'outside' | 'both')."""
    if value not in allowed:
        raise GeometryError(f"{owner}.side = {value!r}; allowed: {', '.join(allowed)}")
    return value
