"""Collision counters of the contact kernels against a brute-force count (issue 6).

A gas of particles in a box (no gravity) for 3000 steps; the positions recorded after
every step are searched pair by pair for onsets of overlap
(:func:`granulab.analysis.collisions_brute_force`).  The kernels count an onset when
the owner of a pair first finds it overlapping in a force evaluation, which happens at
the positions after each step's drift -- the recorded positions -- so the counts agree
exactly, per particle.  The impact speed is the normal approach speed at that
evaluation (half-kicked velocity); without gravity the contact force of that single
step is the only difference from the recorded full-step velocity, hence 2 %.
"""
from __future__ import annotations

import numpy as np
import pytest

from dem_setup import make_system
from granulab.analysis import collisions_brute_force
from granulab.analysis.probes import impact_speed_edges
from granulab.dem.forces import COLL_BINS, CT_COUNT, CT_HIST, CT_SPEED, impact_speed_bin
from granulab.geometry.primitives import Box


def test_kernel_collision_counts_equal_the_brute_force_count():
    rng = np.random.default_rng(11)
    n, r = 40, 1e-3
    g = np.stack(np.meshgrid(*(np.linspace(-0.004, 0.004, 4),) * 3), -1).reshape(-1, 3)[:n]
    x0 = g + rng.uniform(-3e-4, 3e-4, g.shape)
    v0 = rng.normal(0.0, 0.5, (n, 3))
    model, st, solver = make_system(x0, r, walls=[Box([-0.012] * 3, [0.012] * 3)],
                                    restitution=0.8, velocities=v0, domain=0.02)
    be, dt = solver.be, 2e-6
    solver.initialize(st, dt)
    xs, vs = [], []
    for _ in range(3000):
        o = np.argsort(be.to_host(st.pid))
        xs.append(be.to_host(st.x)[o])
        vs.append(be.to_host(st.v)[o])
        solver.step(st, dt)
    o = np.argsort(be.to_host(st.pid))
    xs.append(be.to_host(st.x)[o])
    vs.append(be.to_host(st.v)[o])
    ref = collisions_brute_force(np.arange(len(xs)) * dt, np.asarray(xs), np.full(n, r),
                                 velocities=np.asarray(vs))
    coll = be.to_host(st.coll)[o]
    assert ref["total"] > 30  # enough collisions to mean something
    np.testing.assert_array_equal(coll[:, CT_COUNT], ref["per_particle"])
    # every collision lands in one impact-speed bin
    np.testing.assert_array_equal(coll[:, CT_HIST:CT_HIST + COLL_BINS].sum(axis=1), coll[:, CT_COUNT])
    mean_kernel = coll[:, CT_SPEED].sum() / coll[:, CT_COUNT].sum()
    assert mean_kernel == pytest.approx(np.mean(ref["v_n"]), rel=0.02)


def test_impact_speed_bins_are_log_spaced():
    edges = impact_speed_edges()
    assert edges[0] == pytest.approx(1e-3) and edges[-1] == pytest.approx(10.0)
    for k in range(COLL_BINS):
        mid = np.sqrt(edges[k] * edges[k + 1])
        assert impact_speed_bin(mid) == k
    assert impact_speed_bin(0.0) == 0 and impact_speed_bin(1e3) == COLL_BINS - 1


def test_contact_probe_gives_hertz_forces_by_partner_type_and_partner_counts():
    # A rests on a plane wall with overlap d_w and touches B with overlap d_p, all at
    # rest (no damping, no tangential force): |F_n| = 4/3 E* sqrt(R*) delta^1.5 (Hertz;
    # R* = r/2 for the pair, r for the wall).  Partners: A has 2 (B, wall), B has 1.
    from dem_setup import e_star
    from granulab.analysis.probes import ContactProbe
    from granulab.geometry.primitives import Plane

    r, d_w, d_p = 1e-3, 2e-6, 3e-6
    xa = [0.0, 0.0, r - d_w]
    xb = [0.0, 0.0, xa[2] + 2 * r - d_p]
    model, st, solver = make_system([xa, xb], r, walls=[Plane([0, 0, 0], [0, 0, 1])], domain=0.01)
    solver.initialize(st, 1e-7)
    probe = ContactProbe(list(model.walls.names), [False], every=1, dt=1e-7)
    probe.sample(st, solver.be)
    probe.sample(st, solver.be)
    s = probe.summary()
    E = e_star()
    pp, pw = s["partner_types"]["particle-particle"], s["partner_types"]["particle-wall"]
    assert pp["mean_contacts"] == 1.0 and pw["mean_contacts"] == 1.0
    assert pp["mean_normal_force"] == pytest.approx(4 / 3 * E * np.sqrt(r / 2) * d_p ** 1.5, rel=1e-6)
    # float32 wall tallies: 1e-6
    assert pw["mean_normal_force"] == pytest.approx(4 / 3 * E * np.sqrt(r) * d_w ** 1.5, rel=1e-6)
    assert pp["mean_tangential_force"] == 0.0
    assert s["mean_partners"] == pytest.approx(1.5)
    assert s["partners_distribution"][1] == pytest.approx(0.5) and s["partners_distribution"][2] == pytest.approx(0.5)


