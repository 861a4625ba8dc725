"""The discrete droplet spray under MPI (granulab.parallel.spray, docs/parallel.md): the
bubbling bed of tests/mpi_setup.py, open at the top and cut along x, sprayed with
droplets from two nozzles (one down into the bed across the cut, one up and out of the
domain), on one process and as ``mpiexec -n 2 granulab run``, and a 2-rank resume.  One
module fixture runs each launch mode once (CI time)."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from mpi_setup import _final as _state
from mpi_setup import _mpi, _serial, _series, _write_case

#: the box column without its top (droplets carried up leave the domain there), as planes
WALLS_BOX = """[[walls]]
name = "column"
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.02, 0.004, 0.05]
material = "perspex"
"""
WALLS_OPEN = "".join(f"""[[walls]]
name = "{name}"
type = "plane"
point = {point}
normal = {normal}
material = "perspex"
""" for name, point, normal in (
    ("floor", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), ("left", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
    ("right", [0.02, 0.0, 0.0], [-1.0, 0.0, 0.0]), ("front", [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ("back", [0.0, 0.004, 0.0], [0.0, -1.0, 0.0])))

SPRAY = """
[spray]
model = "droplets"
zone = { type = "cone", origin = [0.01, 0.002, 0.03], direction = [0.0, 0.0, -1.0], half_angle = 15.0, length = 0.03 }

[[spray.nozzles]]
name = "down"
position = [0.01, 0.002, 0.03]
direction = [0.0, 0.0, -1.0]
spray_angle = 30.0
mass_flow = 0.0

[[spray.nozzles]]
name = "up"
position = [0.01, 0.002, 0.04]
direction = [0.0, 0.0, 1.0]
spray_angle = 10.0
mass_flow = 0.0

[spray.droplets]
diameter = 5e-5
rate = 1.0e5
speed = 20.0
release_radius = 5e-4
"""


#: the end of the 2-rank runs [s] (300 steps; a checkpoint at 200)
END = "0.00375"


def droplet_case(d: Path) -> Path:
    """The bubbling bed (714 beads, jet + background air) with the droplet spray, the
    open-topped column and the cut along x (droplets with wet contacts:
    tests/test_parallel_wet.py)."""
    case = _write_case(d)
    text = case.read_text().replace(WALLS_BOX, WALLS_OPEN).replace('axis = "z"', 'axis = "x"')
    assert WALLS_OPEN in text and 'axis = "x"' in text
    case.write_text(text + SPRAY)
    return case


@pytest.fixture(scope="module")
def sprayed(tmp_path_factory):
    """The droplet case to 0.0025 s (200 steps) on one process; to 0.00375 s on 2 ranks
    (a checkpoint at 0.0025 s on the way; exact conservation asserts at every rebuild);
    and that 2-rank run cut at its checkpoint at 0.0025 s and resumed on 2 ranks; and to
    0.0025 s on 2 ranks with the gas cells split (``[parallel] gas = "slabs"``)."""
    d = tmp_path_factory.mktemp("droplets")
    case = droplet_case(d)
    _serial(d, "run", str(case), "--out", str(d / "serial"), "--until", "0.0025")
    _mpi(d, "run", str(case), "--out", str(d / "par"), "--until", END)
    from granulab.io.checkpoint import list_checkpoints

    cut = d / "cut"
    shutil.copytree(d / "par", cut)
    (cut / "checkpoints" / "latest").unlink(missing_ok=True)
    for path in (p for step, p in list_checkpoints(cut) if step > 200):
        Path(path).unlink()
    _mpi(d, "run", "--resume", str(cut), "--until", END)
    slabs = d / "slabs.toml"
    text = case.read_text().replace("check = true", 'check = true\ngas = "slabs"', 1)
    assert 'gas = "slabs"' in text
    slabs.write_text(text)
    _mpi(d, "run", str(slabs), "--out", str(d / "slabs"), "--until", "0.0025")
    return d


def _events(d: Path) -> dict:
    from granulab.io import ResultsStore

    with ResultsStore(d / "results.h5", "r") as s:
        return s.read_events("droplets")


def _droplet_arrays(ck) -> dict:
    """The checkpoint's droplet arrays (both nozzles): slots in use, tallies, scalars."""
    return {k: v for k, v in ck.arrays.items() if k.startswith("droplets")}


