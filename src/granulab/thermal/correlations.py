"""Gas-particle heat and mass transfer coefficients: the Nusselt / Sherwood slot.

A correlation gives Nu(eps, Re, Pr) [-]; by the heat/mass-transfer analogy the Sherwood
number is the same function with the Schmidt number, Sh(eps, Re, Sc).  The coefficients
of seed 000's film balances (000 slide "heat and mass transfer": "alpha and beta are
calculated for each particle") are then

    alpha = Nu k_g / d_p   [W/m^2/K],        beta = Sh D_v / d_p   [m/s].

Re = eps rho_g |u_g - v_p| d_p / mu_g is the particle Reynolds number on the superficial
slip (as the drag closures, 001 eq (7)).

Registry ``TRANSFER_MODELS`` (name -> integer id for the kernels); references in
``TRANSFER_REFERENCES``.
"""
from __future__ import annotations

from ..backend import physics

RANZ_MARSHALL, GUNN = 1, 2
TRANSFER_MODELS = {"ranz_marshall": RANZ_MARSHALL, "gunn": GUNN}
TRANSFER_REFERENCES = {
    "ranz_marshall": "Ranz & Marshall, Chem. Eng. Prog. 48 (1952) 141: Nu = 2 + 0.6 Re^1/2 Pr^1/3 "
                     "(single sphere)",
    "gunn": "Gunn, Int. J. Heat Mass Transfer 21 (1978) 467: Nu = (7 - 10 eps + 5 eps^2)"
            "(1 + 0.7 Re^0.2 Pr^1/3) + (1.33 - 2.4 eps + 1.2 eps^2) Re^0.7 Pr^1/3 (fixed and "
            "fluidised beds, 0.35 <= eps <= 1)",
}


@physics
def nusselt_ranz_marshall(re_p, pr):
    """Ranz-Marshall (1952): Nu = 2 + 0.6 Re^(1/2) Pr^(1/3) [-]."""
    return 2.0 + 0.6 * re_p ** 0.5 * pr ** (1.0 / 3.0)


@physics
def nusselt_gunn(eps, re_p, pr):
    """Gunn (1978) eq (19): Nu = (7 - 10 eps + 5 eps^2)(1 + 0.7 Re^0.2 Pr^(1/3))
    + (1.33 - 2.4 eps + 1.2 eps^2) Re^0.7 Pr^(1/3) [-]."""
    p3 = pr ** (1.0 / 3.0)
    return ((7.0 - 10.0 * eps + 5.0 * eps * eps) * (1.0 + 0.7 * re_p ** 0.2 * p3)
            + (1.33 - 2.4 * eps + 1.2 * eps * eps) * re_p ** 0.7 * p3)


@physics
def transfer_number(model_id, eps, re_p, pr_or_sc):
    """Nu (with Pr) or Sh (with Sc) of correlation ``model_id`` [-]."""
    if model_id == GUNN:
        return nusselt_gunn(eps, re_p, pr_or_sc)
    return nusselt_ranz_marshall(re_p, pr_or_sc)


def transfer_model_id(name: str) -> int:
    """Integer id of correlation ``name`` (KeyError lists the names)."""
    if name not in TRANSFER_MODELS:
        raise KeyError(f"unknown heat/mass transfer correlation {name!r}; allowed: "
                       f"{', '.join(sorted(TRANSFER_MODELS))}")
    return TRANSFER_MODELS[name]