def test_compartment_probe_matches_particles_by_id_in_any_row_order():
    # Two samples of 6 particles in two slab compartments: between them particles move,
    # collide, one leaves and one enters, and the rows are re-sorted.  The probe must
    # match the rows by id: the transfers, collisions and impact bins equal those of the
    # same samples given in id order (counts: equal to the bit), the sums of speeds to
    # round-off.
    from types import SimpleNamespace

    from granulab.analysis.probes import CompartmentProbe
    from granulab.backend import get_backend
    from granulab.geometry.regions import BoxRegion

    be = get_backend("cpu")
    comps = [("bottom", BoxRegion([-1, -1, 0.0], [1, 1, 0.5])), ("top", BoxRegion([-1, -1, 0.5], [1, 1, 1.0]))]
    rng = np.random.default_rng(3)

    def state(pid, z, counts):
        n = len(pid)
        coll = np.zeros((n, 17))
        coll[:, CT_COUNT] = counts
        coll[:, CT_HIST + 3] = counts
        x = np.zeros((n, 3))
        x[:, 2] = z
        return SimpleNamespace(pid=np.asarray(pid, np.int64), x=x, v=rng.normal(size=(n, 3)),
                               w=rng.normal(size=(n, 3)), coll=coll)

    s1 = state([0, 1, 2, 3, 4, 5], [0.1, 0.2, 0.7, 0.8, 0.3, 0.9], [0, 1, 2, 3, 4, 5])
    # particle 4 left, 6 entered; 0: bottom -> top, 3: top -> bottom; 1 and 5 collided twice
    pid2 = np.array([5, 0, 6, 3, 1, 2])
    z2 = {0: 0.6, 1: 0.2, 2: 0.7, 3: 0.4, 5: 0.95, 6: 0.1}
    c2 = {0: 0, 1: 3, 2: 2, 3: 3, 5: 7, 6: 0}
    s2 = state(pid2, [z2[p] for p in pid2], [c2[p] for p in pid2])
    by_id = np.argsort(pid2)
    s2_sorted = SimpleNamespace(pid=s2.pid[by_id], x=s2.x[by_id], v=s2.v[by_id], w=s2.w[by_id],
                                coll=s2.coll[by_id])
    a, b = (CompartmentProbe(comps, every=1, dt=1e-3) for _ in range(2))
    for probe, second in ((a, s2), (b, s2_sorted)):
        probe.sample(s1, be)
        probe.sample(second, be)
    np.testing.assert_array_equal(a.transfers, b.transfers)
    assert a.transfers[0, 1] == 1 and a.transfers[1, 0] == 1 and a.transfers.sum() == 2
    np.testing.assert_array_equal(a.collisions, b.collisions)
    assert a.collisions.sum() == pytest.approx(0.5 * (2 + 2))  # 1 and 5 twice each, halved
    np.testing.assert_array_equal(a.impact_hist, b.impact_hist)
    np.testing.assert_allclose(a.speed_sum, b.speed_sum, rtol=1e-14)
    # a third sample in s2's rows: probe a (last rows s2's) matches them directly, probe b
    # (last rows s2's in id order) by id; particle 2 top -> bottom, 6 collided once
    z3 = {**z2, 2: 0.3}
    c3 = {**c2, 6: 1}
    s3 = state(pid2, [z3[p] for p in pid2], [c3[p] for p in pid2])
    a.sample(s3, be)
    b.sample(s3, be)
    np.testing.assert_array_equal(a.transfers, b.transfers)
    assert a.transfers[1, 0] == 2 and a.transfers.sum() == 3
    np.testing.assert_array_equal(a.collisions, b.collisions)
    assert a.collisions.sum() == pytest.approx(2.5)
    np.testing.assert_array_equal(a.impact_hist, b.impact_hist)