def _counts(ck, k: int) -> dict:
    return json.loads(str(ck.arrays[f"droplets{k}_scalars"]))["counts"]


def test_droplets_under_mpi_match_the_single_process_run(sprayed):
    """Every rank flies all droplets among its owned particles; the first event of a
    droplet is the earliest over the ranks.  Against the one-process run after 200 steps
    (measured the same): every particle's liquid and spray tallies (received mass, hits,
    wetted fraction) to the bit, the same droplet events (fate, particle id, wall,
    nozzle, birth time to the bit), the same droplets in flight (slots, birth times,
    the creation RNG and counts to the bit) and the same liquid ledger.  Removal times
    and positions, and the flying droplets' positions and velocities, within 1e-15 s,
    1e-12 m and 1e-9 m/s (measured 1.1e-17 s, 1.3e-16 m, 1.7e-17 m, 2.5e-14 m/s): the
    gas they fly through and the particles differ by the round-off of the ranks' force
    and gas-source sums (positions 2e-17 m apart here)."""
    d = sprayed
    cs, s = _state(d / "serial")
    cp, p = _state(d / "par", step=200)
    assert cp.time == pytest.approx(0.0025, abs=1e-12)
    assert np.array_equal(s["pid"], p["pid"]) and s["pid"].size == 714
    assert np.array_equal(s["mass"], p["mass"])
    assert np.array_equal(s["liquid"], p["liquid"])
    assert np.array_equal(s["spray"], p["spray"])
    assert np.max(np.abs(s["x"] - p["x"])) < 1e-12 and np.max(np.abs(s["v"] - p["v"])) < 1e-9
    es, ep = _events(d / "serial"), _events(d / "par")
    n = es["fate"].size
    assert np.all(ep["t_removed"][n:] > 0.0025)  # the 2-rank run went on
    for k in ("fate", "pid", "wall", "nozzle", "t_born"):
        assert np.array_equal(es[k], ep[k][:n]), k
    assert np.max(np.abs(es["t_removed"] - ep["t_removed"][:n])) < 1e-15
    assert np.max(np.abs(es["x"] - ep["x"][:n])) < 1e-12
    fates = np.bincount(es["fate"], minlength=3)
    assert np.all(fates > 20), fates           # on particles, on walls, left the domain
    # the particles hit lie on both sides of the cut (x): both ranks deposited
    cut = json.loads((d / "par" / "parallel.json").read_text())["cuts"][0]
    hit = s["spray"][:, 1] > 0
    assert np.any(s["x"][hit, 0] < cut - 1e-3) and np.any(s["x"][hit, 0] > cut + 1e-3)
    a, b = _droplet_arrays(cs), _droplet_arrays(cp)
    assert a.keys() == b.keys()
    for k in a:
        va, vb = np.asarray(a[k]), np.asarray(b[k])
        if k.endswith(("_droplet_x", "_droplet_v")):
            tol = 1e-12 if k.endswith("_x") else 1e-9
            assert va.shape == vb.shape and np.max(np.abs(va - vb)) < tol, k
        else:
            assert va.dtype == vb.dtype and np.array_equal(va, vb), k
    ls, lp = _series(d / "serial", "ledger_liquid"), _series(d / "par", "ledger_liquid")
    k = int(np.argmin(np.abs(lp["time"] - 0.0025)))
    for key in ("in_sprayed", "out_on_walls", "out_lost", "stock_airborne"):
        assert ls[key][-1] == lp[key][k] > 0, key
    assert lp["stock_on_particles"][k] == pytest.approx(ls["stock_on_particles"][-1], rel=1e-14)


