"""The bed's mean diameter <d> of the drag closures (``coupling.drag = "lb_polydisperse"``
without ``coupling.mean_diameter``): taken at the start when the run starts with
particles (as before, to the bit), else at the first gas step that has particles (a
pour into an empty apparatus; it was 1 m), logged, and carried by the checkpoint.  One
module fixture runs the poured case once (and its resume) on one process."""
from __future__ import annotations

import logging
import math
import shutil

import numpy as np
import pytest

from granulab.config import load_case
from granulab.coupling.coupler import number_mean_diameter
from granulab.simulation import Simulation
from mpi_setup import CASE as BED_CASE
from mpi_setup import _final
from test_parallel import _drop_checkpoints_after

D = 1.0e-3  # the poured beads' diameter [m]

#: the MPI bubbling bed (tests/mpi_setup.py) with the polydisperse drag, started empty
#: and fed by a mono pour from above from 0.5 ms on; 240 steps, checkpoints every 80
POUR = (BED_CASE.replace('drag = "gidaspow"', 'drag = "lb_polydisperse"')
        .replace("end_time = 0.005", "end_time = 0.003")
        .replace("output_interval = 0.0025", "output_interval = 0.001")
        .replace("checkpoint_interval = 0.0025", "checkpoint_interval = 0.001\ncheckpoints_kept = 4")
        .replace('[[particles]]\nname = "bed"\nmaterial = "glass"\nfile = "bed.csv"\n', f"""
[[pour]]
name = "feed"
material = "glass"
size = {{ kind = "mono", diameter = {D!r} }}
region = {{ type = "box", lo = [0.001, 0.0005, 0.03], hi = [0.019, 0.0035, 0.046] }}
rate = 60000.0
velocity = [0.0, 0.0, -0.3]
start = 0.0005
interval = 2.5e-4
"""))


@pytest.fixture(scope="module")
def poured(tmp_path_factory):
    """The poured case run to the end (its <d> and log lines), and resumed from a copy
    of its results cut back to the checkpoint at step 160."""
    d = tmp_path_factory.mktemp("dmean")
    (d / "case.toml").write_text(POUR)
    case = load_case(d / "case.toml")
    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    logger = logging.getLogger("granulab.coupling.coupler")
    handler, level = Keep(), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        sim = Simulation(case, out_dir=d / "run", device="cpu")
        sim.run()
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    shutil.copytree(d / "run", d / "resumed")
    _drop_checkpoints_after(d / "resumed", 160)
    Simulation(load_case(d / "case.toml"), resume=d / "resumed", device="cpu").run()
    return d, sim, records


def test_a_pour_into_an_empty_bed_takes_the_poured_mean_diameter(poured):
    """The run starts empty (the step-0 checkpoint holds no <d>), the first gas step with
    particles takes theirs: for a mono pour exactly d (it was 1 m), logged once; every
    later checkpoint keeps it."""
    from granulab.io.checkpoint import list_checkpoints, load_checkpoint

    d, sim, records = poured
    assert sim.state.n > 50 and np.all(np.asarray(sim.state.radius) == 0.5 * D)
    assert sim.coupler.d_mean == D
    cks = {step: load_checkpoint(p) for step, p in list_checkpoints(d / "run")}
    assert sorted(cks) == [0, 80, 160, 240]
    assert cks[0].meta["coupling"]["d_mean"] is None
    assert all(cks[s].meta["coupling"]["d_mean"] == D for s in (80, 160, 240))
    taken = [m for m in records if "<d> =" in m]
    assert len(taken) == 1 and repr(D) in taken[0], records
    # the drag of the particles the gas steps saw (those poured since the last have none yet)
    beta = np.asarray(sim.state.drag_beta)
    assert np.all(np.isfinite(beta)) and np.count_nonzero(beta > 0.0) > sim.state.n // 2


def test_a_resume_carries_the_mean_diameter_bit_for_bit(poured):
    """Resumed from the checkpoint at step 160 (<d> taken before it), the run ends in the
    uninterrupted run's state to the bit (every per-particle array, the gas, <d>)."""
    d, _, _ = poured
    a, _ = _final(d / "run")
    b, _ = _final(d / "resumed")
    assert a.step == b.step == 240 and a.meta["coupling"] == b.meta["coupling"]
    for k, va in a.arrays.items():
        assert np.array_equal(np.asarray(va), np.asarray(b.arrays[k])), k
    assert (d / "run" / "stats.csv").read_text() == (d / "resumed" / "stats.csv").read_text()


def test_a_bed_present_at_the_start_keeps_its_mean_diameter_to_the_bit(tmp_path):
    """Particles at the start: <d> is taken at the start as before, numpy's mean of the
    start rows (2 * mean(r)), to the bit (a polydisperse bed: 1.0-1.3 mm)."""
    rng = np.random.default_rng(4)
    i, k = np.meshgrid(np.arange(12), np.arange(6), indexing="ij")
    lines = ["x,y,z,diameter"]
    for a, b in zip(i.ravel(), k.ravel()):
        lines.append(f"{float(0.0009 + 1.5e-3 * a)!r},0.002,{float(0.0009 + 1.5e-3 * b)!r},"
                     f"{float(rng.uniform(1.0e-3, 1.3e-3))!r}")
    (tmp_path / "bed.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "case.toml").write_text(POUR.replace("end_time = 0.003", "end_time = 0.0005")
                                        .replace("[[pour]]", '[[particles]]\nname = "bed"\n'
                                                 'material = "glass"\nfile = "bed.csv"\n\n[[pour]]')
                                        .replace("start = 0.0005", "start = 0.01"))
    sim = Simulation(load_case(tmp_path / "case.toml"), out_dir=tmp_path / "o", device="cpu")
    r0 = np.asarray(sim.state.radius).copy()
    assert r0.shape == (72,) and r0.min() < r0.max()
    sim.run()
    assert sim.coupler.d_mean == float(2.0 * np.mean(r0))


def test_number_mean_diameter():
    """The start's mean is numpy's; the exact one is order-free, exactly 2 r for equal
    radii (numpy's pairwise mean is not: 2 * mean of ten 0.5 mm radii is 1 ulp off) and
    the mean to round-off otherwise; None without particles."""
    assert number_mean_diameter(np, np.zeros(0)) is None
    assert number_mean_diameter(np, np.zeros(0), exact=True) is None
    mono = np.full(10, 0.5e-3)
    assert number_mean_diameter(np, mono, exact=True) == 1e-3
    assert number_mean_diameter(np, mono) == float(2.0 * np.mean(mono)) != 1e-3
    r = np.random.default_rng(2).uniform(0.3e-3, 0.7e-3, 1001)
    exact = number_mean_diameter(np, r, exact=True)
    assert exact == number_mean_diameter(np, r[::-1].copy(), exact=True)
    assert exact == pytest.approx(2.0 * math.fsum(r) / r.size, rel=1e-15, abs=0.0)
    assert number_mean_diameter(np, r) == float(2.0 * np.mean(r))
