"""Slab decomposition of the particles by space (pure NumPy, no MPI).

The domain is cut along one axis into ``n_ranks`` slabs; rank r owns the particles with
``cuts[r] <= x[axis] < cuts[r+1]`` (``cuts[0] = -inf``, ``cuts[-1] = +inf``).  The cuts sit
at particle-count quantiles (a fluidised bed is bottom-heavy: equal-width slabs would
leave the freeboard ranks idle) and are recomputed when the count imbalance
max_r N_r / mean_r N_r - 1 exceeds a threshold (:func:`imbalance`).

A particle is a *ghost* on rank s != owner when it lies within ``cutoff`` of slab s:
``cuts[s] - cutoff <= x < cuts[s+1] + cutoff``; with cutoff = 2 r_max + reach + skin every
pair of the Verlet list (|x_i - x_j| < r_i + r_j + reach + skin) that straddles a cut has
each particle as a ghost on the other's rank, so every owned particle sees all of its
candidate partners until the next rebuild (both move less than skin/2 in between).
"""
from __future__ import annotations

import numpy as np

#: the axes a slab decomposition may cut along
AXES = {"x": 0, "y": 1, "z": 2}


def quantile_cuts(coord: np.ndarray, n_ranks: int) -> np.ndarray:
    """(n_ranks + 1,) slab bounds [m] putting equal particle counts (to one particle) in
    each slab: the interior cuts lie half way between the sorted coordinates at the
    count quantiles k N / n_ranks; the outer bounds are -inf, +inf.

    coord: (N,) positions along the cut axis [m] of all particles.
    """
    if n_ranks < 1:
        raise ValueError(f"n_ranks must be >= 1, got {n_ranks}")
    cuts = np.empty(n_ranks + 1)
    cuts[0], cuts[-1] = -np.inf, np.inf
    c = np.sort(np.asarray(coord, dtype=np.float64))
    n = c.shape[0]
    for k in range(1, n_ranks):
        m = (k * n) // n_ranks
        if n == 0:
            cuts[k] = 0.0
        elif m <= 0:
            cuts[k] = c[0]
        elif m >= n:
            cuts[k] = np.nextafter(c[-1], np.inf)
        else:
            cuts[k] = 0.5 * (c[m - 1] + c[m]) if c[m] > c[m - 1] else c[m]
    return cuts


def owner_rank(coord: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """(N,) int rank owning each coordinate: the r with cuts[r] <= coord < cuts[r+1]."""
    return np.searchsorted(cuts, np.asarray(coord, dtype=np.float64), side="right").astype(np.int64) - 1


def ghost_mask(coord: np.ndarray, owner: np.ndarray, cuts: np.ndarray, rank: int,
               cutoff: float) -> np.ndarray:
    """(N,) bool: the particles (owned elsewhere) that are ghosts on ``rank``: within
    ``cutoff`` [m] of its slab [cuts[rank], cuts[rank+1])."""
    c = np.asarray(coord, dtype=np.float64)
    return (owner != rank) & (c >= cuts[rank] - cutoff) & (c < cuts[rank + 1] + cutoff)


def imbalance(counts) -> float:
    """max N_r / mean N_r - 1 of the per-rank particle counts (0 = perfectly balanced)."""
    counts = np.asarray(counts, dtype=np.float64)
    mean = counts.mean() if counts.size else 0.0
    return float(counts.max() / mean - 1.0) if mean > 0 else 0.0


def cell_edge_cuts(coord: np.ndarray, n_ranks: int, origin: float, h: float, n_cells: int,
                   min_cells: int, layer_weight: float = 0.0) -> np.ndarray:
    """(n_ranks + 1,) slab bounds [m] on the edges of a gas grid's cells (the gas slabs
    of the particle slabs, when the gas cells are split too: :mod:`.slabcoupling`), at
    least ``min_cells`` cells apart.  The outer bounds are -inf, +inf.

    ``layer_weight`` = 0: the count quantiles of :func:`quantile_cuts` moved to the
    nearest cell edge.  ``layer_weight`` > 0: the edges that split the work
    W(k) = (particles in cell layers < k) + layer_weight k (a cell layer's gas work in
    particle units) most evenly: the first edge where W reaches r W(n) / n_ranks, or the
    one before it where that is nearer.  A fluidised bed is bottom-heavy in particles but
    its gas cells fill the whole column: cut at the particle counts alone, the freeboard
    rank steps most of the gas.

    coord: (N,) positions along the cut axis [m]; origin [m], h [m], n_cells: the grid's
    lower corner, spacing and cell count along that axis.  ValueError when ``n_cells <
    n_ranks * min_cells``."""
    if n_cells < n_ranks * min_cells:
        raise ValueError(f"{n_cells} gas cells along the cut axis cannot hold {n_ranks} slabs "
                         f"of >= {min_cells} cells")
    if layer_weight > 0.0:
        layer = np.clip(np.floor((np.asarray(coord, dtype=np.float64) - origin) / h), 0,
                        n_cells - 1).astype(np.int64)
        work = np.concatenate([[0.0], np.cumsum(np.bincount(layer, minlength=n_cells)
                                                 + float(layer_weight))])
        target = work[-1] * np.arange(1, n_ranks) / n_ranks
        k = np.searchsorted(work, target)           # first edge with W >= target
        nearer = (k > 0) & (target - work[np.maximum(k - 1, 0)] < work[np.minimum(k, n_cells)] - target)
        k = np.where(nearer, k - 1, k).astype(np.int64)
    else:
        q = quantile_cuts(coord, n_ranks)[1:-1]
        k = np.rint((q - origin) / h)
        k = np.nan_to_num(k, posinf=n_cells, neginf=0).astype(np.int64)
    k = np.clip(k, 0, n_cells)
    for r in range(k.size):  # at least min_cells above the previous edge ...
        k[r] = max(k[r], (k[r - 1] if r else 0) + min_cells)
    for r in range(k.size - 1, -1, -1):  # ... and below the next one
        k[r] = min(k[r], (k[r + 1] if r + 1 < k.size else n_cells) - min_cells)
    cuts = np.empty(n_ranks + 1)
    cuts[0], cuts[-1] = -np.inf, np.inf
    cuts[1:-1] = origin + k * h
    return cuts
