"""Spray-zone passes, residence times and crossing lengths (004 section 3, table 4;
002 section 4.2, Figs 4.11-4.12).

Pass table (what the online spray-zone tracker writes to ``results.h5``; one row per
*completed* pass of a particle through the spray zone):

=========  ========  =====================================================
``pid``    (P,)      particle id, int64
``t_in``   (P,)      time of entering the spray zone [s]
``t_out``  (P,)      time of leaving it [s]
``x_in``   (P, 3)    position of entering [m]
``x_out``  (P, 3)    position of leaving [m]
=========  ========  =====================================================

Residence time of a pass ``tau_alpha = t_out - t_in`` (004: "the time difference between
entering and leaving"); crossing length ``l_alpha = |x_out - x_in|`` (004: "determined
from the two particle locations of entering and leaving the spray zone").

:func:`passes_from_trajectory` recomputes the table offline from sampled positions;
:func:`pass_statistics` gives the table-4 numbers and :func:`batch_standard_errors` the
statistical uncertainty of tau_alpha and alpha; :func:`accumulated_residence` is the
passive-scalar view of 002 (each particle's accumulated time in the spray zone).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .fits import weibull_fit
from .validation import AnalysisInputError, as_edges, as_times, as_trajectory

__all__ = [
    "PASS_TABLE_KEYS",
    "accumulated_residence",
    "accumulated_residence_histogram",
    "batch_standard_errors",
    "crossing_lengths",
    "pass_statistics",
    "passes_from_trajectory",
    "residence_times",
]

#: Keys (and order) of a pass table.
PASS_TABLE_KEYS = ("pid", "t_in", "t_out", "x_in", "x_out")


def residence_times(table) -> np.ndarray:
    """Residence time per pass ``tau_alpha = t_out - t_in`` (P,) [s] (004 section 3)."""
    return np.asarray(table["t_out"], dtype=np.float64) - np.asarray(table["t_in"], dtype=np.float64)


def crossing_lengths(table) -> np.ndarray:
    """Crossing length per pass ``l_alpha = |x_out - x_in|`` (P,) [m] (004 section 3, Fig 10)."""
    d = np.asarray(table["x_out"], dtype=np.float64) - np.asarray(table["x_in"], dtype=np.float64)
    return np.sqrt(np.einsum("ij,ij->i", d, d)) if d.size else np.zeros(0)


def _inside(contains: Callable, points: np.ndarray) -> np.ndarray:
    if points.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    flags = np.asarray(contains(points), dtype=bool)
    if flags.shape != (points.shape[0],):
        raise AnalysisInputError(f"contains(points (M, 3)) must return bool (M,), got shape {flags.shape}")
    return flags


def _bisect_crossings(x0: np.ndarray, x1: np.ndarray, inside0: np.ndarray,
                      contains: Callable, steps: int) -> np.ndarray:
    """Segment parameter s in [0, 1] (M,) of an inside-ness change on ``x0 + s (x1 - x0)``.

    ``inside0`` (M,) is the state at s = 0 (the state at s = 1 is the opposite).  Each
    step halves the bracket [lo, hi] with ``state(lo) = inside0 != state(hi)``; the
    midpoint is returned (error <= 2^-(steps+1) of the segment).
    """
    lo = np.zeros(x0.shape[0])
    hi = np.ones(x0.shape[0])
    dx = x1 - x0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        same = _inside(contains, x0 + mid[:, None] * dx) == inside0
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    return 0.5 * (lo + hi)


def passes_from_trajectory(times, positions, contains: Callable[[np.ndarray], np.ndarray],
                           pids=None, bisection_steps: int = 50, count_initial: bool = False) -> dict:
    """Pass table of a recorded trajectory through a zone (004 section 3, offline).

    ``times`` (T,) [s] strictly increasing; ``positions`` (T, N, 3) [m]; ``contains`` maps
    points (M, 3) [m] to bool (M,) (e.g. ``FrustumRegion.contains``); ``pids`` (N,) ids
    (default ``0..N-1``).  Between consecutive samples a particle moves on a straight
    line at constant speed (linear interpolation); where inside-ness changes, the
    crossing point and time are found by ``bisection_steps`` bisections on the segment
    (error <= 2^-(steps+1) of the segment).  Limits of the sampling: a segment that
    enters and leaves the zone between two samples is not seen, and of several crossings
    on one segment only one is found, so the sampling interval must be short against the
    shortest residence time.

    A particle inside at the first sample has an unknown entry: its first pass is left
    out unless ``count_initial`` (then it enters at ``times[0]``, ``positions[0]``).
    Passes still open at the last sample are not completed and are returned under
    ``"open_passes"`` as ``{"pid" (Q,), "t_in" (Q,) [s], "x_in" (Q, 3) [m]}``.

    Returns the pass table (``PASS_TABLE_KEYS``), rows sorted by particle (column of
    ``positions``), then ``t_in``.
    """
    t = as_times(times, "times", min_count=1)
    x = as_trajectory(positions, t.size)
    n_t, n_p, _ = x.shape
    ids = np.arange(n_p, dtype=np.int64) if pids is None else np.asarray(pids, dtype=np.int64)
    if ids.shape != (n_p,):
        raise AnalysisInputError(f"pids must have shape ({n_p},), got {ids.shape}")
    if bisection_steps < 0:
        raise AnalysisInputError(f"bisection_steps must be >= 0, got {bisection_steps}")
    inside = _inside(contains, x.reshape(-1, 3)).reshape(n_t, n_p)

    # every change of inside-ness between samples k-1 and k: (k, particle)
    k_ev, p_ev = np.nonzero(inside[1:] != inside[:-1])
    k_ev = k_ev + 1
    x0, x1 = x[k_ev - 1, p_ev], x[k_ev, p_ev]
    was_inside = inside[k_ev - 1, p_ev]
    s = _bisect_crossings(x0, x1, was_inside, contains, bisection_steps)
    t_ev = t[k_ev - 1] + s * (t[k_ev] - t[k_ev - 1])
    x_ev = x0 + s[:, None] * (x1 - x0)
    is_entry = ~was_inside

    # particles inside at the first sample: a synthetic entry at t[0] (count_initial)
    # or their first (exit) event is dropped; afterwards every particle's events
    # alternate entry, exit, entry, ...
    start = np.nonzero(inside[0])[0]
    if count_initial and start.size:
        p_ev = np.concatenate([start, p_ev])
        t_ev = np.concatenate([np.full(start.size, t[0]), t_ev])
        x_ev = np.concatenate([x[0, start], x_ev])
        is_entry = np.concatenate([np.ones(start.size, bool), is_entry])
        k_ev = np.concatenate([np.zeros(start.size, np.int64), k_ev])
    order = np.lexsort((k_ev, p_ev))
    p_ev, t_ev, x_ev, is_entry = p_ev[order], t_ev[order], x_ev[order], is_entry[order]
    if not count_initial and start.size and p_ev.size:
        first = np.ones(p_ev.size, bool)
        first[1:] = p_ev[1:] != p_ev[:-1]
        keep = ~(first & ~is_entry)
        p_ev, t_ev, x_ev, is_entry = p_ev[keep], t_ev[keep], x_ev[keep], is_entry[keep]

    entries = np.nonzero(is_entry)[0]
    nxt = entries + 1
    closed = nxt < p_ev.size
    closed[closed] = (p_ev[nxt[closed]] == p_ev[entries[closed]]) & ~is_entry[nxt[closed]]
    e_c, e_o = entries[closed], entries[~closed]
    table = {
        "pid": ids[p_ev[e_c]],
        "t_in": t_ev[e_c],
        "t_out": t_ev[e_c + 1],
        "x_in": x_ev[e_c].reshape(-1, 3),
        "x_out": x_ev[e_c + 1].reshape(-1, 3),
    }
    table["open_passes"] = {"pid": ids[p_ev[e_o]], "t_in": t_ev[e_o], "x_in": x_ev[e_o].reshape(-1, 3)}
    return table


def _check_table(table) -> dict:
    missing = [k for k in PASS_TABLE_KEYS if k not in table]
    if missing:
        raise AnalysisInputError(f"pass table lacks {missing}; needs {list(PASS_TABLE_KEYS)}")
    pid = np.asarray(table["pid"], dtype=np.int64).ravel()
    t_in = np.asarray(table["t_in"], dtype=np.float64).ravel()
    t_out = np.asarray(table["t_out"], dtype=np.float64).ravel()
    n = pid.size
    if t_in.size != n or t_out.size != n:
        raise AnalysisInputError(f"pass table columns differ in length: pid {n}, t_in {t_in.size}, t_out {t_out.size}")
    if np.any(t_out < t_in):
        raise AnalysisInputError("pass table has t_out < t_in")
    x_in = np.asarray(table["x_in"], dtype=np.float64).reshape(-1, 3) if n else np.zeros((0, 3))
    x_out = np.asarray(table["x_out"], dtype=np.float64).reshape(-1, 3) if n else np.zeros((0, 3))
    if x_in.shape != (n, 3) or x_out.shape != (n, 3):
        raise AnalysisInputError(f"x_in/x_out must have shape ({n}, 3), got {x_in.shape}, {x_out.shape}")
    return {"pid": pid, "t_in": t_in, "t_out": t_out, "x_in": x_in, "x_out": x_out}


def _successive_pass_gaps(pid: np.ndarray, t_in: np.ndarray, t_out: np.ndarray):
    """Per particle, between successive passes (by t_in): entry-to-entry times
    ``tau_re = t_in[j+1] - t_in[j]`` and drying-zone times ``t_in[j+1] - t_out[j]`` [s]."""
    order = np.lexsort((t_in, pid))
    p, ti, to = pid[order], t_in[order], t_out[order]
    same = p[1:] == p[:-1]
    return (ti[1:] - ti[:-1])[same], (ti[1:] - to[:-1])[same]


def _mean_or_nan(a: np.ndarray) -> float:
    return float(a.mean()) if a.size else math.nan


def _max_or_nan(a: np.ndarray) -> float:
    return float(a.max()) if a.size else math.nan


def pass_statistics(table, duration: float, n_particles: int) -> dict:
    """Spray-zone pass statistics of 004 table 4 from a pass table, as plain floats [SI].

    ``table``: pass table (module doc); ``duration`` [s] the observation window the
    table covers; ``n_particles`` the number of particles in the bed.  Returns

    * ``n_passes``; ``pass_rate`` total passes per second ``N_alpha`` [1/s] (table 4:
      "Total particle passes 1707 s^-1"); ``passes_per_particle_per_second`` [1/s];
    * ``tau_alpha_mean``, ``tau_alpha_std``, ``tau_alpha_max`` residence time per pass [s];
    * ``l_alpha_mean``, ``l_alpha_max`` crossing length per pass [m];
    * ``recirculation_time_mean`` mean time between successive entries of the same
      particle ``tau_re = tau_alpha + tau_(1-alpha)`` [s] and ``drying_time_mean`` the
      mean time between leaving and re-entering ``tau_(1-alpha)`` [s], over particles
      with >= 2 passes (NaN if none).  Within a finite window these favour short cycles
      (a cycle longer than the window is never seen);
    * ``recirculation_time_from_rate = n_particles / pass_rate`` [s], the renewal-theory
      mean cycle time, unbiased by the window, and ``drying_time_from_rate`` = that minus
      ``tau_alpha_mean``.  Table 4's tau_re is this form: 100 000 / 1707 s^-1 = 58.6 s
      (printed 58.5 s) and 100 000 / 1957 s^-1 = 51.1 s (printed 51.1 s);
    * ``spray_zone_fraction = tau_alpha_mean * pass_rate / n_particles`` [-], the mean
      fraction of the particles inside the spray zone (Little's law).  Table 4's
      "mean solid volume fraction in the spray zone alpha" equals it: 0.0524 * 1707 / 1e5
      = 8.94e-4 (printed 8.9e-4), 0.0404 * 1957 / 1e5 = 7.9e-4 (printed 8e-4); it is the
      alpha of the two-compartment model, ``tau_alpha / (tau_alpha + tau_(1-alpha))``;
    * ``weibull_a`` [s], ``weibull_b`` [-], ``weibull_ks`` [-]: the 004 eq (18) fit of the
      residence times (:func:`granulab.analysis.weibull_fit`; NaN with fewer than 2
      positive residence times or when they are all equal).
    """
    tab = _check_table(table)
    duration = float(duration)
    if not duration > 0.0:
        raise AnalysisInputError(f"duration must be > 0 s, got {duration}")
    if int(n_particles) < 1:
        raise AnalysisInputError(f"n_particles must be >= 1, got {n_particles}")
    n_particles = int(n_particles)
    tau = residence_times(tab)
    length = crossing_lengths(tab)
    n_passes = int(tau.size)
    rate = n_passes / duration
    recirc, drying = _successive_pass_gaps(tab["pid"], tab["t_in"], tab["t_out"])
    tau_mean = _mean_or_nan(tau)
    recirc_rate = n_particles / rate if n_passes else math.nan
    wa = wb = wks = math.nan
    positive = tau[tau > 0.0]
    if positive.size >= 2:
        try:
            fit = weibull_fit(positive)
            wa, wb, wks = fit.a, fit.b, fit.ks_statistic
        except AnalysisInputError:          # all residence times equal: no finite shape
            pass
    return {
        "n_passes": n_passes,
        "duration": duration,
        "n_particles": n_particles,
        "pass_rate": float(rate),
        "passes_per_particle_per_second": float(rate / n_particles),
        "tau_alpha_mean": tau_mean,
        "tau_alpha_std": float(tau.std()) if n_passes else math.nan,
        "tau_alpha_max": _max_or_nan(tau),
        "l_alpha_mean": _mean_or_nan(length),
        "l_alpha_max": _max_or_nan(length),
        "recirculation_time_mean": _mean_or_nan(recirc),
        "drying_time_mean": _mean_or_nan(drying),
        "recirculation_time_from_rate": float(recirc_rate),
        "drying_time_from_rate": float(recirc_rate - tau_mean),
        "spray_zone_fraction": float(tau_mean * rate / n_particles) if n_passes else 0.0,
        "weibull_a": float(wa),
        "weibull_b": float(wb),
        "weibull_ks": float(wks),
    }


def batch_standard_errors(table, t_from: float, t_to: float, n_particles: int,
                          batches: int = 10) -> dict:
    """Standard errors of the mean residence time per pass and of the spray-zone fraction
    over the window [t_from, t_to] [s] by batch means (Law & Kelton, *Simulation Modeling
    and Analysis*, §9.5.3): the window is cut into ``batches`` equal blocks of Δ = (t_to -
    t_from) / batches; each pass belongs to the block of its entry time t_in.  Per block b:
    tau_b = the mean tau_alpha of its passes, alpha_b = (sum of its tau_alpha) /
    (n_particles Δ) (Little's law per block, as ``spray_zone_fraction``).  The standard
    error of a mean over the window is std(block means, ddof=1) / sqrt(B) (B the blocks
    with passes, for tau); correlated passes (a particle re-entering, a slug of particles
    crossing together) are then counted right as long as the blocks are longer than the
    correlation time, which the lag-1 correlation of the block means checks (near 0:
    independent blocks; > ~0.3: blocks too short, the error is underestimated).

    Returns ``tau_alpha_se`` [s], ``alpha_se`` [-], ``batches`` (B used for tau),
    ``batch_length`` [s], ``tau_alpha_batch_lag1`` and ``alpha_batch_lag1`` [-] (NaN with
    fewer than 3 blocks); NaN standard errors with fewer than 2 blocks with passes."""
    tab = _check_table(table)
    t_from, t_to = float(t_from), float(t_to)
    if not t_to > t_from:
        raise AnalysisInputError(f"window [{t_from}, {t_to}] s is empty")
    if int(batches) < 2:
        raise AnalysisInputError(f"batches must be >= 2, got {batches}")
    if int(n_particles) < 1:
        raise AnalysisInputError(f"n_particles must be >= 1, got {n_particles}")
    b_n = int(batches)
    width = (t_to - t_from) / b_n
    tau = residence_times(tab)
    block = np.clip(np.floor((tab["t_in"] - t_from) / width).astype(np.int64), 0, b_n - 1)
    count = np.bincount(block, minlength=b_n)
    total = np.bincount(block, weights=tau, minlength=b_n)
    alpha_b = total / (int(n_particles) * width)
    has = count > 0
    tau_b = total[has] / count[has]

    def se(m: np.ndarray) -> float:
        return float(m.std(ddof=1) / math.sqrt(m.size)) if m.size >= 2 else math.nan

    def lag1(m: np.ndarray) -> float:
        if m.size < 3:
            return math.nan
        d = m - m.mean()
        den = float(np.dot(d, d))
        return float(np.dot(d[1:], d[:-1]) / den) if den > 0.0 else math.nan

    return {"tau_alpha_se": se(tau_b), "alpha_se": se(alpha_b), "batches": int(tau_b.size),
            "batch_length": float(width), "tau_alpha_batch_lag1": lag1(tau_b),
            "alpha_batch_lag1": lag1(alpha_b)}


def accumulated_residence(times, zone_time) -> dict:
    """Statistics of the accumulated spray-zone time per particle over time (002 section
    3.2.5 passive scalar, section 4.2, Figs 4.11-4.12).

    ``times`` (T,) [s]; ``zone_time`` (T, N) [s]: each particle's total time spent in the
    spray zone up to ``times[k]``.  Returns per output time, each (T,):
    ``fraction_never_entered`` (share of particles with ``zone_time == 0``; 002: "40 % of
    the bed did not go into the spray zone" at 2 s), ``mean`` [s], ``std`` [s]
    (population, ddof = 0), ``cv = std / mean`` [-] (NaN where mean = 0), and ``times``.
    A homogeneous wetting shows as ``fraction_never_entered -> 0`` and a falling ``cv``.
    """
    t = as_times(times, "times", min_count=1)
    z = np.asarray(zone_time, dtype=np.float64)
    if z.ndim != 2 or z.shape[0] != t.size or z.shape[1] < 1:
        raise AnalysisInputError(f"zone_time must have shape (T={t.size}, N>=1), got {z.shape}")
    if np.any(z < 0.0) or not np.all(np.isfinite(z)):
        raise AnalysisInputError("zone_time must be finite and >= 0 s")
    mean = z.mean(axis=1)
    std = z.std(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cv = np.where(mean > 0.0, std / np.where(mean > 0.0, mean, 1.0), np.nan)
    return {
        "times": t.copy(),
        "fraction_never_entered": (z == 0.0).mean(axis=1),
        "mean": mean,
        "std": std,
        "cv": cv,
    }


def accumulated_residence_histogram(zone_time, bins) -> tuple[np.ndarray, np.ndarray]:
    """Share of particles per accumulated-spray-zone-time bin at one output time
    (002 Figs 4.11-4.12: "ratio of number of particles to the total number of particles").

    ``zone_time`` (N,) [s]; ``bins`` edges (m + 1,) [s] (closed on the right for the last
    bin, as numpy).  Returns bin centres (m,) [s] and the fraction of *all* N particles
    in each bin (m,) [-] (sums to 1 when the edges cover every value; put the first edge
    at 0 to include the never-entered particles).
    """
    z = np.asarray(zone_time, dtype=np.float64).ravel()
    edges = as_edges(bins, "bins")
    counts, _ = np.histogram(z, bins=edges)
    return 0.5 * (edges[1:] + edges[:-1]), counts / max(z.size, 1)
