"""Pour and outlets under MPI (issue 17): a small hopper fed from above and emptied
through an outlet below, on one process and on 2 ranks cut along z (the pour's slab at
the top, the outlet's at the bottom: every particle crosses the cut), with the exact
conservation asserts at every rebuild ([parallel] check = true)."""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mpi_setup import GRANULAB, _env, _final, _mpi

CASE = """
[case]
name = "mpi_pour"
description = "test: beads poured into a small hopper, removed by an outlet below it"

[run]
end_time = 0.012
dt = 1.0e-5
device = "cpu"
seed = 5
max_impact_velocity = 3.0
output_interval = 0.003
checkpoint_interval = 0.006

[domain]
lo = [-0.015, -0.015, -0.012]
hi = [0.015, 0.015, 0.04]

[dem]
normal = "hertz"
tangential = "mindlin"
rolling = "constant_torque"
skin = 6.0e-4

[[materials]]
name = "beads"
density = 2500.0
youngs_modulus = 5.0e6
poisson_ratio = 0.3

[[materials]]
name = "steel"
density = 7800.0
youngs_modulus = 5.0e6
poisson_ratio = 0.3

[[interactions]]
materials = ["beads", "beads"]
restitution = 0.7
friction = 0.4
rolling_friction = 0.05

[[interactions]]
materials = ["beads", "steel"]
restitution = 0.7
friction = 0.4
rolling_friction = 0.05

[[walls]]
name = "hopper"
type = "frustum"
axis_point = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
r_bottom = 0.006
r_top = 0.014
height = 0.02
side = "inside"
material = "steel"

[[pour]]
name = "feed"
material = "beads"
size = { kind = "normal", mean = 2.0e-3, std = 0.2e-3, d_min = 1.6e-3, d_max = 2.4e-3 }
region = { type = "cylinder", center = [0.0, 0.0, 0.0], radius = 0.01, z_min = 0.012, z_max = 0.022 }
rate = 20000.0
velocity = [0.0, 0.0, -3.0]
stop = 0.008

[[outlets]]
name = "discharge"
region = { type = "box", lo = [-0.015, -0.015, -0.012], hi = [0.015, 0.015, 0.0] }

[output]
vtk = false
report = false

[parallel]
axis = "z"
check = true
"""


COLUMNS = ("time", "particles", "inserted[feed]", "removed[discharge]")


def _stats(d: Path) -> dict:
    """The stats.csv columns above, from the rows once the first particle is poured (the
    run starts empty: the first row has no DEM columns)."""
    from granulab.results import _read_stats_csv

    cols = _read_stats_csv(d / "stats.csv")
    poured = ~np.isnan(cols["inserted[feed]"])
    return {k: cols[k][poured] for k in COLUMNS}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One process, 2 ranks, and 2 ranks stopped at the checkpoint at 0.006 s (--until)
    then resumed on 2 ranks to the end."""
    d = tmp_path_factory.mktemp("mpi_pour")
    case = d / "case.toml"
    case.write_text(CASE)
    serial = subprocess.run([*GRANULAB, "run", str(case), "--out", str(d / "serial")], cwd=d,
                            env=_env(), capture_output=True, text=True, timeout=300)
    assert serial.returncode == 0, serial.stdout + serial.stderr
    _mpi(d, "run", str(case), "--out", str(d / "par"))
    _mpi(d, "run", str(case), "--out", str(d / "stopped"), "--until", "0.006")
    _mpi(d, "run", "--resume", str(d / "stopped"))
    return d


def test_pour_and_outlet_on_two_ranks_match_one_process(runs):
    """The same particles poured (ids, sizes) and removed (the same ids alive at the
    end), positions within 1e-12 m and velocities within 1e-9 m/s of the one-process
    run, the outlet's count exact and the removed mass to 1e-12 relative, every stats
    row's particle, inserted and removed counts equal."""
    cs, s = _final(runs / "serial")
    cp, p = _final(runs / "par")
    assert cs.step == cp.step == 1200
    assert p["pid"].tolist() == s["pid"].tolist()
    assert 50 < len(s["pid"]) < 160 and np.array_equal(p["radius"], s["radius"])
    assert np.array_equal(p["mass"], s["mass"])
    assert float(np.max(np.abs(p["x"] - s["x"]))) < 1e-12
    assert float(np.max(np.abs(p["v"] - s["v"]))) < 1e-9
    fs, fp = cs.meta["flow"], cp.meta["flow"]
    assert fp["outlets"] == fs["outlets"] and fs["outlets"]["discharge"] > 50
    assert fp["pours"] == fs["pours"] and fp["next_pid"] == fs["next_pid"]
    assert fp["removed"]["mass"] == pytest.approx(fs["removed"]["mass"], rel=1e-12, abs=0.0)
    assert fp["removed"]["liquid"] == fs["removed"]["liquid"] == 0.0
    ss, sp = _stats(runs / "serial"), _stats(runs / "par")
    for k in ("time", "particles", "inserted[feed]", "removed[discharge]"):
        assert np.array_equal(ss[k], sp[k]), k


