"""Velocity Verlet for translation and rotation of spheres (DESIGN.md §3 DEM).

    v(t+dt/2) = v(t) + dt/2 F(t)/m,   x(t+dt) = x(t) + dt v(t+dt/2),
    F(t+dt) from x(t+dt),              v(t+dt) = v(t+dt/2) + dt/2 F(t+dt)/m,

and the same for omega with torque / I (spheres: I = 2/5 m r^2).  Particles with
``fixed[i] != 0`` do not move.

With a gas (``coupled`` = 1) the drag ``beta_p (u_g - v)`` is taken implicitly in each
half kick (:func:`drag_half_kick`): a particle whose relaxation time m/beta_p is far
shorter than dt (fine powder in a dense bed) relaxes to the gas velocity instead of
overshooting, so the DEM time step is set by the contacts alone.
"""
from __future__ import annotations

from ..backend import kernel, physics


@physics
def drag_half_kick(v_a, f_a, beta, u_a, h):
    """One velocity component after a half kick with implicit drag [m/s]:
    (1 + h beta) v' = v + h (F + beta u_g), h = dt / (2 m) [s/kg], F the other forces [N],
    beta [kg/s], u_g the gas velocity [m/s].  beta = 0 gives v + h F exactly."""
    return (v_a + h * (f_a + beta * u_a)) / (1.0 + h * beta)


@physics(inline=True)  # takes the arrays: a real call per particle unless IR-inlined
def half_kick(i, v, w, force, torque, h, hr, coupled, drag_beta, u_gas):
    """Half kick of particle i: v += h F (with implicit drag when ``coupled``),
    omega += hr T; h = dt/(2m) [s/kg], hr = dt/(2I) [s/(kg m^2)]."""
    for a in range(3):
        if coupled != 0:
            v[i, a] = drag_half_kick(v[i, a], force[i, a], drag_beta[i], u_gas[i, a], h)
        else:
            v[i, a] += h * force[i, a]
        w[i, a] += hr * torque[i, a]


@kernel(light=True)
def kick_drift_body(i, x, v, w, force, torque, mass, inertia, fixed, dt, x_ref, disp2,
                    coupled, drag_beta, u_gas, lim2, watch, stale):
    """First half kick of v and omega, drift of x by a full step, and the squared
    displacement since the last neighbour rebuild (``disp2``, for the skin check).

    ``watch`` != 0: the host skips this step's skin check on a bound
    (:meth:`.solver.DEMSolver.needs_rebuild`); a particle whose disp2 exceeds ``lim2``
    [m^2] (the check's (skin/2)^2) sets ``stale[0] = 1`` (1,) int32, the exact criterion
    the host check would have applied.  Every writer stores the same value, so the race is
    benign on CPU and GPU alike."""
    if fixed[i] == 0:
        half_kick(i, v, w, force, torque, 0.5 * dt / mass[i], 0.5 * dt / inertia[i], coupled,
                  drag_beta, u_gas)
        for a in range(3):
            x[i, a] += dt * v[i, a]
    dx = x[i, 0] - x_ref[i, 0]
    dy = x[i, 1] - x_ref[i, 1]
    dz = x[i, 2] - x_ref[i, 2]
    d2 = dx * dx + dy * dy + dz * dz
    disp2[i] = d2
    if watch != 0 and d2 > lim2:
        stale[0] = 1


@kernel(light=True)
def kick_body(i, v, w, force, torque, mass, inertia, fixed, dt, coupled, drag_beta, u_gas):
    """Second half kick of v and omega with the new forces."""
    if fixed[i] == 0:
        half_kick(i, v, w, force, torque, 0.5 * dt / mass[i], 0.5 * dt / inertia[i], coupled,
                  drag_beta, u_gas)
