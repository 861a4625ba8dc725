"""The thermal subsystem under MPI (issue 17; granulab.parallel.thermal, docs/parallel.md):
the laptop heated top-spray case (300 particles, 50 degC air, a zone spray of a 20 %
suspension: film drying, layering growth, contact conduction) for 200 steps on one
process and as ``mpiexec -n 2 granulab run``, the ranks cut across the bed (axis x),
the beads started with random velocities (particles migrate between the ranks).  One module
fixture runs each launch mode once (CI time), with the gas replicated and with its cells
split over the ranks (``[parallel] gas = "slabs"``); the resume test adds one 2-rank run
of 100 steps."""
from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from mpi_setup import _final as _state
from mpi_setup import _mpi, _serial, _series

CASE = Path(__file__).resolve().parents[1] / "src" / "granulab" / "cases" / "top_spray" / \
    "top_spray_thermal_small.toml"
PARTICLE = ("temperature", "film_temperature", "liquid", "film_solids", "layer_mass", "spray",
            "radius", "mass", "x", "eps_p")
LEDGERS = ("energy", "water", "solids", "liquid")


def _write_case(d: Path) -> Path:
    """The case with its bed as a file: 300 beads of 7.4 mm on a jittered lattice in two
    layers with random velocities (0.3 m/s per component: they cross the cut, so
    particles migrate between the ranks)."""
    rng = np.random.default_rng(5)
    diameter, pitch = 0.0073986, 0.0076
    g = (np.arange(19) - 9) * pitch
    x, y = np.meshgrid(g, g, indexing="ij")
    inside = np.hypot(x, y).ravel() < 0.066
    xy = np.stack([x.ravel()[inside], y.ravel()[inside]], axis=1)
    pos = np.concatenate([np.column_stack([xy, np.full(len(xy), z)]) for z in (0.0045, 0.0125)])[:300]
    pos += rng.uniform(-5e-5, 5e-5, pos.shape)  # no overlaps (gap 0.2 mm)
    vel = rng.normal(0.0, 0.3, pos.shape)
    lines = ["x,y,z,diameter,vx,vy,vz"]
    lines += [",".join(repr(float(a)) for a in (*p, diameter, *v)) for p, v in zip(pos, vel)]
    (d / "bed.csv").write_text("\n".join(lines) + "\n")
    text = re.sub(r'count = 600\nsize = .*\nregion = .*\nmethod = "lattice"', 'file = "bed.csv"',
                  CASE.read_text())
    for key, value in (("end_time", "0.0034"), ("output_interval", "0.0017"),
                       ("checkpoint_interval", "0.0017")):
        text = re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", text, count=1)
    text += '\n[output]\nvtk = false\nreport = false\n\n[parallel]\naxis = "x"\ncheck = true\n'
    (d / "case.toml").write_text(text)
    return d / "case.toml"


@pytest.fixture(scope="module")
def heated(tmp_path_factory):
    """200 steps (checkpoints at 100 and 200) on one process and on 2 ranks (with the
    exact conservation asserts at every rebuild, the masses against the migrated rows:
    layering growth changes them)."""
    root = tmp_path_factory.mktemp("thermal")
    case = _write_case(root)
    _serial(root, "run", str(case), "--out", str(root / "serial"))
    _mpi(root, "run", str(case), "--out", str(root / "par"))
    slabs = root / "slabs.toml"
    text = case.read_text().replace("check = true", 'check = true\ngas = "slabs"', 1)
    assert 'gas = "slabs"' in text
    slabs.write_text(text)
    _mpi(root, "run", str(slabs), "--out", str(root / "slabs"))
    return root


def _stats(d: Path) -> list[dict]:
    with open(d / "stats.csv") as f:
        return list(csv.DictReader(f))


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


def test_thermal_under_mpi_matches_the_single_process_run(heated):
    """Per particle (by id) after 200 steps: temperature, film temperature, film water,
    film solids, layer mass, spray received, radius, mass, gas fraction at the particle;
    the gas temperature and humidity fields and the pending exchange: all within 1e-10
    relative of the one-process run (measured: 1e-14 and below; the DEM force sums and
    the ranks' partial sums of the zone spray and the gas sources run in another order,
    so round-off, nothing more).  Not trivial: the bed took spray, dried, grew and
    particles migrated between the ranks."""
    cs, a = _state(heated / "serial")
    cp, b = _state(heated / "par")
    assert cs.step == cp.step == 200
    assert a["pid"].tolist() == b["pid"].tolist() == list(range(300))
    for k in PARTICLE:
        assert _rel(a[k], b[k]) < 1e-10, (k, _rel(a[k], b[k]))
    for k in ("gas_temperature", "gas_humidity", "thermal_bank"):
        assert _rel(cs.arrays[k], cp.arrays[k]) < 1e-10, k
    assert np.count_nonzero(a["liquid"]) > 10 and np.max(a["layer_mass"]) > 0.0
    assert np.ptp(a["temperature"]) > 1e-6 and np.ptp(a["eps_p"]) > 1e-3
    info = json.loads((heated / "par" / "parallel.json").read_text())
    assert sum(r["migrated"] for r in info["per_rank"]) > 0
    assert all(r["ghosts"] > 0 for r in info["per_rank"])
    rows_s, rows_p = _stats(heated / "serial"), _stats(heated / "par")
    assert len(rows_s) == len(rows_p) == 3
    for rs, rp in zip(rows_s, rows_p):  # stats.csv: 10 digits
        for k in ("particle_temperature_mean", "particle_temperature_max", "wet_particles",
                  "evaporated", "layer_mass", "gas_temperature_mean", "gas_humidity_mean"):
            assert float(rp[k]) == pytest.approx(float(rs[k]), rel=1e-9, abs=1e-300), k


