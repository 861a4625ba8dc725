"""Velocity Verlet for translation and rotation of spheres (DESIGN.md §3 DEM).

    v(t+dt/2) = v(t) + dt/2 F(t)/m,   x(t+dt) = x(t) + dt v(t+dt/2),
    F(t+dt) from x(t+dt),              v(t+dt) = v(t+dt/2) + dt/2 F(t+dt)/m,

and the same for omega with torque / I (spheres: I = 2/5 m r^2).  Particles with
``fixed[i] != 0`` do not move.
"""
from __future__ import annotations

from ..backend import kernel


@kernel
def kick_drift_body(i, x, v, w, force, torque, mass, inertia, fixed, dt, x_ref, disp2):
    """First half kick of v and omega, drift of x by a full step, and the squared
    displacement since the last neighbour rebuild (``disp2``, for the skin check)."""
    if fixed[i] == 0:
        h = 0.5 * dt / mass[i]
        hr = 0.5 * dt / inertia[i]
        for a in range(3):
            v[i, a] += h * force[i, a]
            w[i, a] += hr * torque[i, a]
            x[i, a] += dt * v[i, a]
    dx = x[i, 0] - x_ref[i, 0]
    dy = x[i, 1] - x_ref[i, 1]
    dz = x[i, 2] - x_ref[i, 2]
    disp2[i] = dx * dx + dy * dy + dz * dz


@kernel
def kick_body(i, v, w, force, torque, mass, inertia, fixed, dt):
    """Second half kick of v and omega with the new forces."""
    if fixed[i] == 0:
        h = 0.5 * dt / mass[i]
        hr = 0.5 * dt / inertia[i]
        for a in range(3):
            v[i, a] += h * force[i, a]
            w[i, a] += hr * torque[i, a]
