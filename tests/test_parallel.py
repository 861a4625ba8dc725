"""MPI domain decomposition (granulab.parallel, docs/parallel.md).

The pure pieces (quantile cuts, ghost selection, pair-history records) are tested in
process; the decomposed run is launched as ``mpiexec -n 2 granulab run CASE`` in a
subprocess with the venv's launcher (the ``mpich`` wheel of the test extra, else the
system's) and compared with the same case on one process.
"""
from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from granulab.parallel import world_size
from granulab.parallel.decomposition import ghost_mask, imbalance, owner_rank, quantile_cuts
from granulab.parallel.domain import pair_records, records_to_csr
from mpi_setup import GRANULAB, _env, _final, _launcher, _mpi, _serial, _write_case


# ---------------------------------------------------------------------- pure pieces
def test_quantile_cuts_balance_a_bottom_heavy_bed():
    """Exponential heights (a bed with its freeboard): each of 4 slabs gets N/4 particles
    exactly (N divisible by 4, distinct heights), so the imbalance is 0; equal-width
    slabs would put most particles in the lowest one."""
    z = np.random.default_rng(1).exponential(0.01, 4000)
    cuts = quantile_cuts(z, 4)
    counts = np.bincount(owner_rank(z, cuts), minlength=4)
    assert counts.tolist() == [1000, 1000, 1000, 1000]
    assert imbalance(counts) == 0.0
    even = np.linspace(z.min(), z.max(), 5)
    even_counts = np.bincount(np.clip(np.searchsorted(even, z, side="right") - 1, 0, 3), minlength=4)
    assert imbalance(even_counts) > 1.5          # what the quantile cuts avoid
    assert cuts[0] == -np.inf and cuts[-1] == np.inf
    assert imbalance([3, 1]) == 0.5


def test_ghosts_cover_every_pair_across_a_cut():
    """Every pair closer than the cutoff whose particles are owned by different ranks
    has each particle as a ghost on the other's rank (the Verlet-list argument of
    parallel/decomposition.py)."""
    rng = np.random.default_rng(2)
    x = rng.uniform(0.0, 0.01, 3000)
    cuts = quantile_cuts(x, 3)
    own = owner_rank(x, cuts)
    cutoff = 4e-4
    ghosts = [ghost_mask(x, own, cuts, r, cutoff) for r in range(3)]
    i, j = np.nonzero(np.abs(x[:, None] - x[None, :]) < cutoff)
    split = own[i] != own[j]
    assert split.sum() > 100
    for a, b in zip(i[split], j[split]):
        assert ghosts[own[b]][a] and ghosts[own[a]][b]
    for r in range(3):
        assert not np.any(ghosts[r] & (own == r))


def test_pair_history_survives_renumbering_with_sign():
    """A contact's springs go to records keyed by particle id (oriented low -> high id)
    and back into a half list of a different local order: a pair whose owner (lower
    local index) now holds the higher id gets the springs negated (the half list keeps
    them antisymmetric, dem/neighbors.py), the others unchanged; pairs whose lower-id
    particle is not ``responsible`` are left to the other rank."""
    pid = np.array([10, 11, 12, 13])
    start = np.array([0, 2, 3, 3, 3])          # pairs (0,1), (0,2), (1,3)
    j = np.array([1, 2, 3], dtype=np.int32)
    hist = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    touch = np.array([1, 2, 1], dtype=np.int8)
    rec = pair_records(start, j, hist, touch, pid, np.ones(4, bool), np.zeros(4))
    assert rec["pa"].tolist() == [10, 10, 11] and rec["pb"].tolist() == [11, 12, 13]
    # another rank's order: ids 13, 12, 11, 10 (reversed) plus an unrelated particle 99
    new_pid = np.array([13, 12, 99, 11, 10])
    s2, j2, h2, t2 = records_to_csr(rec, new_pid)
    got = {}
    for o in range(5):
        for k in range(s2[o], s2[o + 1]):
            got[(int(new_pid[o]), int(new_pid[j2[k]]))] = (h2[k].tolist(), int(t2[k]))
            assert j2[k] > o
    assert got == {(12, 10): ([-3.0, -4.0], 2), (11, 10): ([-1.0, -2.0], 1),
                   (13, 11): ([-5.0, -6.0], 1)}
    # only particle 10 is owned here: the records of pairs whose lower id is 10
    part = pair_records(start, j, hist, touch, pid, np.array([True, False, False, False]),
                        np.zeros(4))
    assert part["pb"].tolist() == [11, 12]


