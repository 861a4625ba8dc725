"""Input checks shared by the offline analysis functions (host side, NumPy).

Every check raises :class:`AnalysisInputError` naming the argument, the shape or value
it got and what is allowed, so a wrong array from ``results.h5`` fails loudly instead of
broadcasting into a wrong statistic.
"""
from __future__ import annotations

import numpy as np


class AnalysisInputError(ValueError):
    """An analysis function got arrays of the wrong shape, order or value range."""


def as_samples(samples, name: str = "samples", min_count: int = 1, positive: bool = False) -> np.ndarray:
    """1-D float64 array of finite samples, at least ``min_count`` of them."""
    x = np.asarray(samples, dtype=np.float64).ravel()
    if x.size < min_count:
        raise AnalysisInputError(f"{name} needs at least {min_count} values, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise AnalysisInputError(f"{name} contains non-finite values")
    if positive and np.any(x <= 0.0):
        raise AnalysisInputError(f"{name} must be > 0 (min is {x.min():g})")
    return x


def as_times(times, name: str = "times", min_count: int = 2) -> np.ndarray:
    """Strictly increasing 1-D float64 times (T,) [s]."""
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size < min_count:
        raise AnalysisInputError(f"{name} must be 1-D with at least {min_count} entries, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise AnalysisInputError(f"{name} must be finite and strictly increasing")
    return t


def as_trajectory(positions, n_times: int, name: str = "positions") -> np.ndarray:
    """Float64 positions (T, N, 3) [m] with T == ``n_times``."""
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[0] != n_times or x.shape[2] != 3:
        raise AnalysisInputError(f"{name} must have shape (T={n_times}, N, 3), got {x.shape}")
    return x


def as_vectors(vectors, n: int | None, name: str) -> np.ndarray:
    """Float64 vectors (n, 3)."""
    v = np.asarray(vectors, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or (n is not None and v.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(n, 3)"
        raise AnalysisInputError(f"{name} must have shape {want}, got {v.shape}")
    return v


def as_axis(axis_point, axis_dir) -> tuple[np.ndarray, np.ndarray]:
    """Axis point (3,) [m] and unit direction (3,) from any non-zero direction."""
    p = np.asarray(axis_point, dtype=np.float64)
    d = np.asarray(axis_dir, dtype=np.float64)
    if p.shape != (3,) or d.shape != (3,):
        raise AnalysisInputError(f"axis_point and axis_dir must have shape (3,), got {p.shape}, {d.shape}")
    norm = float(np.linalg.norm(d))
    if not norm > 0.0:
        raise AnalysisInputError("axis_dir must be non-zero")
    return p, d / norm


def as_edges(edges, name: str) -> np.ndarray:
    """Strictly increasing bin edges (n + 1,), n >= 1."""
    e = np.asarray(edges, dtype=np.float64)
    if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0.0):
        raise AnalysisInputError(f"{name} must be strictly increasing 1-D edges with >= 2 entries")
    return e


def as_index_array(values, shape: tuple[int, ...], name: str, n_max: int) -> np.ndarray:
    """int64 array of the given shape with values < ``n_max`` (negative: 'none')."""
    a = np.asarray(values)
    if a.shape != shape:
        raise AnalysisInputError(f"{name} must have shape {shape}, got {a.shape}")
    if a.size and not np.issubdtype(a.dtype, np.integer):
        if not np.all(a == np.round(a)):
            raise AnalysisInputError(f"{name} must hold integers")
    a = a.astype(np.int64)
    if a.size and a.max() >= n_max:
        raise AnalysisInputError(f"{name} has value {a.max()} >= {n_max}")
    return a
