"""Tier 1-2: single contacts through the full DEM engine against closed forms.

References: restitution by construction (001 eq (13) with alpha(e) calibrated, 003 eq
(19) exact for the linear law); Hertz duration t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5)
(Johnson, Contact Mechanics, 1985, eq 11.24); linear duration pi/omega_d (003 eq (29)
corrected); oblique gross-sliding impact from the impulse equations (Maw, Barber &
Fawcett 1976): v_t' = v_t - mu (1+e) v_n, w' = 5 mu (1+e) v_n / (2R).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from dem_setup import e_star, make_system, sphere_mass

from granulab.dem.contact.normal import hertz_contact_duration, linear_contact_duration
from granulab.geometry.primitives import Plane

R = 1e-3
FLOOR = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def _impact(kind, model, e, v0, steps_per_contact=200, stiffness=2e3):
    """Return (achieved restitution, measured contact duration)."""
    m = sphere_mass(R)
    if kind == "wall":
        m_star, R_star = m, R
    else:
        m_star, R_star = m / 2, R / 2
    if model == "hertz":
        t_c = hertz_contact_duration(m_star, R_star, e_star(), v0)
    else:
        t_c = linear_contact_duration(e, m_star, stiffness)
    dt = t_c / steps_per_contact
    gap = 3 * v0 * dt
    if kind == "wall":
        pos, vel, walls = [[0, 0, R + gap]], [[0, 0, -v0]], [FLOOR]
    else:
        pos = [[-R - gap / 2, 0, 0], [R + gap / 2, 0, 0]]
        vel, walls = [[v0 / 2, 0, 0], [-v0 / 2, 0, 0]], []
    _, st, sol = make_system(pos, R, walls=walls, restitution=e, normal=model,
                             tangential="none", velocities=vel,
                             stiffness=stiffness if model == "linear" else None)
    touching = 0
    for _ in range(int(3 * steps_per_contact + 10)):
        sol.step(st, dt)
        if kind == "wall":
            touching += int(np.any(st.slot_wall[0] == 0))
        else:
            touching += int(bool((st.contacts.touch > 0).any())) if st.contacts.touch.size else 0
    if kind == "wall":
        e_got = st.v[0, 2] / v0
    else:
        e_got = (st.v[1, 0] - st.v[0, 0]) / v0
    return e_got, touching * dt, t_c


@pytest.mark.parametrize("model", ["hertz", "linear"])
@pytest.mark.parametrize("kind", ["wall", "pair"])
@pytest.mark.parametrize("e", [0.3, 0.6, 0.9, 0.99])
def test_restitution_is_the_input(model, kind, e):
    # Tolerance 1% (issue requirement); alpha(e) is calibrated for exactly the integrated
    # law.  Hertz: the force is continuous at first touch, the Verlet error is O(dt^2):
    # 1e-4 at 200 steps per contact.  Linear: the dashpot force jumps from 0 to eta v at
    # first touch and back at separation, an O(dt/t_c) error (0.5-1% at 200 steps for
    # e = 0.3), so it gets 1000 steps per contact.
    steps = 200 if model == "hertz" else 1000
    for v0 in (0.1, 1.0, 5.0):
        e_got, _, _ = _impact(kind, model, e, v0, steps_per_contact=steps)
        assert e_got == pytest.approx(e, rel=0.01), (model, kind, e, v0, e_got)


@pytest.mark.parametrize("v0", [0.1, 1.0, 5.0])
def test_hertz_elastic_contact_duration(v0):
    # Elastic Hertz: t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5) (the prefactor 2.868 is exact to
    # 0.1%); duration counted in steps with dt = t_c/200, so +-1 step = 0.5%: 2% holds.
    for kind in ("wall", "pair"):
        _, t_meas, t_c = _impact(kind, "hertz", 1.0, v0)
        assert t_meas == pytest.approx(t_c, rel=0.02), (kind, v0)


@pytest.mark.parametrize("e", [0.5, 1.0])
def test_linear_contact_duration(e):
    # Linear spring-dashpot: t_c = sqrt(m* (pi^2 + ln^2 e) / k) exactly (unclipped law).
    _, t_meas, t_c = _impact("wall", "linear", e, 1.0)
    assert t_meas == pytest.approx(t_c, rel=0.01)


@pytest.mark.parametrize("model", ["hertz", "linear"])
def test_oblique_impact_gross_sliding(model):
    mu, e, vn, vt = 0.2, 0.9, 1.0, 5.0  # vt/vn = 5 > (7/2) mu (1+e) = 1.33: slides throughout
    m = sphere_mass(R)
    if model == "hertz":
        t_c = hertz_contact_duration(m, R, e_star(), vn)
    else:
        t_c = linear_contact_duration(e, m, 2e3)
    dt = t_c / 300
    _, st, sol = make_system([[0, 0, R + 2 * vn * dt]], R, walls=[FLOOR], restitution=e,
                             friction=mu, normal=model, tangential=model if model == "linear" else "mindlin",
                             velocities=[[vt, 0, -vn]], stiffness=2e3 if model == "linear" else None)
    for _ in range(900):
        sol.step(st, dt)
    assert st.v[0, 2] == pytest.approx(e * vn, rel=0.01)
    assert st.v[0, 0] == pytest.approx(vt - mu * (1 + e) * vn, rel=0.02)
    # rolling direction for motion along +x on a floor below: omega_y > 0
    assert st.w[0, 1] == pytest.approx(5 * mu * (1 + e) * vn / (2 * R), rel=0.02)


def _resting_height(E_star_val, m, g=9.81):
    """Static Hertz overlap under weight: m g = 4/3 E* sqrt(R) delta^(3/2)."""
    delta = (m * g / (4.0 / 3.0 * E_star_val * math.sqrt(R))) ** (2.0 / 3.0)
    return R - delta


def _fit_acceleration(ts, vs):
    return np.polyfit(ts, vs, 1)[0]


def test_constant_torque_rolling_friction_deceleration():
    # Rolling sphere with resistance torque mu_r R F_n: a = -(5/7) mu_r g (derivation in
    # granulab.dem.contact.rolling).  2% tolerance: the static overlap oscillation is damped
    # (e = 0.5) before the fit window starts.
    mu_r, g, v0 = 0.02, 9.81, 0.3
    m = sphere_mass(R)
    z0 = _resting_height(e_star(), m)
    dt = 2e-6
    _, st, sol = make_system([[0, 0, z0]], R, walls=[FLOOR], restitution=0.5, friction=0.5,
                             rolling_friction=mu_r, rolling="constant_torque",
                             gravity=(0, 0, -g), velocities=[[v0, 0, 0]], omegas=[[0, v0 / R, 0]])
    ts, vs = [], []
    for k in range(6000):
        sol.step(st, dt)
        if k > 1000 and k % 50 == 0:
            ts.append(st.time)
            vs.append(st.v[0, 0])
    a = _fit_acceleration(np.array(ts), np.array(vs))
    assert a == pytest.approx(-5.0 / 7.0 * mu_r * g, rel=0.02)


@pytest.mark.parametrize("theta_deg, mu", [(20.0, 0.5), (30.0, 0.1)])
def test_sphere_on_incline_rolls_or_slides(theta_deg, mu):
    # Rolls without slip at (5/7) g sin(theta) if mu >= (2/7) tan(theta) (20 deg: need
    # 0.104 <= 0.5), else slides at g (sin - mu cos) (30 deg: need 0.165 > 0.1).
    th, g = math.radians(theta_deg), 9.81
    m = sphere_mass(R)
    # gravity tilted instead of the plane: identical mechanics
    grav = (g * math.sin(th), 0.0, -g * math.cos(th))
    delta = (m * g * math.cos(th) / (4.0 / 3.0 * e_star() * math.sqrt(R))) ** (2.0 / 3.0)
    dt = 2e-6
    _, st, sol = make_system([[0, 0, R - delta]], R, walls=[FLOOR], restitution=0.5,
                             friction=mu, gravity=grav)
    ts, vs = [], []
    for k in range(5000):
        sol.step(st, dt)
        if k > 1000 and k % 25 == 0:
            ts.append(st.time)
            vs.append(st.v[0, 0])
    a = _fit_acceleration(np.array(ts), np.array(vs))
    if mu >= 2.0 / 7.0 * math.tan(th):
        expected = 5.0 / 7.0 * g * math.sin(th)
    else:
        expected = g * (math.sin(th) - mu * math.cos(th))
    assert a == pytest.approx(expected, rel=0.02)


# ---------------------------------------------------------------------------------------
# STL walls: face, edge and vertex contacts rebound as from the equivalent analytic wall
def _rebound(walls, pos, vel, meshes=None):
    m = sphere_mass(R)
    t_c = hertz_contact_duration(m, R, e_star(), 1.0)
    dt = t_c / 100
    model, st, sol = make_system([pos], R, walls=walls, restitution=0.7, friction=0.3,
                                 velocities=[vel])
    if meshes is not None:
        from granulab.dem.mesh_walls import MeshSet
        from granulab.dem.state import ParticleState

        model.meshes = MeshSet([(0, meshes, False)], margin=R, cell_hint=2.5 * R)
        sol2 = type(sol)(model, sol.be)
        st2 = model.state(sol.be, 1)
        st2.set_particles(np.array([pos]), np.array([R]), 2500.0, velocities=np.array([vel]))
        st, sol = st2, sol2
        assert isinstance(st, ParticleState)
    for _ in range(400):
        sol.step(st, dt)
    return np.array(st.v[0]), np.array(st.w[0]), float(st.wall_tally[0, 0, 0])


@pytest.mark.parametrize("where", ["face", "edge", "vertex"])
def test_stl_cube_face_edge_vertex_match_analytic(where, tmp_path):
    from granulab.dem.build import MeshWallPrimitive
    from granulab.geometry.mesh import TriangleMesh, box_mesh
    from granulab.geometry.primitives import Cylinder, Disk
    from granulab.io.stl import write_stl

    L = 0.01  # cube [0, L]^3, particle outside, aimed obliquely at a face / edge / vertex
    cube = box_mesh([0, 0, 0], [L, L, L])
    path = write_stl(tmp_path / "cube.stl", cube.vertices)  # binary STL round trip
    mesh = TriangleMesh.from_stl(path)
    gap = 0.05 * R
    if where == "face":   # hit the top face off the diagonal of its two triangles
        p0, v0 = [0.3 * L, 0.6 * L, L + R + gap], [0.4, 0.0, -1.0]
        analytic = [Plane([0, 0, L], [0, 0, 1])]
    elif where == "edge":  # the top-front edge y = 0, z = L, along x
        s = (R + gap) / math.sqrt(2)
        p0, v0 = [0.5 * L, -s, L + s], [0.3, 1.0, -1.0]
        analytic = [Cylinder([0, 0, L], [1, 0, 0], 1e-12, -1.0, 1.0, side="outside")]
    else:                 # the vertex (L, L, L)
        s = (R + gap) / math.sqrt(3)
        p0, v0 = [L + s, L + s, L + s], [-1.0, -1.0, -0.8]
        analytic = [Disk([L, L, L], [1, 1, 1], 1e-12)]
    v_mesh, w_mesh, hits = _rebound([MeshWallPrimitive()], p0, v0, meshes=mesh)
    v_ana, w_ana, _ = _rebound(analytic, p0, v0)
    assert hits == 1.0  # exactly one contact: no double counting at shared edges/vertices
    assert np.linalg.norm(v_mesh - np.array(v0)) > 0.5  # it did bounce
    np.testing.assert_allclose(v_mesh, v_ana, rtol=0, atol=1e-6 * np.linalg.norm(v0))
    np.testing.assert_allclose(w_mesh, w_ana, rtol=0, atol=1e-6 * np.linalg.norm(v0) / R)


def test_particle_on_rotating_disk_reaches_surface_speed():
    # A particle resting at radius r0 on a disk turning at Omega is dragged by friction
    # until its contact point moves with the disk: centre speed Omega r0 (it sticks since
    # mu g = 2.9 m/s^2 >> Omega^2 r0 = 0.4 m/s^2).  The rolling-resistance-free sphere
    # on a rotating plate also spins; we check the centre's tangential speed to 2%.
    from granulab.geometry.primitives import Disk

    Om, r0, g = 2.0 * math.pi * 100 / 60 / 10, 0.01, 9.81  # 10 rpm
    m = sphere_mass(R)
    delta = (m * g / (4.0 / 3.0 * e_star() * math.sqrt(R))) ** (2.0 / 3.0)
    disk = Disk([0, 0, 0], [0, 0, 1], 0.05)
    _, st, sol = make_system([[r0, 0, R - delta]], R, walls=[disk], restitution=0.5,
                             friction=0.3, rolling_friction=0.01, rolling="constant_torque",
                             gravity=(0, 0, -g),
                             wall_motion=[((0, 0, 0), (0, 0, Om), (0, 0, 0))])
    dt = 5e-6
    for _ in range(40000):
        sol.step(st, dt)
    x, v = np.array(st.x[0]), np.array(st.v[0])
    r = math.hypot(x[0], x[1])
    v_t = (x[0] * v[1] - x[1] * v[0]) / r
    assert v_t == pytest.approx(Om * r, rel=0.02)


@pytest.mark.parametrize("rolling", ["constant_torque", "epsd"])
@pytest.mark.parametrize("theta_deg", [4.0, 8.0])
def test_rolling_resistance_on_incline(rolling, theta_deg):
    # Sphere on an incline, no slip (mu = 0.8), rolling resistance mu_r = 0.1: the torque
    # needed to hold it is m g sin(theta) R <= mu_r R m g cos(theta), so it stays at rest
    # for tan(theta) < mu_r (4 deg: 0.070) and otherwise rolls at
    # a = (5/7) g (sin(theta) - mu_r cos(theta)) (8 deg: torque fully mobilised).
    # 3% for the static case is on a tiny creep speed (checked absolutely), 2% on a.
    mu_r, th, g = 0.1, math.radians(theta_deg), 9.81
    m = sphere_mass(R)
    delta = (m * g * math.cos(th) / (4.0 / 3.0 * e_star() * math.sqrt(R))) ** (2.0 / 3.0)
    _, st, sol = make_system([[0, 0, R - delta]], R, walls=[FLOOR], restitution=0.5, friction=0.8,
                             rolling_friction=mu_r, rolling=rolling,
                             gravity=(g * math.sin(th), 0.0, -g * math.cos(th)))
    dt = 2e-6
    ts, vs = [], []
    for k in range(6000):
        sol.step(st, dt)
        if k > 2000 and k % 25 == 0:
            ts.append(st.time)
            vs.append(st.v[0, 0])
    if math.tan(th) < mu_r:
        assert abs(st.v[0, 0]) < 2e-4  # at rest (elastic creep of the springs only)
    else:
        a = _fit_acceleration(np.array(ts), np.array(vs))
        assert a == pytest.approx(5.0 / 7.0 * g * (math.sin(th) - mu_r * math.cos(th)), rel=0.02)