class SelfComm:
    """A one-rank communicator with the object collectives the layer uses (in process,
    no MPI)."""

    def Get_rank(self):
        return 0

    def Get_size(self):
        return 1

    def allgather(self, x):
        return [x]

    def alltoall(self, xs):
        return list(xs)

    def gather(self, x, root=0):
        return [x]


def test_one_rank_layer_carries_history_and_checks_conservation():
    """The decomposition layer on one rank (in process): its rebuilds renumber the
    particles (coarse-cell order) and carry every spring through the id-keyed pair
    records instead of the solver's index mapping.  A settling bed of 300 beads (skin
    0.02 d: the list is rebuilt twice after the first build in 400 steps) ends where the plain solver's
    does to round-off (positions 1e-12 m; the force sums run in another order), with the
    same touching pairs and springs (1e-13 m).  The exact-conservation check passes,
    then fires on one particle's mass changed by one ulp (which the fsum of the total
    would not even see)."""
    from granulab.bench.dem import BedSpec, make_bed
    from granulab.parallel.domain import DecomposedDEMSolver

    spec = BedSpec(skin_factor=0.02, columns=8)
    model, plain_state, plain, _ = make_bed(300, spec, "cpu", threads=1)
    model2, full, _, _ = make_bed(300, spec, "cpu", threads=1)
    layer = DecomposedDEMSolver(model2, plain.be, SelfComm(), axis=2, check=True)
    local = layer.localize(full)
    for _ in range(400):
        plain.step(plain_state, spec.dt)
        layer.step(local, spec.dt)
    assert local.contacts.rebuilds >= 3 and plain_state.contacts.rebuilds == local.contacts.rebuilds
    be = plain.be

    def by_id(st):
        order = np.argsort(be.to_host(st.pid))
        return be.to_host(st.x)[order]

    assert np.max(np.abs(by_id(plain_state) - by_id(local))) < 1e-12

    def springs(st):
        pid = be.to_host(st.pid)
        nl = st.contacts
        rec = pair_records(be.to_host(nl.start), be.to_host(nl.j), be.to_host(nl.hist),
                           be.to_host(nl.touch), pid, np.ones(st.n, bool), np.zeros(st.n))
        on = (rec["touch"] == 1) | (rec["touch"] == 2)
        return {(int(a), int(b)): h for a, b, h in zip(rec["pa"][on], rec["pb"][on], rec["hist"][on])}

    a, b = springs(plain_state), springs(local)
    assert len(a) > 300 and set(a) == set(b)
    assert max(float(np.max(np.abs(a[k] - b[k]))) for k in a) < 1e-13
    assert max(float(np.max(np.abs(a[k]))) for k in a) > 1e-8
    local.mass[3] = np.nextafter(local.mass[3], 1.0)
    with pytest.raises(AssertionError, match="total mass"):
        layer.rebuild_neighbors(local)


def test_wet_case_runs_under_the_layer_with_its_wiring(tmp_path):
    """Wet contacts are no longer refused under MPI (tests/test_parallel_wet.py runs them
    on 2 ranks): the wet rotor builds under the decomposition layer (in process, one
    rank), its local state carries the liquid bridge block (bridge shares swapped, not
    negated, when a pair's orientation flips), the ghosts get the films with the halo,
    and the wall film cells are the one array the liquid ledger and the checkpoint read.
    Nothing is written before the run."""
    from granulab.config import load_case
    from granulab.parallel.simulation import ParallelSimulation

    case = load_case(Path(__file__).resolve().parents[1] / "src" / "granulab" / "cases" / "rotor"
                     / "rotor_small_wet.toml")
    for blk in case.particles:
        blk.count = 50
    sim = ParallelSimulation(case, out_dir=tmp_path / "out", comm=SelfComm())
    assert sim.local.contacts.lb_col == sim.mirror.contacts.lb_col > 0
    assert sim.solver.halo_fields == ("liquid",) and sim.solver.wet_ranks is sim._wet
    ledger = sim.context.ledger("liquid", "kg")
    assert ledger.stocks()["on_wall_films"] == float(np.sum(sim.solver.wall_film))
    assert ledger.stocks()["on_particles"] > 0.0 and sim.local.n == sim.mirror.n == 50
    assert not (tmp_path / "out").exists()


