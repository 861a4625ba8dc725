"""Time-step limits from the contact stiffness (DESIGN.md §3: >= ~20 steps per contact).

* Rayleigh time T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (Rayleigh-wave transit);
* Hertz contact duration t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5) at the largest expected
  impact speed v (it shortens as v grows);
* linear spring-dashpot duration t_c = sqrt(m* (pi^2 + ln^2 e)/k_n) (003 eq (29)).

A step is accepted when dt <= min(RAYLEIGH_FRACTION T_R, t_c / STEPS_PER_CONTACT) for
every material pair actually present; otherwise :class:`TimeStepTooLarge` states the
numbers and the largest allowed dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import TimeStepTooLarge
from .contact.normal import hertz_contact_duration, linear_contact_duration
from .contact.registry import N_HERTZ
from .materials import P_E_N, P_E_STAR, P_KN_LIN, Material

STEPS_PER_CONTACT = 20
RAYLEIGH_FRACTION = 0.3


def rayleigh_time(radius: float, density: float, youngs_modulus: float, poisson: float) -> float:
    """T_R [s] for a sphere of radius [m], density [kg/m^3], E [Pa], nu [-]."""
    G = youngs_modulus / (2.0 * (1.0 + poisson))
    return math.pi * radius * math.sqrt(density / G) / (0.1631 * poisson + 0.8766)


@dataclass
class TimeStepLimit:
    dt_max: float
    rayleigh: float
    contact_duration: float
    limiting: str  # human-readable description of the limiting pair


def time_step_limit(normal_id: int, pp, materials: list[Material], particle_mats: list[int],
                    r_min: dict[int, float], v_impact: float, wall_mats: list[int]) -> TimeStepLimit:
    """Largest stable dt over all particle materials and their partners.

    r_min: smallest radius per particle material [m]; v_impact: largest expected impact
    speed [m/s]; partners are the particle materials and the wall materials.
    """
    best = None
    for mi in particle_mats:
        mat = materials[mi]
        R = r_min[mi]
        m = mat.density * 4.0 / 3.0 * math.pi * R ** 3
        t_r = rayleigh_time(R, mat.density, mat.youngs_modulus, mat.poisson_ratio)
        partners = [(mj, False) for mj in particle_mats] + [(mw, True) for mw in wall_mats]
        for mj, is_wall in partners:
            if is_wall:
                R_star, m_star = R, m
            else:
                Rj = r_min[mj]
                mj_mass = materials[mj].density * 4.0 / 3.0 * math.pi * Rj ** 3
                R_star, m_star = R * Rj / (R + Rj), m * mj_mass / (m + mj_mass)
            if normal_id == N_HERTZ:
                t_c = hertz_contact_duration(m_star, R_star, pp[mi, mj, P_E_STAR], v_impact)
            else:
                t_c = linear_contact_duration(pp[mi, mj, P_E_N], m_star, pp[mi, mj, P_KN_LIN])
            dt_max = min(RAYLEIGH_FRACTION * t_r, t_c / STEPS_PER_CONTACT)
            if best is None or dt_max < best.dt_max:
                what = (f"{mat.name}-{'wall ' if is_wall else ''}{materials[mj].name} "
                        f"(r = {R:.3g} m)")
                best = TimeStepLimit(dt_max, t_r, t_c, what)
    return best


def check_time_step(dt: float, limit: TimeStepLimit, key: str = "run.dt", file: str | None = None):
    """Raise :class:`TimeStepTooLarge` with the numbers if ``dt`` exceeds the limit."""
    if dt > limit.dt_max * (1 + 1e-12):
        raise TimeStepTooLarge(
            f"time step {dt:.3e} s is too large for the contact stiffness: contact "
            f"{limit.limiting} lasts {limit.contact_duration:.3e} s (needs >= "
            f"{STEPS_PER_CONTACT} steps per contact) and its Rayleigh time is "
            f"{limit.rayleigh:.3e} s (dt <= {RAYLEIGH_FRACTION} T_R); largest allowed "
            f"dt = {limit.dt_max:.3e} s", key=key, file=file)
