"""U_mf and the pressure-drop plateau from a stepped velocity sweep (issue 4).

A sweep holds the superficial gas velocity U at a series of values (an inlet
``schedule``) and records ``bed_pressure_drop`` in ``stats.csv``.  Per step the bed
pressure drop is averaged over its settled part: the second half of a short step, or from
0.1 s after the start of a hold of >= 0.25 s (long holds average over the bubbles).

* plateau: the mean over the long holds (all above U_mf by construction of the case);
  reference: bed weight minus buoyancy over the column cross-section, N (pi d^3/6)
  (rho_p - rho_g) g / A;
* U_mf: where the fixed-bed branch, a fit dp = a U + b U^2 through the origin (the Ergun
  form, 001 eq (7) / 003 eq (8)) over the steps below 0.8 of the plateau, reaches the
  plateau; reference: Wen & Yu (1966), :func:`granulab.coupling.drag.wen_yu_umf`.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..config import load_case
from ..coupling.drag import wen_yu_umf

LONG_HOLD = 0.25   # s: a step at least this long is a plateau hold
HOLD_SETTLE = 0.1  # s: a long hold is averaged from this long after its start


def step_means(t, dp, steps, t_end) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean pressure drop per velocity step.

    t, dp (T,): stats times [s] and bed pressure drops [Pa]; steps: [(t_start, U), ...]
    sorted by time [s, m/s]; t_end: end of the last step [s].  Returns (U, dp_mean, hold
    length) of the steps with U > 0 and at least one sample.
    """
    t, dp = np.asarray(t, float), np.asarray(dp, float)
    ends = [s[0] for s in steps[1:]] + [t_end]
    U, DP, HOLD = [], [], []
    for (t0, u), t1 in zip(steps, ends):
        start = t0 + HOLD_SETTLE if t1 - t0 >= LONG_HOLD - 1e-9 else 0.5 * (t0 + t1)
        sel = (t > start) & (t <= t1 + 1e-12)
        if u > 0 and sel.any():
            U.append(u)
            DP.append(float(dp[sel].mean()))
            HOLD.append(t1 - t0)
    return np.array(U), np.array(DP), np.array(HOLD)


def umf_from_steps(U, DP, HOLD) -> tuple[float, float]:
    """(U_mf [m/s], plateau [Pa]) from per-step means (see module docstring)."""
    U, DP, HOLD = (np.asarray(a, float) for a in (U, DP, HOLD))
    long = HOLD >= LONG_HOLD - 1e-9
    if not long.any():
        raise ValueError("the sweep has no hold of >= 0.25 s above U_mf: no plateau")
    plateau = float(DP[long].mean())
    fixed = DP < 0.8 * plateau
    if fixed.sum() < 2:
        raise ValueError("the sweep needs >= 2 steps on the fixed-bed branch (dp < 0.8 plateau)")
    A = np.stack([U[fixed], U[fixed] ** 2], axis=1)
    a, b = np.linalg.lstsq(A, DP[fixed], rcond=None)[0]
    u_mf = (-a + math.sqrt(a * a + 4 * b * plateau)) / (2 * b) if b > 0 else plateau / a
    return float(u_mf), plateau


def analyse_umf_sweep(results: str | Path, support_walls: tuple[str, ...] = ()) -> dict:
    """U_mf, plateau and their references from the results directory of a sweep whose
    first inlet boundary carries the velocity schedule (one particle block, mono size).

    ``support_walls``: walls that can carry part of the bed's weight (the distributor
    plate), by their ``wall_force[<name>]`` stats column.  Their normal force per column
    area, averaged like the plateau over the long holds, is returned as ``wall_support``
    [Pa] with ``balance_error`` = (plateau + wall_support) / (W/A) - 1: the bed's vertical
    momentum balance (gas drop and plate together carry the weight; the side walls'
    friction is the rest), which holds even where beads of the bottom layer still rest on
    the plate above U_mf."""
    results = Path(results)
    case = load_case(results / "case.toml")
    rows = list(csv.DictReader((results / "stats.csv").read_text().splitlines()))
    t = np.array([float(r["time"]) for r in rows])
    dp = np.array([float(r["bed_pressure_drop"]) for r in rows])
    inlet = next(b for b in case.gas.boundaries if b.type == "inlet")
    steps = [(0.0, inlet.velocity)] + [tuple(s) for s in inlet.schedule]
    U, DP, HOLD = step_means(t, dp, steps, case.run.end_time)
    u_mf, plateau = umf_from_steps(U, DP, HOLD)
    blk = case.particles[0]
    mat = next(m for m in case.materials if m.name == blk.material)
    d = blk.size.diameter
    lo, hi = np.array(case.domain.lo), np.array(case.domain.hi)
    area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
    g = abs(case.dem.gravity[2])
    w_over_a = blk.count * math.pi * d ** 3 / 6 * (mat.density - case.gas.density) * g / area
    u_wy = wen_yu_umf(d, mat.density, case.gas.density, case.gas.viscosity)
    out_support = {}
    if support_walls:
        force = sum(np.array([float(r[f"wall_force[{w}]"]) for r in rows]) for w in support_walls)
        _, F, FH = step_means(t, force, steps, case.run.end_time)
        long = FH >= LONG_HOLD - 1e-9
        support = float(F[long].mean()) / area
        out_support = {"wall_support": support,
                       "balance_error": (plateau + support) / w_over_a - 1.0}
    return {**out_support, "velocities": U.tolist(), "bed_pressure_drop": DP.round(3).tolist(),
            "weight_over_area": w_over_a, "plateau": plateau,
            "plateau_error": plateau / w_over_a - 1.0, "u_mf": u_mf, "u_mf_wen_yu": u_wy,
            "u_mf_error": u_mf / u_wy - 1.0}
