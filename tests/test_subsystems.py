"""The subsystem protocol (granulab.subsystems): a per-particle field declared once by a
toy subsystem reaches the state, the checkpoint (exact restart), results.h5, the .vtp
series and Results; the run loop calls the hooks in the documented order; the declared
fields match what the state and the gas solver hold; docs/fields.md is current."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from granulab import Results
from granulab.cli import CASES_DIR
from granulab.config import load_case
from granulab.io import load_latest_checkpoint
from granulab.io.checkpoint import list_checkpoints, load_checkpoint
from granulab.io.vtk import read_pvd, read_vtp
from granulab.simulation import Simulation
from granulab.subsystems import SUBSYSTEMS, FieldSpec, Subsystem, register_subsystem
from granulab.subsystems.fields import allocate_particle_fields
from granulab.subsystems.reference import fields_markdown

ROOT = Path(__file__).resolve().parents[1]
FILL = -1.0  # value of a particle that has not been stepped by the toy yet


class ToyWork(Subsystem):
    """Integrates each particle's kinetic energy over time (W = sum 1/2 m |v|^2 dt [J s])
    after every DEM step: a history-dependent per-particle field, so an inexact restart or
    a lost re-sort would show."""

    name = "toy_work"
    FIELDS = (FieldSpec("toy_work", "per_particle", (), np.float64, "J s",
                        "time integral of the kinetic energy", results=True, vtk="toy_work_vtk",
                        fill=FILL),
              FieldSpec("toy_scratch", "per_particle", (2,), np.float32, "m/s",
                        "|v| now, recomputed every step", checkpointed=False))

    def __init__(self, ctx):
        self.state, self.dt = ctx.state, ctx.dt
        self.xp = ctx.backend.xp

    @classmethod
    def build(cls, case, ctx):
        return cls(ctx)

    def after_dem_step(self, step, time):
        st, xp = self.state, self.xp
        e = 0.5 * st.mass * xp.sum(st.v ** 2, axis=1) * self.dt
        st.toy_work[...] = xp.where(st.toy_work == FILL, 0.0, st.toy_work) + e
        st.toy_scratch[:, 0] = xp.sqrt(xp.sum(st.v ** 2, axis=1))


def registry_with(*extra: tuple[type, str | None]) -> dict:
    """SUBSYSTEMS plus test subsystems inserted before the given name (None: at the end)."""
    items = list(SUBSYSTEMS.items())
    for cls, before in extra:
        names = [n for n, _ in items]
        items.insert(names.index(before) if before else len(items), (cls.name, cls))
    return dict(items)


def pour_case():
    """The shipped pour/outlet hopper, fast pouring (particles arrive during the test)."""
    case = load_case(CASES_DIR / "dem" / "hopper_pour.toml")
    case.pour[0].rate = 20000.0
    case.pour[0].interval = 2e-4
    case.run.output_interval = 5e-4   # 50 steps
    case.run.checkpoint_interval = 1e-3
    case.output.report = False
    return case


def by_pid(sim, name):
    be, st = sim.backend, sim.state
    return be.to_host(getattr(st, name))[np.argsort(be.to_host(st.pid))]


def test_declared_particle_field_reaches_checkpoint_results_vtk_and_restarts_exactly(tmp_path):
    reg = registry_with((ToyWork, "probes"))
    n_end = 200  # steps (dt = 1e-5 s)
    ref = Simulation(pour_case(), out_dir=tmp_path / "ref", device="cpu", subsystems=reg)
    assert [s.name for s in ref.subsystems] == ["dem", "particle_flow", "toy_work", "probes"]
    ref.run(until=n_end * 1e-5)
    st = ref.state
    assert st.n > 10  # poured during the run
    work = by_pid(ref, "toy_work")
    assert np.all(work >= 0.0) and np.any(work > 0.0)  # every particle stepped at least once

    # checkpoint: the field is there bit for bit; the non-checkpointed one is not
    ck = load_latest_checkpoint(tmp_path / "ref")
    assert ck.step == n_end
    assert np.array_equal(ck.arrays["toy_work"], np.asarray(st.toy_work))
    assert "toy_scratch" not in ck.arrays and "x" in ck.arrays

    # results.h5 snapshot and Results (the last output is at the end: 200 = 4 x 50 steps)
    r = Results(tmp_path / "ref")
    p = r.particles(-1)
    assert p["time"] == pytest.approx(n_end * 1e-5, rel=1e-12)
    assert np.array_equal(p["toy_work"], np.asarray(st.toy_work))
    assert "toy_scratch" not in p
    info = r.fields()
    assert info["toy_work"]["unit"] == "J s" and info["toy_work"]["subsystem"] == "toy_work"
    assert info["toy_work"]["location"] == "per_particle" and info["x"]["subsystem"] == "dem"

    # .vtp series: under its VTK name, in particle order
    last = read_pvd(tmp_path / "ref" / "particles.pvd")[-1]
    vtp = read_vtp(tmp_path / "ref" / last.file)
    assert np.array_equal(vtp.point_data["toy_work_vtk"], np.asarray(st.toy_work))
    assert np.array_equal(vtp.points, np.asarray(st.x))

    # exact restart: stop at step 100 (checkpoint), resume to 200; pid-sorted bit identity
    cut = Simulation(pour_case(), out_dir=tmp_path / "cut", device="cpu", subsystems=reg)
    cut.run(until=100 * 1e-5)
    res = Simulation(pour_case(), resume=tmp_path / "cut", device="cpu", subsystems=reg)
    res.run(until=n_end * 1e-5)
    assert res.state.n == st.n
    for name in ("x", "v", "w", "toy_work"):
        assert np.array_equal(by_pid(res, name), by_pid(ref, name)), name


def test_old_checkpoint_without_the_field_resumes_at_its_fill_value(tmp_path):
    case = pour_case()
    Simulation(case, out_dir=tmp_path / "o", device="cpu").run(until=100 * 1e-5)
    assert "toy_work" not in load_latest_checkpoint(tmp_path / "o").arrays
    res = Simulation(pour_case(), resume=tmp_path / "o", device="cpu",
                     subsystems=registry_with((ToyWork, None)))
    res._open_outputs()  # restores the checkpoint (as run() does first)
    try:
        n = res.state.n
        assert n > 0 and res.state.toy_work.shape == (n,)
        assert np.all(np.asarray(res.state.toy_work) == FILL)
    finally:
        res._close_outputs()


class Recorder(Subsystem):
    """Logs every hook call as (name, hook, step) into a shared list; its
    ``before_dem_step`` claims a gas step at every third step."""

    name = "rec_a"
    log: list = []

    def __init__(self, ctx):
        self.st = ctx.state

    @classmethod
    def build(cls, case, ctx):
        return cls(ctx)

    def _rec(self, hook):
        self.log.append((self.name, hook, self.st.step_count))

    def at_open(self, out):
        self._rec("at_open")

    def at_start(self):
        self._rec("at_start")

    def before_dem_step(self, step):
        assert step == self.st.step_count
        self._rec("before_dem_step")
        return step % 3 == 0

    def after_gas_step(self, step):
        self._rec("after_gas_step")

    def after_dem_step(self, step, time):
        assert step == self.st.step_count and time == step * 1e-5
        self._rec("after_dem_step")

    def stats(self):
        self._rec("stats")
        return {f"{self.name}_steps": float(self.st.step_count)}

    def at_output(self, out, time, index):
        self._rec("at_output")

    def at_checkpoint(self):
        self._rec("at_checkpoint")
        return {f"{self.name}_arr": np.arange(3)}, {self.name: {"k": self.st.step_count}}

    def restore(self, arrays, meta):
        self._rec("restore")

    def at_end(self):
        self._rec("at_end")


class RecorderB(Recorder):
    name = "rec_b"

    def before_dem_step(self, step):
        self._rec("before_dem_step")
        return None  # no gas step of its own


def test_hooks_are_called_in_run_order(tmp_path):
    log: list = []
    Recorder.log = log
    reg = registry_with((Recorder, "particle_flow"), (RecorderB, None))
    case = pour_case()
    case.run.output_interval = 2e-5      # every 2 steps
    case.run.checkpoint_interval = 3e-5  # every 3 steps
    sim = Simulation(case, out_dir=tmp_path / "o", device="cpu", subsystems=reg)
    assert [s.name for s in sim.subsystems] == ["dem", "rec_a", "particle_flow", "probes", "rec_b"]
    sim.run(until=4e-5)

    def expect_output(k):
        return [(n, "stats", k) for n in ("rec_a", "rec_b")] + \
               [(n, "at_output", k) for n in ("rec_a", "rec_b")]

    def expect_checkpoint(k):
        return [(n, "at_checkpoint", k) for n in ("rec_a", "rec_b")]

    want = [("rec_a", "at_open", 0), ("rec_b", "at_open", 0),
            ("rec_a", "at_start", 0), ("rec_b", "at_start", 0),
            *expect_output(0), *expect_checkpoint(0)]
    for k in range(4):
        want += [("rec_a", "before_dem_step", k), ("rec_b", "before_dem_step", k)]
        if k % 3 == 0:  # rec_a claimed a gas step: after_gas_step for everyone, before the DEM step
            want += [("rec_a", "after_gas_step", k), ("rec_b", "after_gas_step", k)]
        want += [("rec_a", "after_dem_step", k + 1), ("rec_b", "after_dem_step", k + 1)]
        if (k + 1) % 2 == 0:
            want += expect_output(k + 1)
        if (k + 1) % 3 == 0:
            want += expect_checkpoint(k + 1)
    want += expect_checkpoint(4)  # final checkpoint (4 is not a multiple of 3)
    want += [("rec_a", "at_end", 4), ("rec_b", "at_end", 4)]
    assert log == want

    # their checkpoint arrays and meta are in the checkpoint; their stats in stats.csv
    ck = load_checkpoint(list_checkpoints(tmp_path / "o")[-1][1])
    assert ck.meta["rec_a"] == {"k": 4} and np.array_equal(ck.arrays["rec_b_arr"], np.arange(3))
    s = Results(tmp_path / "o").series_arrays()
    assert np.array_equal(s["rec_a_steps"], [0.0, 2.0, 4.0])

    # resume: restore is called in order, at the checkpoint's step, before any step
    log.clear()
    Simulation(case, resume=tmp_path / "o", device="cpu", subsystems=reg).run(until=5e-5)
    assert log[:4] == [("rec_a", "restore", 4), ("rec_b", "restore", 4),
                       ("rec_a", "at_open", 4), ("rec_b", "at_open", 4)]
    assert ("rec_a", "at_start", 4) not in log


def test_checkpoint_names_may_not_clash(tmp_path):
    class Clash(Recorder):
        name = "clash"

        def at_checkpoint(self):
            return {"wall_params": np.zeros(1)}, {}

    Recorder.log = []
    sim = Simulation(pour_case(), out_dir=tmp_path / "o", device="cpu",
                     subsystems=registry_with((Clash, None)))
    with pytest.raises(ValueError, match="clash.*wall_params"):
        sim.checkpoint()


def test_declared_fields_match_the_state_and_the_gas_solver(tmp_path):
    """The default case (gas, coupling, spray with zone tracking, probes): every
    per-particle array the state holds is declared by exactly one subsystem with its
    dtype and integer shape, and the gas's declared cell fields are what
    GasSolver.fields() writes."""
    case = load_case(CASES_DIR / "default.toml")
    for blk in case.particles:
        blk.count = 50
    sim = Simulation(case, out_dir=tmp_path / "o", device="cpu")
    assert [s.name for s in sim.subsystems] == ["dem", "gas", "coupling", "spray", "probes", "thermal",
                                               "ledgers"]
    declared = {}
    for s in sim.subsystems:
        for f in s.fields():
            if f.location == "per_particle":
                assert f.name not in declared, f"{f.name} declared twice"
                declared[f.name] = f
    st = sim.state
    assert set(st.particle_array_names()) == set(declared)
    for name, f in declared.items():
        a = getattr(st, name)
        assert a.shape[0] == st.n and np.dtype(a.dtype) == np.dtype(f.dtype), name
        if f.concrete:
            assert a.shape[1:] == f.shape, name
    cells = {f.name: f for f in sim.subsystem("gas").fields() if f.location == "per_cell"}
    written = sim.gas.fields()
    assert set(written) == set(cells)
    for name, a in written.items():
        assert a.shape == tuple(sim.gas.grid.shape) + cells[name].shape, name


def test_allocation_checks_and_registration_order():
    from granulab.backend import get_backend
    from granulab.dem.state import ParticleState

    st = ParticleState(get_backend("cpu"), 4, 1, 2, 1e-3)
    with pytest.raises(ValueError, match="declared shape"):
        allocate_particle_fields(st, [FieldSpec("x", "per_particle", (2,))], owner="t")
    with pytest.raises(ValueError, match="declared dtype"):
        allocate_particle_fields(st, [FieldSpec("pid", "per_particle", (), np.int32)], owner="t")
    allocate_particle_fields(st, [FieldSpec("film", "per_particle", (2,), np.float32, fill=7.0)])
    assert st.film.shape == (4, 2) and st.film.dtype == np.float32 and np.all(st.film == 7.0)
    # kept consistent by re-sorting and by insertion (new particles at the fill value)
    st.film[:, 0] = np.arange(4)
    st.permute(np.array([3, 2, 1, 0]))
    assert np.array_equal(st.film[:, 0], [3, 2, 1, 0])
    st.resize(np.array([0, 2]), {"positions": np.zeros((1, 3)), "radii": np.full(1, 1e-3),
                                 "density": 1000.0, "pids": np.array([9])})
    assert np.array_equal(st.film[:, 0], [3, 1, 7.0]) and np.all(st.film[:, 1] == 7.0)
    with pytest.raises(ValueError, match="location"):
        FieldSpec("bad", "per_atom")

    saved = dict(SUBSYSTEMS)
    try:
        class Late(Subsystem):
            name = "late"

        register_subsystem(Late, before="probes")
        assert list(SUBSYSTEMS)[-4:] == ["late", "probes", "thermal", "ledgers"]

        class Plain(Subsystem):
            name = "plain"

        register_subsystem(Plain)  # without `before`: still ahead of the ledgers
        assert list(SUBSYSTEMS)[-3:] == ["thermal", "plain", "ledgers"]
        with pytest.raises(ValueError, match="no such subsystem"):
            register_subsystem(Late, before="nope")
    finally:
        SUBSYSTEMS.clear()
        SUBSYSTEMS.update(saved)


def test_fields_reference_is_up_to_date():
    assert (ROOT / "docs" / "fields.md").read_text().strip() == fields_markdown().strip()
