"""Named drag-closure registry and the integer-id dispatcher (DESIGN.md principle 3).

The config keyword is the registry name; kernels receive the integer id and call
:func:`drag_coefficient`, a plain if/elif chain (uniform branch on the GPU: every particle
of a run uses the same model).  An unknown id returns NaN (kernels cannot raise);
validate names on the host with :func:`drag_model_id`.
"""
from __future__ import annotations

import math
import numbers

from granulab.backend import physics
from granulab.errors import CaseError

from .beetstra import drag_beetstra, drag_lb_polydisperse
from .di_felice import drag_di_felice
from .gidaspow import drag_ergun, drag_gidaspow, drag_huilin_gidaspow, drag_wen_yu
from .koch_hill import drag_koch_hill
from .single_sphere import drag_schiller_naumann

DRAG_NONE = 0
DRAG_DI_FELICE = 1
DRAG_GIDASPOW = 2
DRAG_HUILIN_GIDASPOW = 3
DRAG_KOCH_HILL = 4
DRAG_BEETSTRA = 5
DRAG_LB_POLYDISPERSE = 6
DRAG_WEN_YU = 7
DRAG_ERGUN = 8
DRAG_SCHILLER_NAUMANN = 9

#: config name -> integer id passed to kernels
DRAG_MODELS = {
    "none": DRAG_NONE,
    "di_felice": DRAG_DI_FELICE,
    "gidaspow": DRAG_GIDASPOW,
    "huilin_gidaspow": DRAG_HUILIN_GIDASPOW,
    "koch_hill": DRAG_KOCH_HILL,
    "beetstra": DRAG_BEETSTRA,
    "lb_polydisperse": DRAG_LB_POLYDISPERSE,
    "wen_yu": DRAG_WEN_YU,
    "ergun": DRAG_ERGUN,
    "schiller_naumann": DRAG_SCHILLER_NAUMANN,
}

#: citation of each closure (for reports and the model reference)
DRAG_REFERENCES = {
    "none": "no drag",
    "di_felice": "Di Felice (1994); 001 eqs (5)-(8)",
    "gidaspow": "Gidaspow (1994), Ergun / Wen-Yu switch at eps_g = 0.8; 003 eqs (7)-(9), 002 eqs (9)-(10)",
    "huilin_gidaspow": "Huilin & Gidaspow (2003) blend; 003 eqs (10)-(11)",
    "koch_hill": "Koch & Hill (2001); 003 eqs (12)-(15)",
    "beetstra": "Beetstra et al. (2007); 003 eqs (16)-(17)",
    "lb_polydisperse": "polydisperse LB closure with y_i = d_i/<d>; seed 000",
    "wen_yu": "Wen & Yu (1966) as in Gidaspow (1994); 003 eqs (7)-(8)",
    "ergun": "Ergun (1952); 003 eq (7)",
    "schiller_naumann": "Schiller & Naumann (1933), isolated sphere; 003 eq (8)",
}


class DragModelError(CaseError):
    """Unknown drag-model name or id."""


def drag_model_id(name: str | int) -> int:
    """Integer id of drag model ``name`` (a registry name; a valid id is passed through)."""
    if isinstance(name, bool):
        raise DragModelError(f"drag model must be a name, got {name!r}; allowed: {', '.join(DRAG_MODELS)}")
    if isinstance(name, numbers.Integral):
        if int(name) in DRAG_MODELS.values():
            return int(name)
        raise DragModelError(
            f"unknown drag model id {name}; allowed ids: "
            + ", ".join(f"{v} ({k})" for k, v in DRAG_MODELS.items())
        )
    key = str(name).strip().lower()
    if key not in DRAG_MODELS:
        raise DragModelError(f"unknown drag model {name!r}; allowed: {', '.join(DRAG_MODELS)}")
    return DRAG_MODELS[key]


def drag_model_name(model_id: int) -> str:
    """Registry name of integer id ``model_id``."""
    for k, v in DRAG_MODELS.items():
        if v == model_id:
            return k
    raise DragModelError(f"unknown drag model id {model_id}; allowed: {sorted(DRAG_MODELS.values())}")


@physics
def drag_coefficient(model_id, eps_g, Re_p, d_p, mu_g, y_i):
    """Per-particle momentum exchange coefficient ``beta_p`` [kg/s] of closure ``model_id``.

    Common convention: ``F_drag = beta_p (u_g - v_p)`` (drag only, no ``-V_p grad p``);
    ``eps_g`` gas fraction (0, 1], ``Re_p = eps_g rho_g |u_g - v_p| d_p / mu_g`` [-],
    ``d_p`` [m], ``mu_g`` [Pa s], ``y_i = d_p / <d>`` > 0 [-] (only ``lb_polydisperse``
    uses it; pass 1.0 otherwise).  ``none`` gives 0; an unknown id gives NaN.
    """
    if model_id == DRAG_NONE:
        return 0.0
    elif model_id == DRAG_DI_FELICE:
        return drag_di_felice(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_GIDASPOW:
        return drag_gidaspow(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_HUILIN_GIDASPOW:
        return drag_huilin_gidaspow(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_KOCH_HILL:
        return drag_koch_hill(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_BEETSTRA:
        return drag_beetstra(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_LB_POLYDISPERSE:
        return drag_lb_polydisperse(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_WEN_YU:
        return drag_wen_yu(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_ERGUN:
        return drag_ergun(eps_g, Re_p, d_p, mu_g, y_i)
    elif model_id == DRAG_SCHILLER_NAUMANN:
        return drag_schiller_naumann(eps_g, Re_p, d_p, mu_g, y_i)
    return math.nan
