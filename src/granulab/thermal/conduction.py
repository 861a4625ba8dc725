"""Conduction through the contact area: particle-particle and particle-wall (002 eq (11)).

002 eq (11) (STAR-CCM+ after Batchelor & O'Brien): q_ab = 4 r_c k (T_a - T_b) [W], r_c
the contact radius.  For two bodies of conductivities k_a, k_b touching on a circular
spot of radius r_c, each body's constriction resistance is 1 / (4 r_c k) (a half-space
heated through a disc, Carslaw & Jaeger), so in series

    H_ab = 4 r_c k_eff,   k_eff = k_a k_b / (k_a + k_b),

which is 002 eq (11) with k = k_eff (for equal materials H = 2 r_c k_s).  The contact
radius is Hertz's: r_c = sqrt(R* delta) from the overlap delta of a pair (R* = R_a R_b /
(R_a + R_b)), and r_c = (3 F_n R_p / (4 E*))^(1/3) from the normal force F_n of a wall
contact (a wall is a partner of infinite radius; E* from the two materials).

Pairs come from the DEM contact list (:class:`granulab.dem.neighbors.NeighborList`, half
list in CSR form: each pair once, by its owner): :func:`pair_heat_body` writes each
touching pair's heat rate to the owner, :func:`gather_heat_body` sums the owner's pairs
and subtracts the incoming ones, so the pair terms cancel exactly in the sum.
"""
from __future__ import annotations

import math

from ..backend import kernel, physics

TOUCH_CONTACT, TOUCH_NEW = 1, 2  # dem.neighbors TOUCH_* (in contact)


@physics
def contact_conductance(r_c, k_eff):
    """H = 4 r_c k_eff [W/K] (002 eq (11))."""
    return 4.0 * r_c * k_eff


@physics
def hertz_contact_radius(R_a, R_b, delta):
    """Hertz contact radius r_c = sqrt(R* delta) [m] of two spheres overlapping by delta."""
    if delta <= 0.0:
        return 0.0
    return math.sqrt(R_a * R_b / (R_a + R_b) * delta)


@physics
def hertz_radius_of_force(F_n, R, e_star):
    """Hertz contact radius r_c = (3 F_n R / (4 E*))^(1/3) [m] of a sphere pressed with F_n
    [N] on a plane (E* [Pa] the contact modulus)."""
    if F_n <= 0.0:
        return 0.0
    return (0.75 * F_n * R / e_star) ** (1.0 / 3.0)


@kernel
def pair_heat_body(i, start, nbr_j, touch, x, radius, temperature, k_eff, q_pair):
    """Heat rate q_pair[k] [W] into owner i from partner nbr_j[k] of each slot k of i."""
    for k in range(start[i], start[i + 1]):
        q_pair[k] = 0.0
        t = touch[k]
        if t == TOUCH_CONTACT or t == TOUCH_NEW:
            j = nbr_j[k]
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            delta = radius[i] + radius[j] - math.sqrt(dx * dx + dy * dy + dz * dz)
            r_c = hertz_contact_radius(radius[i], radius[j], delta)
            q_pair[k] = contact_conductance(r_c, k_eff) * (temperature[j] - temperature[i])


@kernel
def gather_heat_body(i, start, in_start, in_k, q_pair, wall_tally, material, radius,
                     temperature, e_star_wall, k_eff_wall, t_wall, walls_on, q_cond, q_wall):
    """q_cond[i] [W]: owned pairs + incoming pairs (with the opposite sign) + walls;
    q_wall[i] [W] the part from the walls (wall_tally[:, w, 2]: normal force [N];
    e_star_wall (n_mat, n_w) [Pa])."""
    q = 0.0
    for k in range(start[i], start[i + 1]):
        q += q_pair[k]
    for s in range(in_start[i], in_start[i + 1]):
        q -= q_pair[in_k[s]]
    qw = 0.0
    if walls_on != 0:
        m = material[i]
        for w in range(wall_tally.shape[1]):
            r_c = hertz_radius_of_force(wall_tally[i, w, 2], radius[i], e_star_wall[m, w])
            qw += contact_conductance(r_c, k_eff_wall) * (t_wall - temperature[i])
    q_cond[i] = q + qw
    q_wall[i] = qw