def test_droplets_on_gas_slabs(sprayed):
    """The gas cells split over the 2 ranks (8 cells along x: slabs of 4 and 4): every rank flies every droplet through the whole
    grid's cell velocities, gathered once per gas step (parallel/slabcoupling.py).  The
    pressure solves stop at other iterates than one process's within the case's 1e-6
    tolerance, so the gas the droplets fly through differs at that level, not at
    round-off.  Measured against one process after 200 steps: the same droplet events
    (fate, particle, nozzle: 84 on particles, 84 on walls, 198 left), removal times
    8.5e-13 s and positions 7.1e-12 m apart, every particle's liquid equal to the bit
    (positions 8.7e-13 m apart), the liquid ledger closing to 3e-18; asserted: the same
    events and liquid, times and positions within 1e-9 (s, m), the ledger 1e-12."""
    d = sprayed
    cs, s = _state(d / "serial")
    cp, p = _state(d / "slabs")
    info = json.loads((d / "slabs" / "parallel.json").read_text())
    assert info["gas"] == "slabs" and info["gas_bounds"][-1] == 8
    assert cp.time == pytest.approx(0.0025, abs=1e-12)
    assert np.array_equal(s["pid"], p["pid"]) and np.array_equal(s["mass"], p["mass"])
    assert np.array_equal(s["liquid"], p["liquid"]) and np.array_equal(s["spray"], p["spray"])
    es, ep = _events(d / "serial"), _events(d / "slabs")
    for k in ("fate", "pid", "wall", "nozzle", "t_born"):
        assert np.array_equal(es[k], ep[k]), k
    assert np.all(np.bincount(ep["fate"], minlength=3) > 20)
    assert np.max(np.abs(es["t_removed"] - ep["t_removed"])) < 1e-9
    assert np.max(np.abs(es["x"] - ep["x"])) < 1e-9
    m_d = 1000.0 * math.pi / 6.0 * 5e-5 ** 3
    hits = int(np.count_nonzero(ep["fate"] == 0))
    assert float(np.sum(p["spray"][:, 1])) == hits
    assert math.fsum(p["spray"][:, 0]) == pytest.approx(hits * m_d, rel=1e-12)
    led = _series(d / "slabs", "ledger_liquid")
    assert np.max(led["relative_residual"]) < 1e-12


def test_droplet_ledger_and_particles_conserved_across_migrations(sprayed):
    """2 ranks to 0.00375 s (300 steps), with the exact count / mass / liquid asserts of ``[parallel]
    check`` at every rebuild (particles migrated and the cut moved): 714 particles with
    their masses; every particle not hit kept its own load to the bit; each droplet on a
    particle is counted on exactly one (the hits over all particles add up to the
    ledger's count); sprayed = on particles + on walls + airborne + lost exactly in
    counts per nozzle; the liquid ledger closes to 1e-12 relative at every output."""
    d = sprayed
    ck, p = _state(d / "par")
    assert ck.time == pytest.approx(float(END), abs=1e-12)
    csv = np.loadtxt(d / "bed.csv", delimiter=",", skiprows=1)
    assert p["pid"].tolist() == list(range(714))
    assert np.array_equal(p["mass"], _state(d / "serial")[1]["mass"])
    hits = p["spray"][:, 1]
    assert np.array_equal(p["liquid"][hits == 0], csv[hits == 0, 7])
    assert np.all(p["liquid"][hits > 0] > csv[hits > 0, 7])
    on_particles = 0
    for k in (0, 1):
        c = _counts(ck, k)
        airborne = int(np.count_nonzero(ck.arrays[f"droplets{k}_droplet_alive"]))
        assert c["sprayed"] == c["on_particles"] + c["on_walls"] + airborne + c["lost"] > 300
        on_particles += c["on_particles"]
    assert hits.sum() == on_particles > 100
    for run in ("serial", "par"):
        led = _series(d / run, "ledger_liquid")
        assert len(led["time"]) >= 2 and np.all(np.abs(led["relative_residual"]) < 1e-12), run
    info = json.loads((d / "par" / "parallel.json").read_text())
    assert info["axis"] == "x" and info["rebalances"] > 0
    assert sum(r["migrated"] for r in info["per_rank"]) > 0
    assert len(_events(d / "par")["fate"]) == sum(
        _counts(ck, k)[f] for k in (0, 1) for f in ("on_particles", "on_walls", "lost"))


