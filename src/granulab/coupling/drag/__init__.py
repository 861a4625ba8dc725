"""Drag closures (DESIGN.md §3 Coupling), one file per family, dispatched by integer id.

Convention (every closure, every caller)
----------------------------------------
Each closure ``drag_<name>(eps_g, Re_p, d_p, mu_g, y_i) -> beta_p`` returns the
**per-particle** momentum exchange coefficient ``beta_p`` [kg/s] of the **drag force
alone**::

    F_drag,i = beta_p * (u_g - v_p)          [N], on the particle; -F_drag,i on the gas

The pressure-gradient force ``-V_p grad p`` (which carries buoyancy) is *not* included;
the coupler applies it separately (DESIGN.md §3, 001 eq (9), 003 eq (5), 004 eq (1)).

Arguments: ``eps_g`` gas volume fraction (0, 1]; ``Re_p = eps_g rho_g |u_g - v_p| d_p /
mu_g`` (001 eq (7), 003 eq (13)) — each closure converts internally to the Reynolds
number its paper uses (e.g. Gidaspow's ``Re_s = Re_p / eps_g``, 003 eq (9));
``d_p`` particle diameter [m]; ``mu_g`` dynamic gas viscosity [Pa s]; ``y_i = d_p / <d>``
(only ``lb_polydisperse`` uses it; pass 1.0).  Since ``rho_g |w| = Re_p mu_g /(eps_g d_p)``
no density argument is needed.

Conversions: Gidaspow-type papers give the per-volume ``beta`` [kg/(m^3 s)] of the source
``S_p = beta (u_g - v_p)``; then ``beta_p = beta V_p / eps_s`` (``V_p = pi d_p^3/6``,
004 eq (1) ``V_i beta_m / eps_p``), and conversely the cell source is
``S_p = sum_i beta_p,i (u_g - v_i) / V_cell`` (001 eq (4)).  Force-type papers (Di Felice,
001 eq (5): ``F = 1/8 C_D rho_g pi d^2 |w| w eps_g^(2-chi)``) give ``beta_p = |F| / |w|``.
The LB closure of seed 000 normalises the total force (drag + pressure gradient); we
keep its drag part ``eps_g F_total`` (see :mod:`.beetstra`).  In the Stokes limit
(``eps_g -> 1, Re_p -> 0``) ``beta_p -> 3 pi mu_g d_p`` (Di Felice: 0.96 of that;
``lb_polydisperse``: 1.064 of that, as printed; Ergun: 0).
"""
from .beetstra import (
    beetstra_F,
    drag_beetstra,
    drag_lb_polydisperse,
    lb_total_force_bracket,
    polydisperse_size_factor,
)
from .di_felice import di_felice_cd, di_felice_exponent, drag_di_felice
from .fluidization import (
    CHITESTER_C1,
    CHITESTER_C2,
    STANDARD_GRAVITY,
    WEN_YU_C1,
    WEN_YU_C2,
    DragInputError,
    archimedes_number,
    ergun_pressure_gradient,
    re_mf_from_archimedes,
    stokes_terminal_velocity,
    terminal_velocity,
    wen_yu_umf,
)
from .gidaspow import (
    GIDASPOW_EPS_SWITCH,
    drag_ergun,
    drag_gidaspow,
    drag_huilin_gidaspow,
    drag_wen_yu,
    huilin_gidaspow_weight,
)
from .koch_hill import drag_koch_hill, koch_hill_f0, koch_hill_f3
from .registry import (
    DRAG_MODELS,
    DRAG_REFERENCES,
    DragModelError,
    drag_coefficient,
    drag_model_id,
    drag_model_name,
)
from .single_sphere import drag_schiller_naumann, particle_reynolds, schiller_naumann_cd_re

__all__ = [
    "CHITESTER_C1", "CHITESTER_C2", "DRAG_MODELS", "DRAG_REFERENCES", "GIDASPOW_EPS_SWITCH",
    "STANDARD_GRAVITY", "WEN_YU_C1", "WEN_YU_C2", "DragInputError", "DragModelError",
    "archimedes_number", "beetstra_F", "di_felice_cd", "di_felice_exponent",
    "drag_beetstra", "drag_coefficient", "drag_di_felice", "drag_ergun", "drag_gidaspow",
    "drag_huilin_gidaspow", "drag_koch_hill", "drag_lb_polydisperse", "drag_model_id",
    "drag_model_name", "drag_schiller_naumann", "drag_wen_yu", "ergun_pressure_gradient",
    "huilin_gidaspow_weight", "koch_hill_f0", "koch_hill_f3", "lb_total_force_bracket",
    "particle_reynolds", "polydisperse_size_factor", "re_mf_from_archimedes",
    "schiller_naumann_cd_re", "stokes_terminal_velocity", "terminal_velocity", "wen_yu_umf",
]
