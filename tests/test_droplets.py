"""Spray droplets as discrete elements (004 §2.2.1, §2.3.1, Fig 12): physics functions
against closed forms, then the driver: terminal velocity, deposition, conservation,
creation rate, restart, no tunnelling, CPU vs CUDA simulator.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from granulab.backend import get_backend
from granulab.dem.walls import Wall, WallSet
from granulab.geometry.primitives import Disk, Plane
from granulab.spray.droplet_physics import (
    NO_HIT,
    drag_relaxation_step,
    droplet_drag_beta,
    droplet_mass,
    segment_box_exit,
    segment_sphere_entry,
    trilinear_cell_centred,
    wall_segment_entry,
)
from granulab.spray.liquid import wetted_fraction_after
from granulab.spray.droplets import (
    FATE_LOST,
    FATE_PARTICLE,
    FATE_WALL,
    DropletSpray,
    sample_nozzle_droplets,
)

RHO_G = 1.2        # kg/m^3
MU_G = 1.8e-5      # Pa s
G = 9.81           # m/s^2
D_D = 1.0e-4       # m
RHO_D = 1000.0     # kg/m^3
M_D = RHO_D * math.pi * D_D ** 3 / 6.0
ROUND = 1e-12      # same arithmetic in another order: round-off only


def cpu():
    return get_backend("cpu")


def make_spray(**kw):
    args = dict(nozzle_position=[0.0, 0.0, 0.05], nozzle_direction=[0.0, 0.0, -1.0],
                half_angle=0.1, speed=5.0, rate=0.0, d_d=D_D, rho_d=RHO_D, r0=1e-3,
                domain_lo=[-0.1, -0.1, -0.1], domain_hi=[0.1, 0.1, 0.1],
                gas_density=RHO_G, gas_viscosity=MU_G, gravity=(0.0, 0.0, -G), seed=1)
    args.update(kw)
    be = args.pop("backend", cpu())
    return DropletSpray(be, **args)


def particles(pos, radii):
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    n = len(pos)
    return (pos, np.broadcast_to(np.asarray(radii, dtype=float), (n,)).copy(),
            np.arange(100, 100 + n, dtype=np.int64), np.zeros(n), np.zeros((n, 3)))


def uniform_gas(u, n=4, lo=-0.1, h=0.05):
    cells = np.empty((n, n, n, 3))
    cells[...] = u
    return cells, np.full(3, lo), np.full(3, h)


# --- physics functions ---------------------------------------------------------------

def test_segment_sphere_entry_closed_form():
    # segment along x from -2 to 2 past a unit sphere offset by b in y: entry at
    # x = -sqrt(1 - b^2), i.e. s = (2 - sqrt(1 - b^2)) / 4
    for b in (0.0, 0.3, 0.99):
        s = segment_sphere_entry(-2.0, b, 0.0, 2.0, b, 0.0, 0.0, 0.0, 0.0, 1.0)
        assert s == pytest.approx((2.0 - math.sqrt(1.0 - b * b)) / 4.0, rel=ROUND)
    assert segment_sphere_entry(-2.0, 1.01, 0.0, 2.0, 1.01, 0.0, 0.0, 0.0, 0.0, 1.0) == NO_HIT
    assert segment_sphere_entry(-3.0, 0.0, 0.0, -1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == NO_HIT  # short
    assert segment_sphere_entry(2.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == NO_HIT  # away
    assert segment_sphere_entry(0.5, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == 0.0  # inside


def test_segment_box_exit_closed_form():
    lo, hi = np.zeros(3), np.ones(3)
    assert segment_box_exit(0.5, 0.5, 0.5, 0.7, 0.2, 0.9, lo, hi) == NO_HIT
    # leaves through x = 1 at s = (1 - 0.5) / (1.5 - 0.5) = 0.5 (z = 1 would be at 0.8)
    assert segment_box_exit(0.5, 0.5, 0.5, 1.5, 0.5, 1.125, lo, hi) == pytest.approx(0.5, rel=ROUND)
    assert segment_box_exit(0.5, 0.5, 0.2, 0.5, 0.5, -0.2, lo, hi) == pytest.approx(0.5, rel=ROUND)


def test_drag_relaxation_step_is_the_exact_solution():
    # dv/dt = (v_inf - v)/tau: v = v_inf + (v0 - v_inf) e^{-t/tau}, and one step of 2h
    # equals two steps of h (exact flow, frozen coefficients)
    v0, vi, tau, h = 3.0, -0.5, 0.02, 0.013
    v1, x1 = drag_relaxation_step(v0, vi, tau, h)
    assert v1 == pytest.approx(vi + (v0 - vi) * math.exp(-h / tau), rel=ROUND)
    assert x1 == pytest.approx(vi * h + (v0 - vi) * tau * (1.0 - math.exp(-h / tau)), rel=ROUND)
    va, xa = drag_relaxation_step(v0, vi, tau, 2 * h)
    vb, xb = drag_relaxation_step(v1, vi, tau, h)
    assert va == pytest.approx(vb, rel=ROUND) and xa == pytest.approx(x1 + xb, rel=ROUND)
    # stiff: h/tau = 1e4 lands on v_inf (no overshoot)
    assert drag_relaxation_step(v0, vi, 1e-6, 1e-2)[0] == vi


def test_droplet_drag_beta_stokes_and_schiller_naumann():
    assert droplet_drag_beta(RHO_G, MU_G, D_D, 0.0) == pytest.approx(3 * math.pi * MU_G * D_D, rel=ROUND)
    slip = 2.0
    Re = RHO_G * slip * D_D / MU_G
    cd = 24.0 / Re * (1.0 + 0.15 * Re ** 0.687)
    force = 0.5 * cd * RHO_G * math.pi * D_D ** 2 / 4.0 * slip ** 2  # F = 1/2 C_D rho A w^2
    assert droplet_drag_beta(RHO_G, MU_G, D_D, slip) * slip == pytest.approx(force, rel=ROUND)
    assert droplet_mass(D_D, RHO_D) == pytest.approx(M_D, rel=ROUND)


def test_trilinear_cell_centred_is_exact_for_a_linear_field():
    n = (3, 4, 5)
    lo, h = np.array([0.1, -0.2, 0.0]), np.array([0.02, 0.03, 0.01])
    c = [lo[a] + (np.arange(n[a]) + 0.5) * h[a] for a in range(3)]
    X, Y, Z = np.meshgrid(*c, indexing="ij")
    u = np.stack([1.0 + 2 * X - Y, 3 * Z, X + Y + Z], axis=-1)
    p = (lo[0] + 1.3 * h[0], lo[1] + 2.9 * h[1], lo[2] + 0.7 * h[2])  # between centres
    expect = (1.0 + 2 * p[0] - p[1], 3 * p[2], p[0] + p[1] + p[2])
    assert trilinear_cell_centred(u, lo, h, *p) == pytest.approx(expect, rel=ROUND)
    # beyond the first centre the value is held
    assert trilinear_cell_centred(u, lo, h, lo[0] - 1.0, c[1][2], c[2][3]) == pytest.approx(
        tuple(u[0, 2, 3]), rel=ROUND)


def test_wall_segment_entry_plane_and_thin_disk():
    walls = WallSet([Wall("floor", Plane([0, 0, 0], [0, 0, 1]), 0),
                     Wall("plate", Disk([0, 0, 0.5], [0, 0, 1], 0.2), 0)])
    r = 0.01  # (float coordinates throughout: one compiled signature, not two)
    # plane: first touch where z = r on z = 0.3 -> -0.1: s = (0.3 - 0.01)/0.4
    s = wall_segment_entry(walls.type[0], walls.params, 0, 0.0, 0.0, 0.3, 0.0, 0.0, -0.1, r)
    assert s == pytest.approx(0.29 / 0.4, abs=1e-11)  # bisection to 2^-40 of the segment
    # thin disk crossed within one segment (both ends 0.2 m away from it): touch at
    # z = 0.5 + r on z = 0.7 -> 0.3, s = (0.7 - 0.51)/0.4; outside the disk: no hit
    s = wall_segment_entry(walls.type[1], walls.params, 1, 0.05, 0.0, 0.7, 0.05, 0.0, 0.3, r)
    assert s == pytest.approx(0.19 / 0.4, abs=1e-11)
    assert wall_segment_entry(walls.type[1], walls.params, 1, 0.3, 0.0, 0.7, 0.3, 0.0, 0.3, r) == NO_HIT


def test_wetted_fraction_composes():
    # phi' = 1 - (1 - phi) exp(-a / (4 pi r^2)); two footprints a1, a2 == one of a1 + a2
    r, a1, a2 = 1e-3, 2e-7, 5e-7
    A = 4 * math.pi * r * r
    assert wetted_fraction_after(0.0, a1, r) == pytest.approx(1 - math.exp(-a1 / A), rel=ROUND)
    assert wetted_fraction_after(wetted_fraction_after(0.1, a1, r), a2, r) == pytest.approx(
        wetted_fraction_after(0.1, a1 + a2, r), rel=ROUND)


def test_nozzle_sampling_sphere_and_cone():
    rng = np.random.default_rng(5)
    n, alpha, r0 = 20000, 0.3, 2e-3
    axis = np.array([0.0, 0.6, -0.8])
    pos, vel = sample_nozzle_droplets(rng, n, [1.0, 2.0, 3.0], axis, alpha, 7.0, r0)
    dist = np.linalg.norm(pos - [1.0, 2.0, 3.0], axis=1)
    speed = np.linalg.norm(vel, axis=1)
    cos_t = vel @ axis / speed
    assert dist.max() <= r0 and np.allclose(speed, 7.0, rtol=ROUND)
    assert cos_t.min() >= math.cos(alpha) - ROUND
    # uniform in the ball: E[(d/r0)^3] = 1/2, std 1/sqrt(12 n); uniform in solid angle:
    # cos(theta) uniform on [cos a, 1], mean (1 + cos a)/2, std (1 - cos a)/sqrt(12 n);
    # 5 sigma
    assert np.mean((dist / r0) ** 3) == pytest.approx(0.5, abs=5 / math.sqrt(12 * n))
    assert np.mean(cos_t) == pytest.approx((1 + math.cos(alpha)) / 2,
                                           abs=5 * (1 - math.cos(alpha)) / math.sqrt(12 * n))


# --- driver --------------------------------------------------------------------------

def test_terminal_velocity_schiller_naumann():
    # closed form: m g (1 - rho_g/rho_d) = pi/8 mu d (C_D Re) v_t with Re = rho_g v_t d / mu
    # and C_D Re = 24 (1 + 0.15 Re^0.687)
    def balance(v):
        Re = RHO_G * v * D_D / MU_G
        return math.pi / 8 * MU_G * D_D * 24 * (1 + 0.15 * Re ** 0.687) * v - M_D * G * (1 - RHO_G / RHO_D)

    v_t = brentq(balance, 1e-6, 10.0, xtol=1e-14)
    sp = make_spray(domain_lo=[-1, -1, -2], domain_hi=[1, 1, 1])
    sp.add_droplets([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], 0.0)
    x, r, pid, liq, spr = particles(np.zeros((0, 3)), 1e-3)
    dt = 0.01  # tau ~ rho_d d^2/(18 mu) = 0.03 s: 0.6 s = 20 tau, e^-20 of the start left
    for k in range(60):
        sp.step(k * dt, dt, x, r, pid, liq, spr)
    v = sp.airborne()["v"][0]
    assert -v[2] == pytest.approx(v_t, rel=0.01)  # spec: within 1 %
    assert -v[2] == pytest.approx(v_t, rel=1e-6)  # in fact converged: exact flow, e^-20
    assert abs(v[0]) + abs(v[1]) == 0.0


def test_droplets_aimed_at_a_particle_all_deposit_on_it():
    rng = np.random.default_rng(2)
    n = 25
    R = 5e-3
    x, r, pid, liq, spr = particles([[0.0, 0.0, 0.0]], R)
    # start 3 cm above, aimed at points of the particle's silhouette (radius 0.9 R)
    ang = rng.uniform(0, 2 * math.pi, n)
    rad = 0.9 * R * np.sqrt(rng.uniform(0, 1, n))
    start = np.stack([rng.uniform(-1e-3, 1e-3, n), rng.uniform(-1e-3, 1e-3, n), np.full(n, 0.03)], 1)
    aim = np.stack([rad * np.cos(ang), rad * np.sin(ang), np.zeros(n)], 1)
    vel = 8.0 * (aim - start) / np.linalg.norm(aim - start, axis=1)[:, None]
    # the gas carries them along their aim (no drag deflection): u = v per droplet is not
    # a field, so use a fast downward gas and near-vertical aims (deflection < 0.1 R)
    sp = make_spray()
    sp.add_droplets(start, vel, 0.0)
    gas = uniform_gas([0.0, 0.0, -8.0])
    sp.step(0.0, 0.02, x, r, pid, liq, spr, *gas)
    led = sp.ledger()
    assert led["n_on_particles"] == n and led["n_airborne"] == 0
    assert liq[0] == n * M_D  # all hits in one step: one product k m_d, exact
    assert spr[0, 0] == n * M_D and spr[0, 1] == n
    a = math.pi * D_D ** 2 / 4  # footprint: the droplet's cross-section
    assert spr[0, 2] == pytest.approx(1 - math.exp(-n * a / (4 * math.pi * R * R)), rel=ROUND)
    ev = sp.drain_events()
    assert np.all(ev["fate"] == FATE_PARTICLE) and np.all(ev["pid"] == 100)
    # removed on the contact sphere r_p + r_d (segment-sphere root: round-off)
    assert np.linalg.norm(ev["x"], axis=1) == pytest.approx(R + D_D / 2, rel=1e-9)
    # and a cone from the nozzle over many steps: every droplet ends on the particle
    sp = make_spray(rate=2000.0, half_angle=0.05, speed=8.0, nozzle_position=[0, 0, 0.03])
    x, r, pid, liq, spr = particles([[0.0, 0.0, 0.0]], R)
    for k in range(20):
        sp.step(k * 1e-3, 1e-3, x, r, pid, liq, spr, *gas)
    led = sp.ledger()
    assert led["n_sprayed"] == 40 and led["n_on_walls"] == 0 and led["n_lost"] == 0
    assert led["n_on_particles"] + led["n_airborne"] == 40 and led["n_on_particles"] >= 30
    assert liq[0] == pytest.approx(led["n_on_particles"] * M_D, rel=ROUND)
    assert spr[0, 1] == led["n_on_particles"]


def run_mixed(sp, steps, dt=1e-3, state=None, k0=0):
    """Particles, a floor, a thin plate and open sides, in a swirling gas."""
    rng = np.random.default_rng(11)
    if state is None:
        pos = np.column_stack([rng.uniform(-0.04, 0.04, 12), rng.uniform(-0.04, 0.04, 12),
                               rng.uniform(-0.06, 0.0, 12)])
        state = particles(pos, rng.uniform(2e-3, 6e-3, 12))
    n = 5
    c = -0.1 + (np.arange(n) + 0.5) * 0.04
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    u = np.stack([-30 * Y + 100 * X, 30 * X + 100 * Y, -1.5 + 0 * Z], axis=-1)  # swirl, outflow, downdraft
    gas = (u, np.full(3, -0.1), np.full(3, 0.04))
    for k in range(steps):
        sp.step((k0 + k) * dt, dt, *state, *gas)  # the same t as an unbroken run
    return state


def mixed_spray(**kw):
    walls = WallSet([Wall("floor", Plane([0, 0, -0.08], [0, 0, 1]), 0),
                     Wall("plate", Disk([0.05, 0.0, -0.02], [0, 0, 1], 0.03), 0)])
    args = dict(rate=20000.0, half_angle=0.6, speed=10.0, nozzle_position=[0.0, 0.0, 0.05],
                walls=walls, seed=4)
    args.update(kw)
    return make_spray(**args)


def test_liquid_mass_is_conserved_with_particles_walls_and_open_sides():
    sp = mixed_spray()
    x, r, pid, liq, spr = run_mixed(sp, 40)
    led = sp.ledger()
    c = [led[k] for k in ("n_on_particles", "n_on_walls", "n_airborne", "n_lost")]
    assert led["n_sprayed"] == 800 and sum(c) == 800  # counts: exact
    assert min(c) > 0  # every fate occurs in this run
    # masses: sprayed = on particles + on walls + airborne + lost to round-off
    assert abs(led["residual"]) <= 4 * np.finfo(float).eps * led["sprayed"]
    assert liq.sum() == pytest.approx(led["on_particles"], rel=ROUND)
    assert spr[:, 0].sum() == pytest.approx(led["on_particles"], rel=ROUND)
    assert spr[:, 1].sum() == led["n_on_particles"]
    films = sp.wall_films()
    assert sum(f["count"] for f in films.values()) == led["n_on_walls"]
    assert sum(f["mass"] for f in films.values()) == pytest.approx(led["on_walls"], rel=ROUND)
    assert len(sp.airborne()["x"]) == led["n_airborne"]
    ev = sp.drain_events()
    assert len(ev["fate"]) == 800 - led["n_airborne"]
    assert np.count_nonzero(ev["fate"] == FATE_LOST) == led["n_lost"]
    # where they were removed: on the contact sphere, r_d above the floor / plate, on the box
    p = ev["fate"] == FATE_PARTICLE
    idx = ev["pid"][p] - 100
    assert np.linalg.norm(ev["x"][p] - x[idx], axis=1) == pytest.approx(r[idx] + D_D / 2, rel=1e-9)
    w = ev["fate"] == FATE_WALL
    gap = np.where(ev["wall"][w] == 0, ev["x"][w, 2] + 0.08, np.abs(ev["x"][w, 2] + 0.02))
    assert gap == pytest.approx(D_D / 2, abs=1e-9)  # bisection to 2^-40 of a sub-step
    lost = ev["x"][ev["fate"] == FATE_LOST]
    assert np.all(np.isclose(np.abs(lost), 0.1, rtol=0, atol=1e-12).any(axis=1))
    assert np.all(ev["t_removed"] >= ev["t_born"])
    assert led["overspray_ratio"] == pytest.approx(1 - led["n_on_particles"] / 800, rel=ROUND)


def test_creation_rate_carries_the_fraction():
    # N_d dt = 1.2345 per step: after 100 steps floor(123.45) = 123 droplets, carry 0.45
    sp = make_spray(rate=1234.5)
    x, r, pid, liq, spr = particles(np.zeros((0, 3)), 1e-3)
    for k in range(100):
        sp.step(k * 1e-3, 1e-3, x, r, pid, liq, spr)
    assert sp.ledger()["n_sprayed"] == 123
    assert sp.carry == pytest.approx(0.45, abs=1e-9)  # 100 additions of 1.2345: round-off
    # continuous emission: the k-th droplet is born at k / N_d
    tb = np.sort(sp.airborne()["t_born"])
    assert tb == pytest.approx(np.arange(1, 124) / 1234.5, rel=1e-9, abs=1e-15)
    # fewer than one per step: N_d dt = 0.37, 50 steps -> floor(18.5) = 18
    sp = make_spray(rate=370.0)
    for k in range(50):
        sp.step(k * 1e-3, 1e-3, x, r, pid, liq, spr)
    assert sp.ledger()["n_sprayed"] == 18


def test_restart_is_bit_identical():
    a = mixed_spray(compact_every=3, capacity=16)  # compactions and capacity growth
    sa = run_mixed(a, 20)
    b = mixed_spray(compact_every=3, capacity=16)
    sb = run_mixed(b, 10)
    saved = b.state_dict()
    saved_particles = [np.copy(q) for q in sb]
    c = mixed_spray(compact_every=3, capacity=16, seed=999)  # RNG state comes from the dict
    c.load_state_dict(saved)
    ev_b = b.drain_events()  # events before the save also live on in c
    sc = run_mixed(c, 10, state=saved_particles, k0=10)
    for q_a, q_c in zip(sa, sc):
        assert np.array_equal(q_a, q_c)
    assert a.ledger() == c.ledger() and a.carry == c.carry
    for k in ("x", "v", "t_born"):
        assert np.array_equal(a.airborne()[k], c.airborne()[k]), k
    ev_a, ev_c = a.drain_events(), c.drain_events()
    for k in ev_a:
        assert np.array_equal(ev_a[k], ev_c[k]), k
    assert len(ev_b["fate"]) > 0 and a.ledger()["n_on_particles"] > 0


def test_fast_droplet_does_not_tunnel_through_a_particle_or_a_plate():
    R = 1e-3
    # one step of 1 ms at 60 m/s: the path (~4 cm) is 20 contact diameters long, and the
    # particle grid of one small particle in this box has 5 cm cells, so it is one sub-step
    sp = make_spray()
    x, r, pid, liq, spr = particles([[0.0, 0.0, 0.0]], R)
    sp.add_droplets([[2e-4, 0.0, 0.02]], [[0.0, 0.0, -60.0]], 0.0)
    sp.step(0.0, 1e-3, x, r, pid, liq, spr)
    ev = sp.drain_events()
    assert list(ev["fate"]) == [FATE_PARTICLE] and liq[0] == M_D
    assert np.linalg.norm(ev["x"][0]) == pytest.approx(R + D_D / 2, rel=1e-9)
    # the same droplet without the particle ends far beyond it
    free = make_spray()
    free.add_droplets([[2e-4, 0.0, 0.02]], [[0.0, 0.0, -60.0]], 0.0)
    free.step(0.0, 1e-3, *particles(np.zeros((0, 3)), R))
    assert free.airborne()["x"][0, 2] < -0.01
    # a thin plate between start and end of that one sub-step catches it r_d above it
    plate = WallSet([Wall("plate", Disk([0, 0, 0.0], [0, 0, 1], 0.01), 0)])
    sp = make_spray(walls=plate)
    sp.add_droplets([[2e-4, 0.0, 0.02]], [[0.0, 0.0, -60.0]], 0.0)
    sp.step(0.0, 1e-3, *particles(np.zeros((0, 3)), R))
    ev = sp.drain_events()
    assert list(ev["fate"]) == [FATE_WALL] and ev["x"][0, 2] == pytest.approx(D_D / 2, abs=1e-9)


def _droplets_case(be):
    from granulab.dem.walls import Wall, WallSet
    from granulab.geometry.primitives import Disk, Plane
    from granulab.spray.droplets import DropletSpray
    walls = WallSet([Wall("floor", Plane([0, 0, -0.08], [0, 0, 1]), 0),
                     Wall("plate", Disk([0.0, 0.0, 0.015], [0, 0, 1], 0.03), 0)])
    sp = DropletSpray(be, [0, 0, 0.05], [0, 0, -1], 0.6, 10.0, 10000.0, 1e-4, 1000.0, 1e-3,
                      [-0.1] * 3, [0.1] * 3, walls, gas_density=1.2, gas_viscosity=1.8e-5,
                      gravity=(0, 0, -9.81), seed=4, compact_every=2)
    rng = np.random.default_rng(11)
    pos = np.column_stack([rng.uniform(-0.01, 0.01, 8), rng.uniform(-0.01, 0.01, 8), rng.uniform(0.02, 0.04, 8)])
    x = be.asarray(pos)
    r = be.asarray(rng.uniform(3e-3, 6e-3, 8))
    pid = be.asarray(np.arange(8))
    liq = be.zeros(8)
    spr = be.zeros((8, 3))
    c = -0.1 + (np.arange(4) + 0.5) * 0.05
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    u = be.asarray(np.stack([-30 * Y, 30 * X, -4.0 + 0 * Z], axis=-1))
    for k in range(6):
        sp.step(k * 1e-3, 1e-3, x, r, pid, liq, spr, u, np.full(3, -0.1), np.full(3, 0.05))
    ev = sp.drain_events()
    air = sp.airborne()
    out = {"liq": be.to_host(liq).tolist(), "spr": be.to_host(spr).tolist(),
           "ax": air["x"].tolist(), "av": air["v"].tolist(), "fate": ev["fate"].tolist(),
           "t": ev["t_removed"].tolist(), "ex": ev["x"].tolist(), "ledger": sp.ledger()}
    return out


@pytest.mark.cudasim
def test_droplets_cpu_and_cuda_simulator_agree(on_backends):
    res = dict(zip(("0", "1"), on_backends(_droplets_case, timeout=300)))
    a, b = res["0"], res["1"]
    assert a["fate"] == b["fate"] and a["ledger"] == b["ledger"]  # same events, same order
    for k in ("liq", "spr", "ax", "av", "t", "ex"):
        # compiled vs interpreted floating point (pow, exp): round-off only
        np.testing.assert_allclose(np.asarray(b[k]), np.asarray(a[k]), rtol=1e-11, atol=1e-15), k
    assert a["ledger"]["n_on_particles"] > 0 and a["ledger"]["n_on_walls"] > 0
