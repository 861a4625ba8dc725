"""The gas cells split over MPI ranks in a run: ``[parallel] gas = "slabs"``
(granulab.parallel.slabcoupling, docs/parallel.md).

The bubbling bed of the other MPI tests (tests/mpi_setup.py) with its pressure solve
tightened to 1e-12, on one process and on 2 ranks whose gas is stepped on slabs (cut
along z on the cell edge that splits particles + 3 x cells most evenly, the cut moving
with a 1 % imbalance: the gas moves with it), and the 2-rank run resumed on 2 ranks from its
checkpoint at step 200 (its later checkpoints removed: as if it had stopped there).
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess

import numpy as np
import pytest

from granulab.parallel.decomposition import cell_edge_cuts, owner_rank, quantile_cuts
from mpi_setup import CASE, GRANULAB, _env, _final, _launcher, _write_case
from test_parallel import _drop_checkpoints_after

SLABS = (CASE.replace('check = true', 'check = true\ngas = "slabs"')
         .replace("[coupling]", "[gas.numerics]\npressure_tolerance = 1e-12\n\n[coupling]"))


def test_cell_edge_cuts_follow_the_counts_on_cell_edges():
    """The count quantiles moved to the nearest cell edge, at least ``min_cells`` apart
    and from the ends; the outer bounds open."""
    z = np.random.default_rng(4).exponential(0.01, 5000)
    cuts = cell_edge_cuts(z, 3, 0.0, 0.001, 100, 3)
    q = quantile_cuts(z, 3)
    k = cuts[1:-1] / 0.001
    assert np.allclose(k, np.rint(k), rtol=0, atol=1e-9) and cuts[0] == -np.inf and cuts[-1] == np.inf
    assert np.all(np.abs(cuts[1:-1] - q[1:-1]) <= 0.0005 + 1e-15)
    counts = np.bincount(owner_rank(z, cuts), minlength=3)
    assert counts.sum() == 5000 and counts.min() > 1000
    # a bed in the lowest two cells: pushed apart to 3 cells each
    low = np.random.default_rng(5).uniform(0.0, 0.01, 500)
    tight = cell_edge_cuts(low, 3, 0.0, 0.005, 20, 3)
    assert np.allclose(tight[1:-1], [0.015, 0.030])
    with pytest.raises(ValueError, match="cannot hold"):
        cell_edge_cuts(low, 3, 0.0, 0.005, 8, 3)


def test_weighted_cell_edge_cuts_split_particles_plus_cells_evenly():
    """``layer_weight`` w > 0: the edge k nearest to where W(k) = particles below k + w k
    reaches W(n) / 2.  10 000 particles uniform in the lowest 10 of 50 layers of 1 mm:
    W(k) = 1000 k + w k for k <= 10.  w = 200: W(50) = 20 000, 1200 k = 10 000 at
    k = 8.33 -> 8; w = 1e6 (the cells dominate): the middle, 25; w = 0: the particle
    median, 5."""
    z = (np.arange(10000) + 0.5) * 1e-6          # exactly 1000 per 1 mm layer
    cut = lambda w: cell_edge_cuts(z, 2, 0.0, 0.001, 50, 3, layer_weight=w)[1]  # noqa: E731
    assert cut(200.0) == pytest.approx(0.008, abs=1e-15)
    assert cut(1e6) == pytest.approx(0.025, abs=1e-15)
    assert cut(0.0) == pytest.approx(0.005, abs=1e-15)
    # w = 250: W(50) / 2 = 11 250 = 1250 k at k = 9 exactly
    assert cut(200.0) < cut(250.0) == pytest.approx(0.009, abs=1e-15)


@pytest.fixture(scope="module")
def slab_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("slabs")
    case = _write_case(d)
    case.write_text(SLABS)
    # the bed thrown upwards at 1 m/s: its count median climbs ~2 cells, so the cut and the
    # gas slabs move during the run
    bed = np.loadtxt(d / "bed.csv", delimiter=",", skiprows=1)
    bed[:, 6] += 1.0
    np.savetxt(d / "bed.csv", bed, delimiter=",", header="x,y,z,diameter,vx,vy,vz,liquid",
               comments="", fmt="%.17g")

    def run(*args, n=1):
        cmd = [*GRANULAB, *args] if n == 1 else [*_launcher(), "-n", str(n), *GRANULAB, *args]
        r = subprocess.run(cmd, cwd=d, env=_env(), capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr

    run("run", str(case), "--out", str(d / "serial"))
    run("run", str(case), "--out", str(d / "slabs"), n=2)
    # the same run as if stopped at its checkpoint of step 200, resumed on 2 ranks
    shutil.copytree(d / "slabs", d / "stop")
    _drop_checkpoints_after(d / "stop", 200)
    run("run", "--resume", str(d / "stop"), n=2)
    return d


def _rows(d):
    with open(d / "stats.csv") as f:
        return list(csv.DictReader(f))


def test_slab_gas_run_conserves_and_moves_the_gas_with_the_cuts(slab_runs):
    """2 ranks, gas on slabs: every particle once, mass and liquid of the start to the
    bit (the run asserted it at every rebuild too, ``check = true``); the gas slabs are
    the particle slabs (cuts on cell edges) and moved with them (measured: 3 placements,
    bounds [0, 6, 20] at the end, 498 migrations)."""
    info = json.loads((slab_runs / "slabs" / "parallel.json").read_text())
    assert info["gas"] == "slabs" and info["ranks"] == 2
    b = info["gas_bounds"]
    assert b[0] == 0 and b[-1] == 20 and all(b[i + 1] - b[i] >= 3 for i in range(2))
    assert info["cuts"][0] == pytest.approx(b[1] * 0.05 / 20, abs=1e-15)
    assert info["gas_reslabs"] >= 2          # placed at the start, moved at least once
    assert sum(r["owned"] for r in info["per_rank"]) == 714
    ck, fin = _final(slab_runs / "slabs")
    assert fin["pid"].tolist() == list(range(714))
    m0 = 2500.0 * 4.0 / 3.0 * math.pi * 0.5e-3 ** 3
    assert math.fsum(fin["mass"]) == math.fsum([m0] * 714)
    liquid = np.loadtxt(slab_runs / "bed.csv", delimiter=",", skiprows=1)[:, 7]
    assert np.array_equal(fin["liquid"], liquid)


def test_slab_gas_run_matches_the_single_process_run(slab_runs):
    """Against one process: the gas state and the particles after 400 steps (10 gas
    steps) and the stats rows.  Not to the bit: the pressure solves differ by their
    preconditioners (overlapping blocks + coarse over the slabs) within the 1e-12
    tolerance, the cell sums of the particles' pieces add the ranks' shares in another
    association, the forces as in tests/test_parallel.py.  Measured (relative to each
    field's maximum): u 2.9e-14, p 1.2e-13, ε 4.4e-16, β 3.5e-14, momentum source
    3.8e-14; positions 5.5e-16 m, velocities 6.6e-13 m/s; the stats rows equal to their
    10 digits."""
    cs, fs = _final(slab_runs / "serial")
    cp, fp = _final(slab_runs / "slabs")
    assert cs.time == cp.time == pytest.approx(0.005, abs=1e-12)
    assert np.max(np.abs(fs["x"] - fp["x"])) < 1e-12
    assert np.max(np.abs(fs["v"] - fp["v"])) < 1e-9
    for k in ("gas_vel", "gas_pressure", "gas_eps_old", "gas_beta_array", "gas_source"):
        a, b = np.asarray(cs.arrays[k]), np.asarray(cp.arrays[k])
        scale = max(float(np.max(np.abs(a))), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-9 * scale, k
    assert cs.meta["coupling"]["gas_steps"] == cp.meta["coupling"]["gas_steps"]
    for a, b in zip(_rows(slab_runs / "serial"), _rows(slab_runs / "slabs")):
        assert float(a["time"]) == float(b["time"])
        for key in ("bed_height", "mean_z", "kinetic_energy", "gas_pressure_drop",
                    "bed_pressure_drop", "gas_fraction_mean"):
            assert float(b[key]) == pytest.approx(float(a[key]), rel=1e-9, abs=1e-12), key


def test_slab_gas_run_resumes_to_the_bit(slab_runs):
    """Stopped at its checkpoint (0.0025 s) and resumed on 2 ranks, the slab-gas run ends
    where the uninterrupted one does, to the bit: particles, gas, stats."""
    ca, fa = _final(slab_runs / "slabs")
    cb, fb = _final(slab_runs / "stop")
    assert ca.step == cb.step
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k
    for k in ca.arrays:
        if k.startswith("gas_"):
            assert np.array_equal(np.asarray(ca.arrays[k]), np.asarray(cb.arrays[k])), k
    assert (slab_runs / "slabs" / "stats.csv").read_text() == (slab_runs / "stop" / "stats.csv").read_text()