def test_count_check_inserted_minus_removed(runs):
    """Every rank's owned count summed (parallel.json) is the particles poured minus
    those removed (the count is asserted at every rebuild, the pour/outlet steps
    included), and the stats rows agree: particles = inserted - removed."""
    info = json.loads((runs / "par" / "parallel.json").read_text())
    owned = sum(r["owned"] for r in info["per_rank"])
    st = _stats(runs / "par")
    assert owned == info["inserted"] - info["removed"] == st["particles"][-1]
    assert info["inserted"] == st["inserted[feed]"][-1] and info["removed"] == st["removed[discharge]"][-1]
    assert np.array_equal(st["particles"], st["inserted[feed]"] - st["removed[discharge]"])
    assert all(r["owned"] > 0 for r in info["per_rank"]) and info["rebalances"] > 1
    _, fin = _final(runs / "par")
    assert len(np.unique(fin["pid"])) == owned
    m0 = math.fsum(fin["mass"])
    assert m0 > 0.0


def test_pour_outlet_resume_on_two_ranks_is_bit_identical(runs):
    """2 ranks stopped at the checkpoint at 0.006 s and resumed on 2 ranks: the final
    state (every per-particle array by id, the contact list), the pour / outlet counters,
    the generator state and every stats row equal the uninterrupted 2-rank run's."""
    a, _ = _final(runs / "par")
    b, _ = _final(runs / "stopped")
    assert a.step == b.step == 1200
    oa, ob = np.argsort(a.arrays["pid"]), np.argsort(b.arrays["pid"])
    n = len(oa)
    assert len(ob) == n
    for k, va in a.arrays.items():
        va, vb = np.asarray(va), np.asarray(b.arrays[k])
        if va.ndim and va.shape[0] == n and not k.startswith(("nl_", "gas_")):
            va, vb = va[oa], vb[ob]
        assert va.dtype == vb.dtype and np.array_equal(va, vb), k
    assert a.meta["flow"] == b.meta["flow"] and a.meta["rng"] == b.meta["rng"]
    assert (runs / "par" / "stats.csv").read_text() == (runs / "stopped" / "stats.csv").read_text()
    # parallel.json of the resumed process: the run's totals over the ranks (restored
    # from the checkpoint), not the particles it poured and removed itself
    ia, ib = (json.loads((runs / d / "parallel.json").read_text()) for d in ("par", "stopped"))
    assert (ib["inserted"], ib["removed"]) == (ia["inserted"], ia["removed"])
    assert ia["inserted"] == a.meta["flow"]["pours"]["feed"]["n_inserted"] > 100
    assert ia["removed"] == a.meta["flow"]["outlets"]["discharge"] > 50


def test_new_rows_are_the_rows_resize_appends():
    """``ParticleState.new_rows`` (a pour's particles as rows of the rank that owns them)
    gives every per-particle array the values ``resize`` appends on one process: fill
    values (-1 for the wall / mesh slots, a registered field's fill), then position,
    radius, mass, inertia, material, velocity and id, bit for bit."""
    from granulab.bench.dem import BedSpec, make_bed

    _, state, _, _ = make_bed(20, BedSpec(columns=4), "cpu", threads=1)
    state.add_array("probe_fill", (2,), fill=7.0)
    rng = np.random.default_rng(1)
    new = {"positions": rng.random((3, 3)), "radii": 1e-3 * (1.0 + rng.random(3)),
           "density": 2500.0, "material": np.zeros(3, np.int32),
           "velocities": rng.random((3, 3)), "pids": np.array([40, 41, 42])}
    rows = state.new_rows(new)
    n = state.n
    state.resize(np.arange(n), new)
    for k in state.particle_array_names():
        a = np.asarray(getattr(state, k))[n:]
        assert a.dtype == rows[k].dtype and np.array_equal(a, rows[k]), k
    # (resize appends new_rows' rows) the values themselves: fills, then the particles'
    assert np.all(rows["slot_tri"] == -1) and np.all(rows["probe_fill"] == 7.0)
    assert np.all(rows["force"] == 0.0) and rows["pid"].tolist() == [40, 41, 42]
    m = 2500.0 * 4.0 / 3.0 * np.pi * new["radii"] ** 3
    np.testing.assert_array_equal(rows["mass"], m)
    np.testing.assert_array_equal(rows["inertia"], 0.4 * m * new["radii"] ** 2)
    np.testing.assert_array_equal(rows["x"], new["positions"])
    np.testing.assert_array_equal(rows["v"], new["velocities"])