def test_droplet_run_resumes_bit_identically_under_mpi(sprayed):
    """The 2-rank run resumed on 2 ranks from its checkpoint at 0.0025 s (the droplets in
    flight, the creation RNG, carry and counts are checkpointed with the spray; the
    gather leaves them alone: every rank holds all droplets) ends in the
    uninterrupted run's state to the bit at 0.00375 s: particles, droplets, ledger, events."""
    d = sprayed
    ca, a = _state(d / "par")
    cb, b = _state(d / "cut")
    assert cb.step == 300
    for k in ("x", "v", "liquid", "spray", "residence"):
        assert np.array_equal(a[k], b[k]), k
    da, db = _droplet_arrays(ca), _droplet_arrays(cb)
    assert da.keys() == db.keys()
    for k in da:
        if k.endswith("_scalars"):  # slots, carry, steps, counts, RNG state (JSON)
            assert json.loads(str(da[k])) == json.loads(str(db[k])), k
        else:
            assert np.array_equal(np.asarray(da[k]), np.asarray(db[k])), k
    la, lb = _series(d / "par", "ledger_liquid"), _series(d / "cut", "ledger_liquid")
    for k in la:
        assert np.array_equal(la[k], lb[k]), k
    ea, eb = _events(d / "par"), _events(d / "cut")
    for k in ea:
        assert np.array_equal(ea[k], eb[k]), k


def test_first_event_over_the_ranks_is_the_one_process_order():
    """:func:`first_droplet_events`: earlier sub-step first, then the smaller path
    parameter, then a particle before a wall before the domain box, then the lower id;
    one winner per droplet, in slot order (a wall event reported by both ranks: once)."""
    from granulab.parallel.spray import first_droplet_events

    def rec(*rows):
        slot, sub, s, fate, ident = (np.array(c) for c in zip(*rows))
        return {"slot": slot.astype(np.int64), "sub": sub.astype(np.int64), "s": s.astype(float),
                "fate": fate.astype(np.int64), "id": ident.astype(np.int64),
                "x": np.arange(3.0 * len(rows)).reshape(-1, 3)}
    r0 = rec((5, 2, 0.5, 0, 9), (7, 1, 0.3, 1, 1), (8, 3, 0.1, 0, 12), (9, 2, 0.9, 2, -1),
             (3, 4, 0.25, 1, 0))
    r1 = rec((5, 2, 0.5, 1, 0), (7, 1, np.nextafter(0.3, 1.0), 0, 2), (8, 3, 0.1, 0, 4),
             (9, 1, 0.99, 0, 30), (3, 4, 0.25, 1, 0))
    win, rank = first_droplet_events([r0, r1])
    assert win["slot"].tolist() == [3, 5, 7, 8, 9]
    assert win["fate"].tolist() == [1, 0, 1, 0, 0] and win["id"].tolist() == [0, 9, 1, 4, 30]
    assert rank.tolist() == [0, 0, 0, 1, 1]
    assert win["x"][1].tolist() == r0["x"][0].tolist()          # the payload rides along
    empty = {k: v[:0] for k, v in r0.items()}
    win, rank = first_droplet_events([empty, empty])
    assert win["slot"].size == 0 and rank.size == 0 and win["x"].shape == (0, 3)


