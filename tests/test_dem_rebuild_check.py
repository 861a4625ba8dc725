"""The skin check without a host read every step (issue 16 item 6, GPU readiness):
``DEMSolver.check_every`` > 1 skips the host's check on the steps a bound proves safe
(:meth:`granulab.dem.solver.DEMSolver.needs_rebuild`).  The claim tested: the rebuild
decisions are those of the every-step check at every step, so the runs are bit-identical
and no contact is missed, or the run stops with an error when the bound's premise fails.
"""
from __future__ import annotations

import numpy as np
import pytest

from dem_setup import make_system
from granulab.errors import SimulationDiverged
from granulab.geometry.primitives import Box

DT = 1e-5
R = 0.5e-3
SKIN = 0.2 * R  # dem_setup's default: skin/2 = 5e-5 m, i.e. 5 m/s x dt


def _gas(speed, n=64, seed=3):
    """n beads on a jittered lattice in a box, random directions at ``speed`` [m/s]:
    collisions from the first steps on (gaps of 0.3 R, or 0.01 R below 1 m/s)."""
    rng = np.random.default_rng(seed)
    side = int(round(n ** (1 / 3)))
    a, jitter = (2.3, 0.1) if speed >= 1.0 else (2.01, 0.002)
    g = (np.arange(side) - (side - 1) / 2) * a * R
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)[:n]
    pos += rng.uniform(-jitter, jitter, pos.shape) * R
    vel = rng.normal(size=(n, 3))
    vel *= speed / np.linalg.norm(vel, axis=1, keepdims=True)
    half = (side / 2 + 1) * a * R
    box = Box([-half] * 3, [half] * 3, side="inside")
    return pos, vel, box


def _run(check_every, speed, steps, v_bound_after=None):
    """Per step: the rebuild count and the set of touching pairs (by particle id)."""
    pos, vel, box = _gas(speed)
    _, st, sol = make_system(pos, R, walls=[box], restitution=0.8, friction=0.3,
                             velocities=vel, gravity=(0, 0, -9.81), E=5e6)
    sol.check_every = check_every
    rebuilds, touching, brute = [], [], []
    for s in range(steps):
        sol.step(st, DT)
        if v_bound_after is not None and s == 0:
            st.contacts.v_bound = v_bound_after  # a premise that does not hold
        nl = st.contacts
        owner = np.repeat(np.arange(st.n), np.diff(nl.start))
        on = nl.touching()
        pid = st.pid
        touching.append({tuple(sorted((int(pid[a]), int(pid[b]))))
                         for a, b in zip(owner[on], nl.j[on])})
        # what touches at these positions, from the positions alone (O(N^2))
        d = np.linalg.norm(st.x[:, None] - st.x[None], axis=-1)
        ii, jj = np.nonzero(np.triu(d < st.radius[:, None] + st.radius[None], 1))
        brute.append({tuple(sorted((int(pid[a]), int(pid[b])))) for a, b in zip(ii, jj)})
        rebuilds.append(nl.rebuilds)
    o = np.argsort(st.pid)
    return dict(rebuilds=rebuilds, touching=touching, brute=brute, x=st.x[o].copy(),
                v=st.v[o].copy(), w=st.w[o].copy(), coll=st.coll[o].copy(),
                skipped=st.contacts.checks_skipped, exact=st.contacts.exact_checks)


@pytest.mark.parametrize("speed, steps", [(8.0, 40), (1.0, 80), (0.05, 80)])
def test_skipped_checks_give_the_every_step_result(speed, steps):
    # 8 m/s: 1.6 skin/2 per step, a rebuild every step; 1 m/s: one every few steps;
    # 0.05 m/s: rarely.  Against the every-step check: the same rebuild steps, the same
    # touching pairs at every step (and those are all the overlapping pairs: none missed),
    # the same states to the bit
    ref = _run(1, speed, steps)
    new = _run(8, speed, steps)
    assert new["rebuilds"] == ref["rebuilds"]
    assert new["touching"] == ref["touching"]
    assert new["touching"] == new["brute"]
    assert sum(len(t) for t in ref["touching"]) > 0  # the gas collides
    for k in ("x", "v", "w", "coll"):
        assert np.array_equal(new[k], ref[k]), k
    if speed == 8.0:
        assert ref["rebuilds"][-1] - ref["rebuilds"][0] == steps - 1  # every step
        assert new["skipped"] == 0  # no step can be proven safe
    else:
        assert new["skipped"] > 0 and new["exact"] + new["skipped"] >= steps - 1
    if speed == 0.05:
        assert new["skipped"] >= 0.8 * steps  # up to 7 of 8 host reads saved


def test_a_failed_premise_stops_the_run():
    # a speed bound of 0 m/s after the first check: the next steps are skipped while the
    # beads (8 m/s) leave their skin; the drift kernel flags it and the next exact check
    # stops the run instead of going on with a list that may miss contacts
    with pytest.raises(SimulationDiverged, match="skipped"):
        _run(8, 8.0, 12, v_bound_after=0.0)


def test_the_speed_bound_covers_a_moving_wall():
    # beads at rest in a box translating at 0.5 m/s: their own speed bound (V + A k dt,
    # gravity only) is ~1.6e-3 m/s, the wall can drive them at 0.5 m/s: v_b = 2 x 0.5
    pos, _vel, box = _gas(0.05)
    _, st, sol = make_system(pos, R, walls=[box], gravity=(0, 0, -9.81), E=5e6,
                             wall_motion=[((0.5, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))])
    sol.check_every = 8
    for _ in range(3):
        sol.step(st, DT)
    assert st.contacts.v_bound == pytest.approx(2 * 0.5, rel=1e-12)


def test_check_every_one_reads_every_step():
    ref = _run(1, 1.0, 20)
    assert ref["skipped"] == 0


def gas_case(be):
    """27 beads at 1 m/s for 30 steps on ``be`` with its default check interval (CPU:
    every step; the CUDA targets: up to 8): final state, rebuilds, checks skipped."""
    pos, vel, box = _gas(1.0, n=27)
    _, st, sol = make_system(pos, R, walls=[box], restitution=0.8, friction=0.3,
                             velocities=vel, gravity=(0, 0, -9.81), E=5e6, device=be.name)
    for _ in range(30):
        sol.step(st, DT)
    o = np.argsort(be.to_host(st.pid))
    return {"x": be.to_host(st.x)[o].tolist(), "v": be.to_host(st.v)[o].tolist(),
            "rebuilds": st.contacts.rebuilds, "skipped": st.contacts.checks_skipped,
            "check_every": sol.check_every}


@pytest.mark.cudasim
def test_the_cuda_path_skips_checks_and_agrees_with_the_cpu(on_backends):
    # the simulator runs the CUDA wrappers (model ids baked in, checks skipped on the
    # bound); the CPU checks every step: same rebuilds, states within the parity bar
    # (1e-10 relative: the compilers' floating-point contractions, test_dem_engine)
    cpu, sim = on_backends(gas_case)
    assert (cpu["check_every"], sim["check_every"]) == (1, 8)
    assert cpu["skipped"] == 0 and sim["skipped"] > 0
    assert sim["rebuilds"] == cpu["rebuilds"]
    for k in ("x", "v"):
        a, b = np.array(cpu[k]), np.array(sim[k])
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max(), k
