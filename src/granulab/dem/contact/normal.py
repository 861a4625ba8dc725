"""Normal contact laws (pure scalar functions, SI units).

Sign convention for every law here: ``delta_n`` [m] is the overlap (> 0 in contact),
``v_n`` [m/s] is the overlap rate d(delta_n)/dt (> 0 while approaching), and the
returned force ``F_n`` [N] is the magnitude along the normal that pushes the partners
apart (> 0 repulsive; it can be slightly negative at the end of a damped contact, as in
the papers: no tensile cut-off, so the calibration in :mod:`.calibration` is exact for
the law as integrated).
"""
from __future__ import annotations

import math

from ...backend import physics


@physics
def hertz_stiffness(delta_n, R_star, E_star):
    """Hertz stiffness k_n = 4/3 E* sqrt(R*) [N/m^1.5] (001 eq (11)).

    F_el = k_n delta_n^(3/2).  ``delta_n`` is unused; kept so every stiffness takes
    the same arguments.
    """
    return 4.0 / 3.0 * E_star * math.sqrt(R_star)


@physics
def hertz_contact_radius(delta_n, R_star):
    """Hertz contact radius a = sqrt(R* delta_n) [m] (0 when not in contact).

    Every Hertz-Mindlin term is a multiple of a: k_n delta_n^(1/2) = 4/3 E* a,
    k_t = 8 G* a (001 eqs (11)-(12)), so one square root serves the whole contact.
    """
    return math.sqrt(R_star * max(delta_n, 0.0))


@physics
def hertz_normal_force(delta_n, a, v_n, E_star, m_star, alpha_n):
    """Hertz spring with restitution-based viscous damping (001 eqs (11), (13)).

    F_n = k_n delta_n^(3/2) + eta_n v_n,  eta_n = 2 alpha sqrt(m* k_n) delta_n^(1/4),
    k_n = 4/3 E* sqrt(R*); written with the contact radius a = sqrt(R* delta_n)
    (:func:`hertz_contact_radius`): k_n delta_n^(3/2) = S delta_n and
    eta_n = 2 alpha sqrt(m* S) with S = 4/3 E* a [N/m].  ``alpha_n`` is the damping
    factor alpha(e) calibrated by :func:`granulab.dem.contact.calibration.hertz_alpha`
    so that the achieved restitution equals the input exactly (independent of impact
    speed).
    """
    if delta_n <= 0.0:
        return 0.0
    S = 4.0 / 3.0 * E_star * a
    return S * delta_n + 2.0 * alpha_n * math.sqrt(m_star * S) * v_n


@physics
def hertz_tangent_stiffness(a, E_star):
    """dF_el/d(delta_n) = 2 E* sqrt(R* delta_n) = 2 E* a [N/m] (Hertz contact stiffness;
    a the contact radius, :func:`hertz_contact_radius`)."""
    return 2.0 * E_star * a


@physics
def linear_normal_force(delta_n, v_n, k_n, eta_n):
    """Linear spring-dashpot F_n = k_n delta_n + eta_n v_n (003 eq (18))."""
    if delta_n <= 0.0:
        return 0.0
    return k_n * delta_n + eta_n * v_n


@physics
def wet_restitution(e1, e2, e3, phi_i, phi_j):
    """Restitution of a contact between partners with wetted surface fractions phi_i,
    phi_j [-] (000 "collision types for different moisture contents"):

        e = e1 (1 - phi)^2 + e2 2 phi (1 - phi) + e3 phi^2

    for phi_i = phi_j = phi: the contact point is dry-dry with probability (1 - phi)^2,
    dry-wet 2 phi (1 - phi), wet-wet phi^2.  For two different fractions the same
    probabilities are (1 - phi_i)(1 - phi_j), phi_i (1 - phi_j) + phi_j (1 - phi_i),
    phi_i phi_j (which reduce to 000's formula when they are equal); a wall has phi_j 0
    (dry) or 1 (a wetted wall)."""
    dd = (1.0 - phi_i) * (1.0 - phi_j)
    dw = phi_i * (1.0 - phi_j) + phi_j * (1.0 - phi_i)
    ww = phi_i * phi_j
    return e1 * dd + e2 * dw + e3 * ww


@physics
def linear_damping_coefficient(e, m_star, k):
    """eta = -2 ln(e) sqrt(m* k) / sqrt(pi^2 + ln(e)^2) [kg/s] (003 eqs (19), (26)).

    Exact for the linear spring-dashpot: the rebound speed ratio is e for any speed.
    For the tangential spring (003 eq (26)) pass m* = (2/7) m_AB.
    """
    if e >= 1.0:
        return 0.0
    ln_e = math.log(max(e, 1e-300))
    return -2.0 * ln_e * math.sqrt(m_star * k) / math.sqrt(math.pi * math.pi + ln_e * ln_e)


def linear_contact_duration(e: float, m_star: float, k_n: float) -> float:
    """t_c = sqrt(m* (pi^2 + ln(e)^2) / k_n) [s] (003 eq (29), see note).

    Note: 003 eq (29) prints the exponent as -1/2; the duration pi/omega_d of the
    damped oscillator with eta from eq (19) is the expression above (exponent +1/2).
    """
    ln_e = math.log(e) if e < 1.0 else 0.0
    return math.sqrt(m_star * (math.pi ** 2 + ln_e ** 2) / k_n)


def hertz_contact_duration(m_star: float, R_star: float, E_star: float, v: float) -> float:
    """Elastic Hertz contact duration t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) [s]."""
    return 2.87 * (m_star ** 2 / (R_star * E_star ** 2 * v)) ** 0.2


def linear_tangential_stiffness(k_n: float, e_n: float, e_t: float) -> float:
    """k_t = k_n (2/7) (pi^2 + ln^2 e_t)/(pi^2 + ln^2 e_n) (003 eq (31))."""
    ln_n = math.log(e_n) if e_n < 1.0 else 0.0
    ln_t = math.log(e_t) if e_t < 1.0 else 0.0
    return k_n * 2.0 / 7.0 * (math.pi ** 2 + ln_t ** 2) / (math.pi ** 2 + ln_n ** 2)