def test_thermal_ledgers_close_under_mpi(heated):
    """The energy, water, solids and liquid ledgers of the 2-rank run close at every
    output as on one process: the same relative residuals to 1e-14 (measured: energy
    1.9e-12 on both, the gas step's own round-off over a 285 J stock, 1.6e-18 apart;
    water and solids 1.5e-16, liquid 3e-15, equal), below the 1e-9 of the one-process
    thermal tests; the same stocks and flows (1e-10 relative)."""
    for name in LEDGERS:
        s, p = _series(heated / "serial", f"ledger_{name}"), _series(heated / "par", f"ledger_{name}")
        assert len(p["time"]) == len(s["time"]) == 3
        assert np.max(p["relative_residual"]) < 1e-9, (name, p["relative_residual"])
        assert np.max(np.abs(p["relative_residual"] - s["relative_residual"])) < 1e-14, name
        for k in s:
            if k.startswith(("in_", "out_", "stock_")):
                assert _rel(s[k], p[k]) < 1e-10 or np.max(np.abs(s[k])) == 0.0, (name, k)
    w = _series(heated / "par", "ledger_water")
    assert w["in_sprayed"][-1] > 0.0 and w["stock_vapour"][-1] > 0.0


def test_thermal_on_gas_slabs_matches_and_closes_its_ledgers(heated):
    """The gas cells split over the 2 ranks (11 cells along x: slabs of 5 and 6 cells,
    the edge that splits particles + 3 x cells most evenly, with 2 overlap cells;
    parallel/slabcoupling.py): the particles' thermal state, the gas temperature,
    humidity, velocity and pressure and the pending exchange against one process, and
    the four ledgers closing at every output.  Not round-off here: the case's pressure
    tolerance is 1e-6 and the slabs' preconditioner (overlapping blocks with a coarse
    space) takes other iterates than one process's multigrid, so the pressure differs
    within that tolerance (measured 7.4e-7 relative), the velocity 1.2e-7, the humidity
    1.6e-8, the pending exchange 5.2e-9, the gas temperature 2.8e-10, the particles'
    layer mass 4.1e-9 and their temperatures 2.5e-13; asserted with a decade of margin
    (1e-5, 1e-6, 1e-7).  The ledgers: energy 2.5e-11 relative (one process 3.7e-11),
    below the 1e-9 of the one-process tests."""
    cs, a = _state(heated / "serial")
    cp, b = _state(heated / "slabs")
    info = json.loads((heated / "slabs" / "parallel.json").read_text())
    assert info["gas"] == "slabs" and info["gas_bounds"][0] == 0 and info["gas_bounds"][-1] == 11
    assert cs.step == cp.step == 200 and a["pid"].tolist() == b["pid"].tolist()
    for k in PARTICLE:
        assert _rel(a[k], b[k]) < 1e-7, (k, _rel(a[k], b[k]))
    for k, tol in (("gas_pressure", 1e-5), ("gas_vel", 1e-6), ("gas_temperature", 1e-7),
                   ("gas_humidity", 1e-7), ("thermal_bank", 1e-7)):
        assert _rel(cs.arrays[k], cp.arrays[k]) < tol, (k, _rel(cs.arrays[k], cp.arrays[k]))
    for name in LEDGERS:
        p = _series(heated / "slabs", f"ledger_{name}")
        assert len(p["time"]) == 3
        assert np.max(p["relative_residual"]) < 1e-9, (name, p["relative_residual"])
    w = _series(heated / "slabs", "ledger_water")
    assert w["in_sprayed"][-1] > 0.0 and w["stock_vapour"][-1] > 0.0


def test_thermal_decomposed_run_resumes_bit_identically(heated, tmp_path):
    """The 2-rank run resumed on 2 ranks from its checkpoint at step 100 ends at step 200
    in the uninterrupted run's state to the bit (every per-particle array by id, the
    gas, the pending exchange), with the same ledger rows."""
    d = tmp_path / "cut"
    shutil.copytree(heated / "par", d)
    for f in (d / "checkpoints").glob("ckpt_*.npz"):
        if int(f.stem.split("_")[1]) > 100:
            f.unlink()
    (d / "checkpoints" / "latest").unlink(missing_ok=True)
    _mpi(tmp_path, "run", "--resume", str(d))
    ca, a = _state(heated / "par")
    cb, b = _state(d)
    assert cb.step == 200
    for k in a:  # (NaN: the spray zone's "no entry yet")
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    for k in ("gas_temperature", "gas_humidity", "gas_vel", "thermal_bank"):
        assert np.array_equal(ca.arrays[k], cb.arrays[k]), k
    for name in LEDGERS:
        la, lb = _series(heated / "par", f"ledger_{name}"), _series(d, f"ledger_{name}")
        for k in la:
            assert np.array_equal(la[k], lb[k]), (name, k)
    assert math.isfinite(float(np.sum(b["temperature"])))
