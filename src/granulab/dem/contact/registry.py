"""Named contact-model registries, one per slot (DESIGN.md principle 3).

The config keyword is the registry name; kernels receive the integer id and branch on
it through the named constants below (uniform branch on the GPU).  Unknown names raise
:class:`UnknownModelError` listing the valid names.

Every model also declares

* its **per-pair history** (:data:`HISTORY`: floats kept per contact, appended in slot
  order normal, tangential, rolling, cohesion; :func:`history_layout` gives each slot's
  columns), and
* its **parameters** in the pair table (:data:`PAIR_PARAMS`), and
* its **interaction range** (:func:`.cohesion.interaction_range`): the surface gap [m] up
  to which a pair is computed.  Dry contact has range 0 (a pair is computed while it overlaps); van
  der Waals acts up to its cut-off gap s_cut.  The neighbour cutoff is
  r_i + r_j + max range + skin, walls and meshes use the same range.

Adding a model to a slot (3 files): its physics function with one line in the slot's
dispatch function and its range (``cohesion_force`` and ``interaction_range`` in
:mod:`.cohesion` for the cohesion slot); here its name -> id, its history and its
parameters (:data:`PAIR_PARAMS`); the same parameters in the case schema
(``InteractionSpec``).
"""
from __future__ import annotations

from .liquid_bridge import LB_WIDTH

N_HERTZ, N_LINEAR = 1, 2
T_NONE, T_MINDLIN, T_LINEAR = 0, 1, 2
R_NONE, R_CDT, R_EPSD = 0, 1, 2
C_NONE, C_VDW, C_LB = 0, 1, 2

NORMAL_MODELS = {"hertz": N_HERTZ, "linear": N_LINEAR}
TANGENTIAL_MODELS = {"none": T_NONE, "mindlin": T_MINDLIN, "linear": T_LINEAR}
ROLLING_MODELS = {"none": R_NONE, "constant_torque": R_CDT, "epsd": R_EPSD}
COHESION_MODELS = {"none": C_NONE, "van_der_waals": C_VDW, "liquid_bridge": C_LB}

SLOTS = {"normal": NORMAL_MODELS, "tangential": TANGENTIAL_MODELS,
         "rolling": ROLLING_MODELS, "cohesion": COHESION_MODELS}
SLOT_ORDER = ("normal", "tangential", "rolling", "cohesion")

# per-pair history floats of each model.  The tangential spring (3) is kept for every
# tangential model (the kernels' spring columns 0..2); epsd rolling keeps its spring
# torque (3); van der Waals needs none; the liquid bridge keeps LB_WIDTH floats (its state,
# the liquid mass each partner gave, the impact speed, its age, and for wall slots a
# touching flag: .liquid_bridge.LB_*)
HISTORY = {
    "normal": {N_HERTZ: 0, N_LINEAR: 0},
    "tangential": {T_NONE: 3, T_MINDLIN: 3, T_LINEAR: 3},
    "rolling": {R_NONE: 0, R_CDT: 0, R_EPSD: 3},
    "cohesion": {C_NONE: 0, C_VDW: 0, C_LB: LB_WIDTH},
}


# the models' own parameters, carried by the pair table (dem.materials.P_MODEL gives
# their columns) and named like their [[interactions]] keys in the case schema:
# name -> default.  van der Waals (003 eq (28)): Hamaker constant A [J], minimum
# separation s_min [m] (the usual 0.4 nm: the interatomic contact distance of
# Israelachvili, Intermolecular and Surface Forces, 3rd ed. 2011, section 13.7; Seville et
# al., Powder Technol. 113 (2000) 261; seed 003 gives no value), cut-off gap s_cut [m]
# (10 s_min: the force is down to 1 %)
S_MIN_DEFAULT = 4.0e-10
# liquid bridge (001 section 2.2.2, defaults water at 20 C and 001 table 2): surface
# tension gamma [N/m], contact angle theta [deg], liquid viscosity eta [Pa s], liquid
# density [kg/m^3], roughness h_a [m] (viscous forces use h >= 2 h_a, 000; 2.5 um is the
# 000 slide's value), rupture constants C_pp, C_pw [s/m] (001 eqs (22)-(23), see
# .liquid_bridge on which value is which), wall film thickness h_wall [m] (001 eq (20),
# a fixed film on the wall), and the largest bridge length [m]: the interaction range
# (a bridge still intact at that gap ruptures there; counted, see .liquid_bridge)
C_PP_001, C_PW_001 = 6.266, 4.424
PAIR_PARAMS = {"hamaker": 0.0, "min_separation": S_MIN_DEFAULT, "cutoff_gap": 10.0 * S_MIN_DEFAULT,
               "surface_tension": 0.0728, "contact_angle": 0.0, "liquid_viscosity": 1.0e-3,
               "liquid_density": 1000.0, "roughness": 2.5e-6, "rupture_constant_pp": C_PP_001,
               "rupture_constant_pw": C_PW_001, "wall_film_thickness": 0.0,
               "max_bridge_length": 1.0e-3, "restitution_partly_wet": 0.0, "restitution_wet": 0.0}
# wet restitution (000 "collision types for different moisture contents"):
# e = e1 (1 - phi)^2 + 2 e2 phi (1 - phi) + e3 phi^2, e1 = restitution (dry-dry contact
# point), e2 dry-wet, e3 wet-wet; on for a pair whose restitution_wet > 0 (0 = off, the
# default); restitution_partly_wet 0 means e2 = (e1 + e3) / 2


class UnknownModelError(ValueError):
    """A model name that is not in its slot's registry."""


def model_id(slot: str, name: str) -> int:
    """Integer id of model ``name`` in ``slot`` (one of :data:`SLOT_ORDER`)."""
    reg = SLOTS[slot]
    if name not in reg:
        raise UnknownModelError(
            f"unknown {slot} contact model {name!r}; allowed: {', '.join(sorted(reg))}"
        )
    return reg[name]


def _ids(models) -> dict[str, int]:
    """(normal, tangential, rolling[, cohesion]) ids -> {slot: id} (cohesion default none)."""
    ids = dict(zip(SLOT_ORDER, (int(m) for m in models)))
    ids.setdefault("cohesion", C_NONE)
    return ids


def history_layout(models) -> dict[str, tuple[int, int]]:
    """{slot: (first column, width)} of the per-pair history for these model ids."""
    out, col = {}, 0
    for slot, mid in _ids(models).items():
        width = HISTORY[slot][mid]
        out[slot] = (col, width)
        col += width
    return out


def history_width(models) -> int:
    """Floats of history per contact: the sum over the slots' declared widths
    (tangential spring 3 [+ epsd rolling spring 3])."""
    return sum(w for _c, w in history_layout(models).values())
