"""The spray models inside a run (issue 6): nozzle zone, ray casting and droplets through
:class:`~granulab.simulation.Simulation`, their liquid ledgers, exact restart with
droplets, ``granulab analyze`` and the report's spray sections."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from granulab.analysis.residence import pass_statistics
from granulab.io import ResultsStore, load_latest_checkpoint
from granulab.simulation import Simulation

from spray_setup import place, spray_case

NOZZLE = """
[[spray.nozzles]]
position = [0.0, 0.0, 0.2]
direction = [0.0, 0.0, -1.0]
spray_angle = 40.0
mass_flow = 2e-4
length = 0.3
levels = 10
rays = 400
"""
DROPLETS = NOZZLE + """
[spray.droplets]
diameter = 2e-4
density = 1000.0
rate = 4000.0
speed = 20.0
release_radius = 2e-3

[[walls]]
name = "floor"
type = "plane"
point = [0.0, 0.0, -0.1]
normal = [0.0, 0.0, 1.0]
material = "p"
"""


def _bed_under_the_nozzle(sim, n):
    # particles at rest in a horizontal layer across the spray cone (no gravity)
    g = int(np.ceil(np.sqrt(n)))
    u = np.linspace(-0.1, 0.1, g)
    xy = np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)[:n]
    place(sim, np.c_[xy, np.full(n, 0.0)], np.zeros((n, 3)))


def _liquid(sim):
    be = sim.backend
    return be.to_host(sim.state.liquid), be.to_host(sim.state.spray)


@pytest.mark.parametrize("model", ["nozzle_zone", "raycast"])
def test_continuous_models_close_the_liquid_ledger(tmp_path, model):
    case = spray_case(tmp_path, n=49, end=0.02, model=model, extra=NOZZLE)
    sim = Simulation(case, out_dir=tmp_path / "out", device="cpu")
    _bed_under_the_nozzle(sim, 49)
    sim.run()
    led = sim.spray.ledger
    liquid, spray = _liquid(sim)
    # sprayed = 2e-4 kg/s x 0.02 s; sprayed = on particles + overspray (round-off);
    # what the particles hold is what the ledger says they received
    assert led["sprayed"] == pytest.approx(2e-4 * 0.02, rel=1e-9)
    assert led["on_particles"] + led["overspray"] == pytest.approx(led["sprayed"], rel=1e-12)
    assert liquid.sum() == pytest.approx(led["on_particles"], rel=1e-12)
    np.testing.assert_array_equal(liquid, spray[:, 0])
    assert led["on_particles"] > 0.1 * led["sprayed"]      # the layer intercepts the cone
    assert np.all((spray[:, 2] >= 0) & (spray[:, 2] <= 1)) and spray[:, 2].max() > 0
    # the run's liquid ledger closes to round-off and is written per output to results.h5
    row = sim.context.ledgers["liquid"].row()
    assert row["in_sprayed"] == led["sprayed"] and row["out_overspray"] == led["overspray"]
    assert row["stock_on_particles"] == pytest.approx(liquid.sum(), rel=1e-14)
    assert row["relative_residual"] < 1e-12
    with ResultsStore(tmp_path / "out" / "results.h5", "r") as store:
        series = store.read_series("ledger_liquid")
    assert len(series["time"]) >= 1 and np.all(np.abs(series["relative_residual"]) < 1e-12)


def test_droplets_conserve_liquid_and_resume_bit_identically(tmp_path):
    def case(end):
        return spray_case(tmp_path, n=49, end=end, model="droplets", out=0.01, ck=0.02,
                          extra=DROPLETS)

    ref = Simulation(case(0.06), out_dir=tmp_path / "ref", device="cpu")
    _bed_under_the_nozzle(ref, 49)
    ref.run()
    cut = Simulation(case(0.03), out_dir=tmp_path / "cut", device="cpu")
    _bed_under_the_nozzle(cut, 49)
    cut.run()
    Simulation(case(0.06), resume=tmp_path / "cut", device="cpu").run()
    led = ref.spray.ledger
    liquid, _ = _liquid(ref)
    # sprayed = on particles + on walls + airborne + lost (exact in droplet counts)
    assert led["droplets_sprayed"] == pytest.approx(4000 * 0.06, abs=1.0)
    total = led["on_particles"] + led["on_walls"] + led["airborne"] + led["lost"]
    assert total == pytest.approx(led["sprayed"], rel=1e-12)
    assert liquid.sum() == pytest.approx(led["on_particles"], rel=1e-12)
    assert led["on_particles"] > 0
    # the ledger (airborne held; walls and lost out) closes, also across the restart
    row = ref.context.ledgers["liquid"].row()
    assert row["stock_airborne"] == led["airborne"] and row["out_on_walls"] == led["on_walls"]
    assert row["relative_residual"] < 1e-12
    with ResultsStore(tmp_path / "cut" / "results.h5", "r") as store:
        resumed = store.read_series("ledger_liquid")
    assert resumed["time"][-1] == pytest.approx(0.06) and np.all(np.abs(resumed["relative_residual"]) < 1e-12)
    assert resumed["in_sprayed"][-1] == pytest.approx(led["sprayed"], rel=1e-14)
    a, b = (load_latest_checkpoint(tmp_path / d) for d in ("ref", "cut"))
    for k in ("liquid", "spray", "x", "v"):
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    for k in a.arrays:
        if k.startswith("droplets0_droplet_"):
            assert np.array_equal(a.arrays[k], b.arrays[k]), k
    with ResultsStore(tmp_path / "ref" / "results.h5", "r") as s1, \
            ResultsStore(tmp_path / "cut" / "results.h5", "r") as s2:
        e1, e2 = s1.read_events("droplets"), s2.read_events("droplets")
    assert len(e1["fate"]) > 10
    for k in ("t_born", "t_removed", "fate", "pid"):
        assert np.array_equal(e1[k], e2[k]), k
    # the wall film per wall cell holds every droplet that landed on the floor
    from granulab.analysis.run_analysis import analyze

    film = analyze(tmp_path / "ref")["droplets"]["wall_film"]
    n_walls = round(led["on_walls"] / (1000.0 * np.pi / 6 * 2e-4 ** 3))
    assert n_walls > 0
    assert film["floor"]["droplets"] == n_walls == sum(c[3] for c in film["floor"]["cells"])
    assert all(abs(c[2] - (-0.1)) < 0.011 for c in film["floor"]["cells"])  # cells on the floor


def test_analyze_cli_and_report_show_the_spray_zone_statistics(tmp_path):
    # 30 particles on straight lines through the cone: the table-4 statistics of
    # analysis.json equal pass_statistics of the stored pass table.
    case = spray_case(tmp_path, n=30, end=0.3, out=0.02)
    case.output.report = True
    sim = Simulation(case, out_dir=tmp_path / "out", device="cpu")
    rng = np.random.default_rng(4)
    yz = np.stack(np.meshgrid(np.linspace(-0.08, 0.08, 5), np.linspace(-0.05, 0.15, 6)), -1)
    x = np.c_[np.full(30, -0.35), yz.reshape(-1, 2)]  # lines 40 mm apart: no collisions
    place(sim, x, np.c_[rng.uniform(1.5, 2.5, 30), np.zeros((30, 2))])
    sim.run()
    out = tmp_path / "out"
    assert (out / "analysis.json").is_file() and (out / "report.html").is_file()
    (out / "analysis.json").unlink()
    p = subprocess.run([sys.executable, "-m", "granulab.cli", "analyze", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "table 4" in p.stdout + p.stderr
    data = json.loads((out / "analysis.json").read_text())
    with ResultsStore(out / "results.h5", "r") as s:
        passes = s.read_events("spray_passes")
    ref = pass_statistics(passes, 0.3, 30)
    z = data["spray_zone"]
    assert z["n_passes"] == len(passes["pid"]) >= 20
    for k in ("tau_alpha_mean", "tau_alpha_max", "l_alpha_mean", "l_alpha_max"):
        assert z[k] == pytest.approx(ref[k], rel=1e-12), k
    html = (out / "report.html").read_text()
    assert "Spray zone (seed 004 table 4)" in html
    assert 'id="spray_rtd"' in html and "Figure skipped" not in html.split('id="spray_rtd"')[1][:400]
    p = subprocess.run([sys.executable, "-m", "granulab.cli", "analyze", str(tmp_path / "nope")],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 2