class ThreadComm:
    """Ranks as threads of this process: ``allgather`` through a barrier (what the
    droplet spray's collectives use)."""

    def __init__(self, rank: int, hub: dict):
        self.rank, self.hub = rank, hub

    def Get_rank(self):
        return self.rank

    def Get_size(self):
        return len(self.hub["slots"])

    def allgather(self, x):
        self.hub["slots"][self.rank] = x
        self.hub["barrier"].wait()
        out = list(self.hub["slots"])
        self.hub["barrier"].wait()
        return out


def test_ranks_fly_the_droplets_of_the_one_process_run_to_the_bit():
    """The droplet spray itself on 2 ranks (threads, each with its owned particles first
    and the other's as ghosts after them) against one process with the rows in another
    order, 40 steps in a swirling gas with a floor, a plate and open sides: the same
    events, droplet arrays, ledger, wall tallies and per-particle liquid to the bit.  Two
    particles with the same centre and radius on different ranks (exact entry ties):
    every droplet that reaches them goes to the lower id, on one process too, whatever
    the rows (the lower row had the higher id here)."""
    import threading

    from granulab.parallel.spray import RankSums
    from test_droplets import cpu, mixed_spray, run_mixed

    rng = np.random.default_rng(8)
    n = 30
    pos = np.column_stack([rng.uniform(-0.05, 0.05, n), rng.uniform(-0.05, 0.05, n),
                           rng.uniform(-0.06, -0.01, n)])
    rad = rng.uniform(2e-3, 6e-3, n)
    pos[:2], rad[:2] = [0.0, 0.0, -0.005], 8e-3      # the twins, under the nozzle
    pid = rng.permutation(np.arange(200, 200 + n)).astype(np.int64)
    pid[:2] = np.sort(pid[:2])[::-1]                 # row 0: the higher id
    low = int(pid[1])
    mine = np.where(pos[:, 0] < 0.0, 0, 1)
    mine[:2] = [1, 0]
    steps = 40

    def rows(idx):
        return (pos[idx].copy(), rad[idx].copy(), pid[idx].copy(), np.zeros(len(idx)),
                np.zeros((len(idx), 3)))
    one = mixed_spray()
    state1 = run_mixed(one, steps, state=rows(np.arange(n)))
    hub = {"slots": [None, None], "barrier": threading.Barrier(2, timeout=120)}
    out, errors = [None, None], []

    def rank(r):
        try:
            own, ghost = np.nonzero(mine == r)[0], np.nonzero(mine != r)[0]
            sp = mixed_spray()
            sp.ranks = RankSums(ThreadComm(r, hub), cpu(), lambda k=len(own): k)
            out[r] = (sp, len(own), run_mixed(sp, steps, state=rows(np.r_[own, ghost])))
        except Exception as err:  # noqa: BLE001 - re-raised in the test's thread
            errors.append(err)
            hub["barrier"].abort()
    threads = [threading.Thread(target=rank, args=(r,)) for r in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    ev1 = one.drain_events()
    twins = ev1["pid"][np.isin(ev1["pid"], pid[:2])]
    assert twins.size > 5 and np.all(twins == low)
    assert min(np.count_nonzero(ev1["fate"] == f) for f in (0, 1, 2)) > 0
    liquid = dict(zip(state1[2].tolist(), state1[3].tolist()))
    for sp, k, (_, _, ids, liq, spr) in out:
        assert sp.ledger() == one.ledger() and np.array_equal(sp.wall_hits, one.wall_hits)
        ev = sp.drain_events()
        for key in ev1:
            assert np.array_equal(ev[key], ev1[key]), key
        a, b = sp.state_dict(), one.state_dict()
        for key in a:
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])) if key != "scalars" \
                else a[key] == b[key], key
        assert [liquid[i] for i in ids[:k].tolist()] == liq[:k].tolist()
        assert not np.any(liq[k:]) and not np.any(spr[k:])   # the ghosts: the owner's
