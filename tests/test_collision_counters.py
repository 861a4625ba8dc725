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