def test_world_size_reads_the_launcher_environment(monkeypatch):
    """Outside mpirun: 1 (single-process runs stay on the unchanged path, mpi4py is not
    imported); under Open MPI or MPICH: their rank count."""
    for name in ("OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS"):
        monkeypatch.delenv(name, raising=False)
    assert world_size() == 1
    monkeypatch.setenv("PMI_SIZE", "3")
    assert world_size() == 3
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "2")
    assert world_size() == 2


# ---------------------------------------------------------------------- MPI runs
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The bubbling bed on one process and, decomposed along z, on 2 MPI ranks with the
    exact conservation asserts at every rebuild ([parallel] check = true)."""
    d = tmp_path_factory.mktemp("mpi")
    case = _write_case(d)
    serial = subprocess.run([*GRANULAB, "run", str(case), "--out", str(d / "serial")], cwd=d,
                            env=_env(), capture_output=True, text=True, timeout=300)
    assert serial.returncode == 0, serial.stdout + serial.stderr
    par = subprocess.run([*_launcher(), "-n", "2", *GRANULAB, "run", str(case), "--out",
                          str(d / "par")], cwd=d, env=_env(),
                         capture_output=True, text=True, timeout=300)
    assert par.returncode == 0, par.stdout + par.stderr
    return d


def test_decomposed_run_conserves_count_mass_liquid_exactly(runs):
    """2 ranks: particles migrate between them (and the cuts are placed at the count
    median and moved as the bed moves), yet the gathered final state holds every particle once, with the total mass
    and liquid of the start to the bit (math.fsum: the exact sum, order-free); the run
    itself asserted the same at every rebuild ([parallel] check = true), through the
    cut moves of a 1 % rebalancing threshold."""
    import json

    info = json.loads((runs / "par" / "parallel.json").read_text())
    assert info["ranks"] == 2 and info["gas"] == "replicated"
    assert sum(r["owned"] for r in info["per_rank"]) == 714
    assert sum(r["migrated"] for r in info["per_rank"]) > 0
    assert info["rebalances"] >= 2          # the initial cut and at least one move
    assert all(r["ghosts"] > 0 for r in info["per_rank"])
    ck, fin = _final(runs / "par")
    assert ck.time == pytest.approx(0.005, abs=1e-12)
    assert fin["pid"].tolist() == list(range(714))
    rho = 2500.0
    m0 = rho * 4.0 / 3.0 * math.pi * 0.5e-3 ** 3
    assert math.fsum(fin["mass"]) == math.fsum([m0] * 714)
    csv = np.loadtxt(runs / "bed.csv", delimiter=",", skiprows=1)
    assert math.fsum(fin["liquid"]) == math.fsum(csv[:, 7])
    assert np.array_equal(fin["liquid"], csv[:, 7])       # each particle kept its own load


def test_decomposed_run_matches_the_single_process_bed(runs):
    """Same bed statistics as the undecomposed run.  Not bit-identical: an owned
    particle's contact forces are added in another order (its local neighbours differ)
    and a pair straddling the cut is computed on both ranks, each from its own side, so
    the runs differ from the first contact at round-off and collisions amplify that.
    Measured after 400 steps (a checkpoint at 200, which re-localizes the ranks):
    positions 1.4e-16 m, velocities 2.2e-13 m/s apart, the stats
    rows equal to the 10 digits of stats.csv.  Asserted with margin for a chaotic
    amplification on another CPU: positions 1e-12 m, velocities 1e-9 m/s, the stats
    (bed height, mean height, kinetic energy, mean speed, gas pressure drop: the gas
    sees the same particles) 1e-9 relative, contacts and collisions equal; the bed's
    <d> equal to the bit and the CT_NOW contact tallies (below) as on one process."""
    import csv

    def rows(d):
        with open(d / "stats.csv") as f:
            return list(csv.DictReader(f))

    s, p = rows(runs / "serial"), rows(runs / "par")
    assert len(s) == len(p) == 3
    for a, b in zip(s, p):
        assert float(a["time"]) == float(b["time"])
        assert float(a["particles"]) == float(b["particles"]) == 714
        for key in ("bed_height", "mean_z", "kinetic_energy", "mean_speed", "gas_pressure_drop"):
            assert float(b[key]) == pytest.approx(float(a[key]), rel=1e-9, abs=1e-15), key
        assert float(a["contacts"]) == float(b["contacts"])
        assert float(a["collisions"]) == float(b["collisions"])
    cs, fs = _final(runs / "serial")
    cp, fp = _final(runs / "par")
    assert np.array_equal(fs["pid"], fp["pid"])
    assert np.max(np.abs(fs["x"] - fp["x"])) < 1e-12
    assert np.max(np.abs(fs["v"] - fp["v"])) < 1e-9
    # the bed's <d> (taken at the start, collective under MPI) to the bit
    assert cp.meta["coupling"]["d_mean"] == cs.meta["coupling"]["d_mean"] == float(2.0 * np.mean(fs["radius"]))
    # the CT_NOW tallies (owned pair contacts now, their |F_n| and |F_t| sums): a pair
    # across the cut once, on the rank owning its lower id.  Measured: 107 contacts on
    # both (they overcounted before), the force sums 5.5e-10 and 3.2e-9 relative apart
    # (the overlaps of the 1e-16 m apart positions); asserted 1e-6
    from granulab.dem.forces import CT_NOW_COUNT, CT_NOW_FN, CT_NOW_FT

    now_s, now_p = fs["coll"][:, CT_NOW_COUNT].sum(), fp["coll"][:, CT_NOW_COUNT].sum()
    assert now_s == now_p == float(p[-1]["contacts"]) > 50
    for c in (CT_NOW_FN, CT_NOW_FT):
        assert math.fsum(fp["coll"][:, c]) == pytest.approx(math.fsum(fs["coll"][:, c]), rel=1e-6)


def _touching_pairs(d: Path) -> dict:
    """{(lower id, higher id): springs oriented lower -> higher} of the touching pairs in
    the final checkpoint's contact list."""
    from granulab.io import load_latest_checkpoint

    a = load_latest_checkpoint(d).arrays
    n = len(a["pid"])
    rec = pair_records(a["nl_start"], a["nl_j"], a["nl_hist"], a["nl_touch"], a["pid"],
                       np.ones(n, bool), np.zeros(n))
    on = (rec["touch"] == 1) | (rec["touch"] == 2)
    return {(int(p), int(q)): h for p, q, h in zip(rec["pa"][on], rec["pb"][on], rec["hist"][on])}


