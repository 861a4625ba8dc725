"""Materials and the per-pair interaction table used by the contact kernels.

Effective moduli (Hertz-Mindlin): 1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j,
1/G* = 2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j.  Walls are materials too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .contact.calibration import hertz_alpha
from .contact.registry import PAIR_PARAMS, S_MIN_DEFAULT  # noqa: F401  (S_MIN_DEFAULT re-exported)

# columns of the pair table pp[mi, mj, :]
P_E_STAR, P_G_STAR, P_ALPHA, P_MU_S, P_MU_R = 0, 1, 2, 3, 4
P_KN_LIN, P_CN_LIN, P_KT_LIN, P_CT_LIN, P_E_N, P_ROLL_DAMP = 5, 6, 7, 8, 9, 10
P_MODEL_BASE = 11
# the contact models' own parameters (registry.PAIR_PARAMS, e.g. van der Waals' Hamaker
# constant, minimum separation and cut-off gap, 003 eq (28)) follow in declaration order:
# a model's new parameter needs no line here
P_MODEL = {name: P_MODEL_BASE + k for k, name in enumerate(PAIR_PARAMS)}
P_HAMAKER, P_S_MIN, P_S_CUT = P_MODEL["hamaker"], P_MODEL["min_separation"], P_MODEL["cutoff_gap"]
P_LB_GAMMA, P_LB_THETA, P_LB_ETA = (P_MODEL["surface_tension"], P_MODEL["contact_angle"],
                                    P_MODEL["liquid_viscosity"])
P_LB_RHO, P_LB_HA, P_LB_CPP, P_LB_CPW = (P_MODEL["liquid_density"], P_MODEL["roughness"],
                                         P_MODEL["rupture_constant_pp"], P_MODEL["rupture_constant_pw"])
P_LB_HWALL, P_LB_LMAX = P_MODEL["wall_film_thickness"], P_MODEL["max_bridge_length"]
P_E_PARTLY_WET, P_E_WET = P_MODEL["restitution_partly_wet"], P_MODEL["restitution_wet"]
PAIR_WIDTH = P_MODEL_BASE + len(PAIR_PARAMS)


@dataclass(frozen=True)
class Material:
    """Bulk solid properties (SI): density [kg/m^3], Young's modulus [Pa], Poisson ratio."""

    name: str
    density: float
    youngs_modulus: float
    poisson_ratio: float


class Interaction:
    """Properties of one material pair (001 table 2 style).

    restitution e_n in (0, 1]; friction mu_s >= 0; rolling_friction mu_r >= 0 [-];
    stiffness k_n [N/m] and tangential_restitution e_t for the linear model only;
    rolling_damping C_r (epsd rolling model).  The contact models' own parameters are
    keywords named in :data:`.contact.registry.PAIR_PARAMS` (their defaults there), e.g.
    van der Waals (003 eq (28)): hamaker A [J] (0 = none for this pair), min_separation
    s_min [m], cutoff_gap s_cut [m] (> s_min); ``it.params`` holds them all, and each is
    also an attribute (``it.hamaker``).
    """

    __slots__ = ("restitution", "friction", "rolling_friction", "stiffness",
                 "tangential_restitution", "rolling_damping", "params")
    BASE = __slots__[:-1]

    def __init__(self, restitution: float, friction: float, rolling_friction: float = 0.0,
                 stiffness: float | None = None, tangential_restitution: float | None = None,
                 rolling_damping: float = 0.3, **params: float):
        unknown = sorted(set(params) - set(PAIR_PARAMS))
        if unknown:
            raise TypeError(f"Interaction: unknown model parameter(s) {', '.join(unknown)}; "
                            f"the registry's: {', '.join(PAIR_PARAMS)}")
        self.restitution = restitution
        self.friction = friction
        self.rolling_friction = rolling_friction
        self.stiffness = stiffness
        self.tangential_restitution = tangential_restitution
        self.rolling_damping = rolling_damping
        self.params = {k: float(params.get(k, d)) for k, d in PAIR_PARAMS.items()}

    def __getattr__(self, name):
        params = object.__getattribute__(self, "params")
        if name in params:
            return params[name]
        raise AttributeError(name)

    def __repr__(self) -> str:
        base = ", ".join(f"{k}={getattr(self, k)!r}" for k in self.BASE)
        return f"Interaction({base}, params={self.params!r})"


def effective_moduli(a: Material, b: Material) -> tuple[float, float]:
    """(E*, G*) of a material pair [Pa]."""
    e_inv = (1 - a.poisson_ratio ** 2) / a.youngs_modulus + (1 - b.poisson_ratio ** 2) / b.youngs_modulus
    g_inv = (2 * (2 - a.poisson_ratio) * (1 + a.poisson_ratio) / a.youngs_modulus
             + 2 * (2 - b.poisson_ratio) * (1 + b.poisson_ratio) / b.youngs_modulus)
    return 1.0 / e_inv, 1.0 / g_inv


def pair_table(materials: list[Material], interactions: dict[tuple[int, int], Interaction]) -> np.ndarray:
    """Build pp (n_mat, n_mat, PAIR_WIDTH) float64, symmetric in (mi, mj)."""
    from .contact.normal import linear_tangential_stiffness

    n = len(materials)
    pp = np.zeros((n, n, PAIR_WIDTH))
    for (i, j), it in interactions.items():
        e_star, g_star = effective_moduli(materials[i], materials[j])
        row = np.zeros(PAIR_WIDTH)
        row[P_E_STAR] = e_star
        row[P_G_STAR] = g_star
        row[P_ALPHA] = hertz_alpha(it.restitution)
        row[P_MU_S] = it.friction
        row[P_MU_R] = it.rolling_friction
        row[P_E_N] = it.restitution
        row[P_ROLL_DAMP] = it.rolling_damping
        for name, col in P_MODEL.items():
            row[col] = it.params[name]
        ln_e = math.log(it.restitution) if it.restitution < 1 else 0.0
        row[P_CN_LIN] = -2.0 * ln_e / math.sqrt(math.pi ** 2 + ln_e ** 2)
        if it.stiffness is not None:
            e_t = it.tangential_restitution or it.restitution
            ln_t = math.log(e_t) if e_t < 1 else 0.0
            row[P_KN_LIN] = it.stiffness
            row[P_KT_LIN] = linear_tangential_stiffness(it.stiffness, it.restitution, e_t)
            row[P_CT_LIN] = -2.0 * ln_t / math.sqrt(math.pi ** 2 + ln_t ** 2)
        pp[i, j] = row
        pp[j, i] = row
    return pp
