"""Issue 4: a velocity sweep through a bed of particles shows the pressure-drop plateau
at bed weight / area (3 %) and U_mf within 15 % of Wen & Yu (1966).

The test runs the shipped case ``fluidisation/umf_sweep`` (2500 glass beads, 1 mm) on a
shortened schedule (CI time: 0.53 s simulated instead of 1.55 s, ~100 s on 2 cores
instead of ~6-12 min): 0.12 s settling, the four fixed-bed steps 0.1 ... 0.4 m/s of
0.04 s each (mean over the second half, 0.005 s samples), then one 0.25 s hold at
0.9 m/s (1.7 U_mf).  The full sweep as the case ships is ``validation/fluidisation_sweep.py``
(numbers in validation/README.md).  It is deterministic on the CPU (every kernel index is
computed independently; the reductions are NumPy's), so the numbers below are those of
every CI run.  Measured 2026-12-17 (main e0fa0f9), short schedule vs the full one:
step means 14.87, 33.18, 54.57, 78.59 Pa vs 15.1, 33.4, 54.8, 78.8 Pa (the gas settles
in a fixed bed within a few ms: the shorter steps change them by < 1.5 %); plateau
-3.6 % vs -3.9 %; balance (gas + plate against the weight) +1.4 % vs +0.5 / -1.5 %;
U_mf 0.550 vs 0.548 m/s (+2.6 % vs +2.2 % from Wen-Yu).  With the pressure tolerance at
1e-6 (the case default since session 12; the numbers above are 1e-8's): step means 14.82,
33.12, 54.31, 78.39 Pa, plateau -3.7 %, balance +1.2 %, U_mf 0.551 m/s (+2.7 %).
Tolerances: those of issue 4 (the balance 3 %, the plateau 5 % since the bed-end fix,
see the test).  Why they hold with margin: the hold is averaged from 0.1 s after its
start over 30 samples (the bubbles' pressure fluctuations, +-5 % per sample, average to
~1 %); U_mf from the Ergun-form fit over four fixed-bed steps, whose scatter (< 1 %) is
far below 15 %.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from granulab.analysis.fluidisation import analyse_umf_sweep, step_means, umf_from_steps


def test_umf_from_an_exact_ergun_branch_and_plateau():
    # dp = a U + b U^2 up to U_mf, then flat: the fit through the origin recovers the
    # crossing exactly (least squares on exact data), and the plateau is the hold mean.
    a, b, u_mf = 150.0, 80.0, 0.5
    plateau = a * u_mf + b * u_mf ** 2
    U = np.array([0.1, 0.2, 0.3, 0.35, 0.6, 0.9])
    DP = np.where(U < u_mf, a * U + b * U ** 2, plateau)
    HOLD = np.array([0.1, 0.1, 0.1, 0.1, 0.4, 0.4])
    got_umf, got_plateau = umf_from_steps(U, DP, HOLD)
    assert got_plateau == pytest.approx(plateau, rel=1e-12)
    assert got_umf == pytest.approx(u_mf, rel=1e-10)


def test_step_means_average_the_settled_part_of_each_step():
    # short step: second half; long hold (>= 0.25 s): from 0.1 s after its start
    t = np.arange(1, 101) * 0.01
    dp = np.where(t <= 0.2, 10.0 * t, 7.0)
    dp[(t > 0.2) & (t <= 0.3)] = 100.0  # transient at the start of the long hold
    U, DP, HOLD = step_means(t, dp, [(0.0, 0.0), (0.1, 0.5), (0.2, 1.0)], 1.0)
    np.testing.assert_allclose(U, [0.5, 1.0])
    assert DP[0] == pytest.approx(np.mean(10.0 * t[(t > 0.15) & (t <= 0.2)]), rel=1e-12)
    assert DP[1] == pytest.approx(7.0, rel=1e-12)
    np.testing.assert_allclose(HOLD, [0.1, 0.8])


def test_missing_plateau_hold_is_an_error():
    with pytest.raises(ValueError, match="no hold"):
        umf_from_steps([0.1, 0.2], [1.0, 2.0], [0.1, 0.1])


@pytest.mark.slow
def test_velocity_sweep_gives_the_plateau_and_umf(tmp_path):
    from granulab.cli import CASES_DIR
    from granulab.config import load_case
    from granulab.simulation import Simulation

    case = load_case(CASES_DIR / "fluidisation" / "umf_sweep.toml")
    case.run.end_time = 0.53  # the shortened schedule of the module docstring
    case.run.output_interval = 0.005
    case.gas.boundaries[0].schedule = [[0.12, 0.1], [0.16, 0.2], [0.20, 0.3], [0.24, 0.4], [0.28, 0.9]]
    case.output.vtk = False
    case.output.hdf5 = False
    case.output.report = False
    case.run.checkpoint_interval = case.run.end_time  # stats.csv is all the test reads
    sim = Simulation(case, out_dir=tmp_path / "sweep", device="cpu")
    sim.run()
    r = analyse_umf_sweep(tmp_path / "sweep", support_walls=("column[4]",))
    assert math.isclose(r["weight_over_area"], 125.3, rel_tol=2e-3)  # 2500 beads, 16 x 16 mm
    # The bed's vertical momentum balance: gas drop + distributor plate (the box's z- face)
    # carry the weight to 3 % (side-wall friction is the rest).  The gas drop alone reads
    # -3.9 % since the bed-end fix (issue 16; validation/README.md): the first cell above the
    # distributor no longer gives its beads 1.5x the bed's pressure gradient, so beads of the
    # bottom layer rest partly on the plate in this 16 mm column (3-4 % of the weight, measured),
    # as in a real column; its 5 % bound keeps the plateau a plateau.  (Short schedule: -3.6 %.)
    assert abs(r["balance_error"]) < 0.03, r
    assert abs(r["plateau_error"]) < 0.05, r
    assert abs(r["u_mf_error"]) < 0.15, r
    # the fixed-bed branch rises with U: dp(0.1) < dp(0.2) < dp(0.3) < dp(0.4)
    assert r["velocities"] == [0.1, 0.2, 0.3, 0.4, 0.9], r
    assert np.all(np.diff(r["bed_pressure_drop"][:4]) > 0), r