def test_contact_history_is_carried_across_ranks(runs):
    """The springs of every touching pair at the end (gathered from both ranks, after
    the migrations and cut moves) are those of the single-process run: the same set of
    touching pairs (107 here), each tangential / rolling spring within 1e-13 m (the
    springs reach 6.8e-6 m; measured 6e-16 m apart: round-off of the different force
    order, as for the positions).  A run that
    dropped a pair's history at a migration would restart its spring from zero."""
    s, p = _touching_pairs(runs / "serial"), _touching_pairs(runs / "par")
    assert len(s) > 20
    assert set(s) == set(p)
    springs = np.array([s[k] for k in s])
    assert np.max(np.abs(springs)) > 1e-8
    assert max(float(np.max(np.abs(s[k] - p[k]))) for k in s) < 1e-13


def test_decomposed_checkpoint_resumes_on_one_process(runs, tmp_path):
    """The decomposed run's final checkpoint (gathered on rank 0, its contact list a
    half list of the gathered pair records, marked for rebuild) continues on one process:
    resumed to 0.006 s (80 more steps) it stays within 1e-12 m of the single-process run
    resumed from its own checkpoint (measured ~1e-16 m: the two states differ by
    round-off).  Without the carried springs the touching pairs would restart theirs
    from zero, ~1e-6 m, and the runs would part by far more."""
    for name in ("serial", "par"):
        shutil.copytree(runs / name, tmp_path / name)
        r = subprocess.run([*GRANULAB, "run", "--resume", str(tmp_path / name), "--until", "0.006"],
                           cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
    ck_s, fs = _final(tmp_path / "serial")
    ck_p, fp = _final(tmp_path / "par")
    assert ck_s.time == ck_p.time == pytest.approx(0.006, abs=1e-12)
    assert np.array_equal(fs["pid"], fp["pid"])
    assert np.max(np.abs(fs["x"] - fp["x"])) < 1e-12
    s, p = _touching_pairs(tmp_path / "serial"), _touching_pairs(tmp_path / "par")
    assert set(s) == set(p)
    assert max(float(np.max(np.abs(s[k] - p[k]))) for k in s) < 1e-13


def _drop_checkpoints_after(d: Path, step: int) -> None:
    """Leave ``d`` as if its run had stopped at ``step``: later checkpoints removed."""
    for f in (d / "checkpoints").glob("ckpt_*.npz"):
        if int(f.stem.split("_")[1]) > step:
            f.unlink()
    latest = d / "checkpoints" / "latest"
    if latest.exists():
        latest.unlink()


@pytest.fixture(scope="module")
def stopped(runs):
    """The bubbling bed on 2 ranks stopped at t1 = 0.0025 s (``--until``: its end, and a
    checkpoint time of the uninterrupted run) and resumed on 2 ranks to 0.005 s."""
    d = runs / "stopped"
    _mpi(runs, "run", str(runs / "case.toml"), "--out", str(d), "--until", "0.0025")
    t1 = load_ck(d)
    _mpi(runs, "run", "--resume", str(d))
    return d, t1


def load_ck(d: Path):
    from granulab.io import load_latest_checkpoint

    return load_latest_checkpoint(d)


def test_mpi_resume_is_bit_identical_to_the_uninterrupted_decomposed_run(stopped, runs):
    """``mpiexec -n 2 granulab run --until t1`` then ``mpiexec -n 2 granulab run --resume``
    to t2 = 0.005 s ends in the state of the uninterrupted 2-rank run, bit for bit: every
    per-particle array (positions, velocities, spins, forces, wall springs, tallies,
    gas-coupling arrays, by id), the contact list and its springs, the gas, and every
    stats row.  Why it can be exact: under MPI every checkpoint re-localizes the ranks
    from the gathered state (even blocks, cuts at the count quantiles, the contact list
    rebuilt from the id-keyed pair records), in the run that writes it as in the run
    that resumes from it.  Count, mass and liquid are exact across the restart."""
    d, t1 = stopped
    assert t1.time == pytest.approx(0.0025, abs=1e-12) and t1.step == 200
    a, b = load_ck(runs / "par"), load_ck(d)
    assert a.step == b.step == 400
    oa, ob = np.argsort(a.arrays["pid"]), np.argsort(b.arrays["pid"])
    compared = 0
    for k, va in a.arrays.items():
        va, vb = np.asarray(va), np.asarray(b.arrays[k])
        if va.ndim and va.shape[0] == 714 and not k.startswith(("nl_", "gas_")):
            va, vb = va[oa], vb[ob]
        assert va.dtype == vb.dtype and np.array_equal(va, vb), k
        compared += 1
    assert compared > 20 and len(a.arrays["nl_j"]) > 50
    assert (runs / "par" / "stats.csv").read_text() == (d / "stats.csv").read_text()
    _, fin = _final(d)
    assert fin["pid"].tolist() == list(range(714))
    csv = np.loadtxt(runs / "bed.csv", delimiter=",", skiprows=1)
    assert np.array_equal(fin["liquid"], csv[:, 7])
    m0 = 2500.0 * 4.0 / 3.0 * math.pi * 0.5e-3 ** 3
    assert math.fsum(fin["mass"]) == math.fsum([m0] * 714)


def test_one_process_checkpoint_resumes_under_mpi(runs, tmp_path):
    """The single-process run's checkpoint at 0.0025 s (rows re-sorted, a valid contact
    list) continues on 3 ranks (two cuts; oversubscribed here) to 0.005 s: within
    1e-12 m and 1e-9 m/s of the single-process run's own end (the tolerance of the
    decomposed-vs-one-process comparison above: the force sums run in another order,
    round-off; measured 1e-16 m), with the same touching pairs and springs (1e-13 m),
    every particle once and its mass and liquid exact.  (A resume whose pair records
    were routed by the checkpoint's coordinates instead of those after the first
    drift lost the history of a particle crossing a cut in that step: 5e-11 m here.)"""
    d = tmp_path / "serial"
    shutil.copytree(runs / "serial", d)
    _drop_checkpoints_after(d, 200)
    _mpi(tmp_path, "run", "--resume", str(d), n=3)
    ck, fp = _final(d)
    _, fs = _final(runs / "serial")
    assert ck.time == pytest.approx(0.005, abs=1e-12)
    assert np.array_equal(fs["pid"], fp["pid"]) and np.array_equal(fs["liquid"], fp["liquid"])
    assert np.array_equal(fs["mass"], fp["mass"])
    assert np.max(np.abs(fs["x"] - fp["x"])) < 1e-12
    assert np.max(np.abs(fs["v"] - fp["v"])) < 1e-9
    s, p = _touching_pairs(runs / "serial"), _touching_pairs(d)
    assert len(s) > 20 and set(s) == set(p)
    assert max(float(np.max(np.abs(s[k] - p[k]))) for k in s) < 1e-13
    info = json.loads((d / "parallel.json").read_text())
    assert info["ranks"] == 3 and sum(r["owned"] for r in info["per_rank"]) == 714


def test_from_with_contacts_under_mpi(runs, tmp_path):
    """``--from DIR:TIME --contacts`` on 2 ranks starts from the single-process run's
    particles and contact history at 0.0025 s as the same ``--from`` run on one process
    does: their first checkpoints (after the initial force pass, which advances the
    springs by one increment) hold the source's touching pairs with the same springs
    (1e-13 m; they reach 1e-6 m) and the same wall forces, and 100 steps on the two are
    within 1e-12 m, every particle once with its mass and liquid.  (This test found the
    one-process run skipping every wall contact until its first rebuild: the kept valid
    contact list came without a wall mask; DEMSolver.initialize now computes it.)"""
    src = f"{runs / 'serial'}:0.0025"
    for name, launch in (("one", _serial), ("two", lambda d, *a: _mpi(d, *a))):
        launch(tmp_path, "run", str(runs / "case.toml"), "--out", str(tmp_path / name), "--from",
               src, "--contacts", "--until", "0.00125")
    from granulab.io.checkpoint import list_checkpoints, load_checkpoint

    def touching(a):
        n = len(a["pid"])
        rec = pair_records(a["nl_start"], a["nl_j"], a["nl_hist"], a["nl_touch"], a["pid"],
                           np.ones(n, bool), np.zeros(n))
        on = (rec["touch"] == 1) | (rec["touch"] == 2)
        return {(int(p), int(q)): h for p, q, h in zip(rec["pa"][on], rec["pb"][on], rec["hist"][on])}

    source = next(load_checkpoint(p) for k, p in list_checkpoints(runs / "serial") if k == 200)
    s0 = touching(source.arrays)
    one, two = (touching(load_checkpoint(list_checkpoints(tmp_path / n)[0][1]).arrays)
                for n in ("one", "two"))
    assert len(s0) > 20 and set(s0) == set(one) == set(two)
    assert max(float(np.max(np.abs(one[k] - two[k]))) for k in s0) < 1e-13
    assert max(float(np.max(np.abs(one[k]))) for k in s0) > 1e-8
    # the walls act from the first step on both (one process kept the source's valid
    # contact list: its wall mask is computed at the start, not left empty to a rebuild)
    w1, w2 = (load_checkpoint(list_checkpoints(tmp_path / n)[0][1]).arrays["wall_tally"][:, :, 2]
              for n in ("one", "two"))
    assert w1.sum() > 0 and w1.sum() == pytest.approx(w2.sum(), rel=1e-9)
    _, f1 = _final(tmp_path / "one")
    ck, f2 = _final(tmp_path / "two")
    assert ck.time == pytest.approx(0.00125, abs=1e-12)
    assert np.array_equal(f1["pid"], f2["pid"]) and np.array_equal(f1["liquid"], f2["liquid"])
    assert np.array_equal(f1["mass"], f2["mass"])
    assert np.max(np.abs(f1["x"] - f2["x"])) < 1e-12
    assert np.max(np.abs(f1["v"] - f2["v"])) < 1e-9


def test_mpi_run_option_errors_exit_with_code_2(tmp_path):
    """Under MPI as on one process: --resume of a directory without a case or a
    checkpoint, and --contacts without --from, are refused with a message, exit code 2."""
    r = _mpi(tmp_path, "run", "--resume", str(tmp_path), code=2)
    assert "no case.toml there" in r.stdout + r.stderr
    r = _mpi(tmp_path, "run", "--contacts", code=2)
    assert "--contacts needs --from" in r.stdout + r.stderr
