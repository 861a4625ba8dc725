"""Gas -> particle forces and particle -> gas momentum source (DESIGN.md §3 coupling).

Per particle i with void-fraction pieces (cell c_is, weight w_is, normalised shares
a_is = w_is / sum_s w_is):

    eps_i = sum_s a_is eps_c,   u_i = sum_s a_is u_c,   (grad p)_i = sum_s a_is (grad p)_c
    Re_i = eps_i rho_g |u_i - v_i| d_i / mu_g                       (001 eq (7))
    beta_i = drag closure (eps_i, Re_i, d_i, mu_g, d_i/<d>)          [kg/s]
    F_drag,i = beta_i (u_i - v_i),   F_p,i = -V_i (grad p)_i         (001 eq (9); 003 eq (5))

and per cell (open volume phi_c V_c) the implicit coefficient and explicit source of the
gas momentum equation (cfd/momentum.py: ... + (s - beta u)/rho):

    beta_c = sum_i a_ic beta_i / (phi_c V_c),   s_c = sum_i a_ic beta_i v_i / (phi_c V_c)
                                                                      (001 eq (4))

Interpolation and distribution use the *same* shares, so with the cell velocities u_c

    sum_c phi_c V_c (s_c - beta_c u_c) = -sum_i beta_i (u_i - v_i)

holds to round-off: the gas loses exactly the momentum the particles gain
(:func:`momentum_balance`).
"""
from __future__ import annotations

import math

from ..backend import kernel
from .drag.registry import drag_coefficient


@kernel
def gas_to_particle_body(i, cell, weight, eps_cell, u_cell, gradp_cell, v, radius,
                         drag_id, rho_g, mu_g, d_mean, pressure_force, update_beta,
                         beta_p, u_gas, f_ext, eps_p):
    """Interpolate the gas to particle i; its drag coefficient and pressure force.

    cell, weight (N, S): void-fraction pieces; eps_cell (ncell,); u_cell, gradp_cell
    (ncell, 3) [m/s], [Pa/m]; v (N, 3) [m/s]; radius (N,) [m]; rho_g [kg/m^3], mu_g
    [Pa s], d_mean <d> [m]; pressure_force 0/1; update_beta 0: keep beta_p (only u_gas,
    f_ext, eps_p are refreshed).  Outputs beta_p (N,) [kg/s], u_gas (N, 3) [m/s], f_ext
    (N, 3) [N] = -V_p grad p, eps_p (N,) [-].
    """
    wsum = 0.0
    e = 0.0
    ux = 0.0
    uy = 0.0
    uz = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for s in range(cell.shape[1]):
        c = cell[i, s]
        a = weight[i, s]
        wsum += a
        e += a * eps_cell[c]
        ux += a * u_cell[c, 0]
        uy += a * u_cell[c, 1]
        uz += a * u_cell[c, 2]
        gx += a * gradp_cell[c, 0]
        gy += a * gradp_cell[c, 1]
        gz += a * gradp_cell[c, 2]
    inv = 1.0 / wsum
    e *= inv
    ux *= inv
    uy *= inv
    uz *= inv
    d = 2.0 * radius[i]
    if update_beta != 0:
        wx = ux - v[i, 0]
        wy = uy - v[i, 1]
        wz = uz - v[i, 2]
        slip = math.sqrt(wx * wx + wy * wy + wz * wz)
        re_p = e * rho_g * slip * d / mu_g
        beta_p[i] = drag_coefficient(drag_id, e, re_p, d, mu_g, d / d_mean)
    u_gas[i, 0] = ux
    u_gas[i, 1] = uy
    u_gas[i, 2] = uz
    vp = math.pi * d * d * d / 6.0
    if pressure_force != 0:
        f_ext[i, 0] = -vp * gx * inv
        f_ext[i, 1] = -vp * gy * inv
        f_ext[i, 2] = -vp * gz * inv
    else:
        f_ext[i, 0] = 0.0
        f_ext[i, 1] = 0.0
        f_ext[i, 2] = 0.0
    eps_p[i] = e


def particle_drag(beta_p, u_gas, v):
    """(N, 3) drag force beta_p (u_gas - v) on each particle [N]."""
    return beta_p[:, None] * (u_gas - v)


def momentum_balance(xp, beta_p, u_gas, v, beta_cell, source_cell, u_cell, open_volume):
    """(total drag on the particles (3,), total momentum source on the gas (3,)) [N]:
    the gas source is sum_c phi_c V_c (s_c - beta_c u_c); the two sum to round-off."""
    on_particles = xp.sum(particle_drag(beta_p, u_gas, v), axis=0)
    on_gas = xp.sum(open_volume[:, None] * (source_cell - beta_cell[:, None] * u_cell), axis=0)
    return on_particles, on_gas
