"""Named contact-model registries (DESIGN.md principle 3).

The config keyword is the registry name; kernels receive the integer id and branch on it
(uniform branch on the GPU).  Unknown names raise :class:`UnknownModelError` listing the
valid names.
"""
from __future__ import annotations

NORMAL_MODELS = {"hertz": 1, "linear": 2}
TANGENTIAL_MODELS = {"none": 0, "mindlin": 1, "linear": 2}
ROLLING_MODELS = {"none": 0, "constant_torque": 1, "epsd": 2}

N_HERTZ, N_LINEAR = 1, 2
T_NONE, T_MINDLIN, T_LINEAR = 0, 1, 2
R_NONE, R_CDT, R_EPSD = 0, 1, 2

SLOTS = {"normal": NORMAL_MODELS, "tangential": TANGENTIAL_MODELS, "rolling": ROLLING_MODELS}


class UnknownModelError(ValueError):
    """A model name that is not in its slot's registry."""


def model_id(slot: str, name: str) -> int:
    """Integer id of model ``name`` in ``slot`` ('normal' | 'tangential' | 'rolling')."""
    reg = SLOTS[slot]
    if name not in reg:
        raise UnknownModelError(
            f"unknown {slot} contact model {name!r}; allowed: {', '.join(sorted(reg))}"
        )
    return reg[name]


def history_width(rolling_id: int) -> int:
    """Floats of history per contact: tangential spring (3) [+ rolling spring (3)]."""
    return 6 if rolling_id == R_EPSD else 3
