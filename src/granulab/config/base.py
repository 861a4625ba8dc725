"""Building blocks shared by the case-schema modules (no imports from them).

``Strict`` forbids unknown keys; ``Vec3`` is a 3-vector, ``FiniteVec3`` one whose
components must be finite (no ``inf``/``nan`` from TOML); ``Positive`` a float > 0.
"""
from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
FiniteVec3 = Annotated[list[Annotated[float, Field(allow_inf_nan=False)]],
                       Field(min_length=3, max_length=3)]
Positive = Annotated[float, Field(gt=0)]


class Strict(BaseModel):
    """Base of every case-schema model: unknown keys are errors, assignments validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)
