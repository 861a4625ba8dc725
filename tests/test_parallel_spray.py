"""The continuous spray models under MPI (granulab.parallel.spray, docs/parallel.md): the
bubbling bed of tests/mpi_setup.py sprayed from above, on one process and as
``mpiexec -n 2 granulab run``; the liquid per particle, the liquid ledger and the
spray-zone passes compared.  One module fixture runs each model once per launch mode
(200 steps each: CI time)."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from mpi_setup import _final as _state
from mpi_setup import _mpi, _serial, _series, _write_case

SPRAY = """
[spray]
model = "{model}"
mass_flow = 1e-4
zone = {{ type = "cone", origin = [0.01, 0.002, 0.045], direction = [0.0, 0.0, -1.0], half_angle = 20.0, length = 0.04 }}

[[spray.nozzles]]
position = [0.01, 0.002, 0.045]
direction = [0.0, 0.0, -1.0]
spray_angle = 40.0
mass_flow = 1e-4
length = 0.04
levels = 10
rays = 500
"""

MODELS = ("zone", "nozzle_zone", "raycast")


@pytest.fixture(scope="module")
def sprayed(tmp_path_factory):
    """Each continuous model to 0.0025 s (200 steps) on one process and on 2 ranks (with
    the exact conservation asserts at every rebuild); the zone model's 2-rank run goes on
    to 0.005 s (a checkpoint at 0.0025 s on the way)."""
    root = tmp_path_factory.mktemp("spray")
    for model in MODELS:
        d = root / model
        d.mkdir()
        case = _write_case(d)
        case.write_text(case.read_text() + SPRAY.format(model=model))
        _serial(d, "run", str(case), "--out", str(d / "serial"), "--until", "0.0025")
        _mpi(d, "run", str(case), "--out", str(d / "par"),
             *(() if model == "zone" else ("--until", "0.0025")))
    return root


def _passes(d: Path) -> dict:
    from granulab.io import ResultsStore

    with ResultsStore(d / "results.h5", "r") as s:
        try:
            return s.read_events("spray_passes")
        except KeyError:
            return {"pid": np.zeros(0, np.int64), "t_out": np.zeros(0)}


@pytest.mark.parametrize("model", MODELS)
def test_spray_under_mpi_matches_the_single_process_run(sprayed, model):
    """On 2 ranks each rank sprays its owned particles; the zone model's cross-section
    total, the nozzle-zone model's level sums and the liquid deposited are summed over the
    ranks in rank order, a ray's first particle is the nearest over the ranks.  Against
    the one-process run after 200 steps: the same particles sprayed the same number of
    times (spray hits equal), each particle's liquid within 1e-12 relative (measured:
    equal to the bit for all three models here; the ray caster's deposits are the same
    numbers by construction, the zone and nozzle-zone shares may differ by the round-off
    of sums taken over the ranks' partial sums), the same sprayed total to the bit,
    overspray within 1e-12 relative (measured 1e-15 for the nozzle-zone model, 0 for the
    others); the liquid ledger closes to 1e-12 relative at every output on both
    (measured 4e-15 at most); particle count, mass exact."""
    d = sprayed / model
    _, s = _state(d / "serial")
    ck, p = _state(d / "par", step=200)
    assert ck.time == pytest.approx(0.0025, abs=1e-12)
    assert np.array_equal(s["pid"], p["pid"]) and s["pid"].size == 714
    assert np.array_equal(s["mass"], p["mass"])
    assert np.array_equal(s["spray"][:, 1], p["spray"][:, 1])     # hits
    hit = s["spray"][:, 1] > 0
    assert 20 < np.count_nonzero(hit) < 714                       # shadowing: not all
    rel = np.max(np.abs(s["liquid"] - p["liquid"]) / s["liquid"])
    assert rel < 1e-12, rel
    assert np.max(np.abs(s["spray"][:, 0] - p["spray"][:, 0])) <= 1e-12 * s["spray"][:, 0].max()
    csv = np.loadtxt(d / "bed.csv", delimiter=",", skiprows=1)
    assert math.fsum(s["liquid"]) > math.fsum(csv[:, 7])          # liquid was added
    for run in ("serial", "par"):
        led = _series(d / run, "ledger_liquid")
        assert len(led["time"]) >= 2 and np.all(np.abs(led["relative_residual"]) < 1e-12), run
    ls, lp = _series(d / "serial", "ledger_liquid"), _series(d / "par", "ledger_liquid")
    k = int(np.argmin(np.abs(lp["time"] - 0.0025)))
    assert ls["in_sprayed"][-1] == lp["in_sprayed"][k] > 0
    assert lp["out_overspray"][k] == pytest.approx(ls["out_overspray"][-1], rel=1e-12, abs=1e-18)
    assert lp["stock_on_particles"][k] == pytest.approx(ls["stock_on_particles"][-1], rel=1e-12)


def test_spray_zone_passes_are_drained_from_all_ranks(sprayed):
    """The spray-zone passes completed on either rank reach rank 0's results.h5 once
    each, in exit-time order: the same (id, exit time) pairs as the one-process run up to
    0.0025 s (exit times within 1e-12 s: bisection on positions that differ by round-off)."""
    ps, pp = _passes(sprayed / "zone" / "serial"), _passes(sprayed / "zone" / "par")
    keep = pp["t_out"] <= 0.0025
    assert ps["pid"].size > 0
    assert ps["pid"].tolist() == pp["pid"][keep].tolist()
    assert np.max(np.abs(ps["t_out"] - pp["t_out"][keep])) < 1e-12
    assert np.all(np.diff(pp["t_out"]) >= 0)


def test_sprayed_decomposed_run_resumes_bit_identically(sprayed, tmp_path):
    """The zone model's 2-rank run resumed on 2 ranks from its checkpoint at 0.0025 s
    ends at 0.005 s in the uninterrupted run's state to the bit (liquid, spray received
    and hits, residence accumulators, pass slots, positions), with the same liquid
    ledger and the same spray-zone passes."""
    d = tmp_path / "cut"
    shutil.copytree(sprayed / "zone" / "par", d)
    for f in (d / "checkpoints").glob("ckpt_*.npz"):
        if int(f.stem.split("_")[1]) > 200:
            f.unlink()
    (d / "checkpoints" / "latest").unlink(missing_ok=True)
    _mpi(tmp_path, "run", "--resume", str(d))
    _, a = _state(sprayed / "zone" / "par")
    ck, b = _state(d)
    assert ck.step == 400
    for k in ("x", "v", "liquid", "spray", "residence", "zone_flag", "zone_slots", "zone_count"):
        assert np.array_equal(a[k], b[k]), k
    la, lb = _series(sprayed / "zone" / "par", "ledger_liquid"), _series(d, "ledger_liquid")
    for k in la:
        assert np.array_equal(la[k], lb[k]), k
    pa, pb = _passes(sprayed / "zone" / "par"), _passes(d)
    assert pa["pid"].tolist() == pb["pid"].tolist()
    assert np.array_equal(pa["t_out"], pb["t_out"])
