"""U_mf and the pressure-drop plateau from a velocity sweep (issue 4 validation).

Runs ``cases/fluidisation/umf_sweep.toml`` (or reads an existing results directory) and
evaluates, per velocity step, the mean bed pressure drop over the second half of the
step (over a hold of >= 0.25 s: from 0.1 s after its start).  The plateau is the mean over the steps held for >= 0.25 s (the case holds two
velocities well above U_mf that long, to average over the bubbles); U_mf is where the
fixed-bed branch (a fit dp = a U + b U^2 through the origin over the steps below 0.8 of
the plateau) reaches the plateau.  Reference: bed weight minus buoyancy over the column
area, and Wen & Yu (1966) U_mf for the particles (coupling/drag/fluidization.py).

    python validation/fluidisation_sweep.py [RESULTS_DIR]      # prints one JSON line
"""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from granulab.config import load_case
from granulab.coupling.drag import wen_yu_umf


def analyse(results: Path) -> dict:
    """U_mf, plateau and their references from the results directory of a sweep."""
    case = load_case(results / "case.toml")
    rows = list(csv.DictReader((results / "stats.csv").read_text().splitlines()))
    t = np.array([float(r["time"]) for r in rows])
    dp = np.array([float(r["bed_pressure_drop"]) for r in rows])
    inlet = next(b for b in case.gas.boundaries if b.type == "inlet")
    steps = [(0.0, inlet.velocity)] + [tuple(s) for s in inlet.schedule]
    ends = [s[0] for s in steps[1:]] + [case.run.end_time]
    U, DP, HOLD = [], [], []
    for (t0, u), t1 in zip(steps, ends):
        # short steps: their second half; long holds: from 0.1 s after the step on
        start = t0 + 0.1 if t1 - t0 >= 0.25 - 1e-9 else 0.5 * (t0 + t1)
        sel = (t > start) & (t <= t1 + 1e-12)
        if u > 0 and sel.any():
            U.append(u)
            DP.append(float(dp[sel].mean()))
            HOLD.append(t1 - t0)
    U, DP, HOLD = np.array(U), np.array(DP), np.array(HOLD)
    blk = case.particles[0]
    mat = next(m for m in case.materials if m.name == blk.material)
    d = blk.size.diameter
    n = blk.count
    lo, hi = np.array(case.domain.lo), np.array(case.domain.hi)
    area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
    g = abs(case.dem.gravity[2])
    weight = n * math.pi * d ** 3 / 6 * (mat.density - case.gas.density) * g
    w_over_a = weight / area
    plateau = float(DP[HOLD >= 0.25 - 1e-9].mean())
    fixed = DP < 0.8 * plateau
    A = np.stack([U[fixed], U[fixed] ** 2], axis=1)
    a, b = np.linalg.lstsq(A, DP[fixed], rcond=None)[0]
    u_mf = float((-a + math.sqrt(a * a + 4 * b * plateau)) / (2 * b)) if b > 0 else plateau / a
    u_wy = wen_yu_umf(d, mat.density, case.gas.density, case.gas.viscosity)
    return {"velocities": U.tolist(), "bed_pressure_drop": DP.round(3).tolist(),
            "weight_over_area": w_over_a, "plateau": plateau,
            "plateau_error": plateau / w_over_a - 1.0, "u_mf": u_mf, "u_mf_wen_yu": u_wy,
            "u_mf_error": u_mf / u_wy - 1.0}


def main() -> None:
    if len(sys.argv) > 1:
        out = Path(sys.argv[1])
    else:
        out = Path("results/validation-umf_sweep")
        case = Path(__file__).resolve().parents[1] / "cases" / "fluidisation" / "umf_sweep.toml"
        subprocess.run(["granulab", "run", str(case), "--out", str(out), "--overwrite"], check=True)
    print(json.dumps(analyse(out)))


if __name__ == "__main__":
    main()
