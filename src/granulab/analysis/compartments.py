"""Particle counts and particle transfer between compartments (002 §3.1.1, §4, Fig 4.9).

002 divides the granulator into a bottom compartment (below the end of the spray zone)
and a top compartment (the rest, holding the spray zone), saves compartment averages
every 0.005 s and tracks "the particles passing through" an internal interface between
them (Fig 4.9: "average number of particles transferred between compartments", bottom to
top and top to bottom).  Offline, from sampled compartment membership, a transfer i -> j
is a particle in compartment i at sample k - 1 and in j != i at sample k; a particle
that crosses and re-crosses the interface between two samples is not seen, so sample at
least as often as the shortest stay.
"""
from __future__ import annotations

import numpy as np

from .validation import AnalysisInputError, as_index_array, as_times

__all__ = ["compartment_counts_and_fluxes"]


def compartment_counts_and_fluxes(times, compartment, n_compartments: int, fields=None) -> dict:
    """Counts per compartment, transfers between compartments and compartment means (002 Fig 4.9).

    ``times`` (T,) [s]; ``compartment`` (T, N) int: each particle's compartment at each
    sample, ``0 .. n_compartments - 1`` (< 0: in none, e.g. not yet inserted; moves from
    or to "none" are not transfers); ``fields``: optional ``{name: (T, N) array}`` of
    per-particle quantities (e.g. speed [m/s], temperature [K]).  Returns

    * ``counts`` (T, n_c) int64: particles in each compartment;
    * ``transfers`` (T - 1, n_c, n_c) int64: ``[k - 1, i, j]`` particles in i at sample
      k - 1 and in j at sample k (diagonal 0);
    * ``transfers_total`` (n_c, n_c) int64, summed over the samples, and
      ``transfer_rate`` (n_c, n_c) [1/s] = total / (t_end - t_0) (particles per second
      from i to j: 002 Fig 4.9 bottom -> top and top -> bottom);
    * ``net_rate`` (n_c, n_c) [1/s] = rate[i, j] - rate[j, i];
    * ``mean_<name>`` (T, n_c) for each field: mean over the particles in the compartment
      (NaN where empty); ``times`` (T,).
    """
    t = as_times(times, "times", min_count=1)
    n_c = int(n_compartments)
    if n_c < 1:
        raise AnalysisInputError(f"n_compartments must be >= 1, got {n_compartments}")
    comp = np.asarray(compartment)
    if comp.ndim != 2 or comp.shape[0] != t.size:
        raise AnalysisInputError(f"compartment must have shape (T={t.size}, N), got {comp.shape}")
    comp = as_index_array(comp, comp.shape, "compartment", n_c)
    n_t = t.size
    counts = np.zeros((n_t, n_c), dtype=np.int64)
    for c in range(n_c):
        counts[:, c] = (comp == c).sum(axis=1)

    transfers = np.zeros((max(n_t - 1, 0), n_c, n_c), dtype=np.int64)
    if n_t > 1:
        a, b = comp[:-1], comp[1:]
        moved = (a != b) & (a >= 0) & (b >= 0)
        k, p = np.nonzero(moved)
        np.add.at(transfers, (k, a[k, p], b[k, p]), 1)
    total = transfers.sum(axis=0)
    span = float(t[-1] - t[0])
    rate = total / span if span > 0.0 else np.full((n_c, n_c), np.nan)
    out = {"times": t.copy(), "counts": counts, "transfers": transfers, "transfers_total": total,
           "transfer_rate": rate, "net_rate": rate - rate.T}

    for name, values in (fields or {}).items():
        f = np.asarray(values, dtype=np.float64)
        if f.shape != comp.shape:
            raise AnalysisInputError(f"field {name!r} must have shape {comp.shape}, got {f.shape}")
        mean = np.full((n_t, n_c), np.nan)
        for c in range(n_c):
            mask = comp == c
            s = np.where(mask, f, 0.0).sum(axis=1)
            mean[:, c] = np.where(counts[:, c] > 0, s / np.maximum(counts[:, c], 1), np.nan)
        out[f"mean_{name}"] = mean
    return out
