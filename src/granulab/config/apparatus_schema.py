"""Case schema of ``[apparatus]``: one of the seeds' granulators, built from parameters.

::

    [apparatus]
    type = "rotor"                       # registry keyword (granulab.apparatus.APPARATUS)
    params = { rpm = 150.0, gap_velocity = 30.0 }

``type`` is checked against the registry and every key of ``params`` against the
builder's signature (an unknown one lists the parameters with their defaults and units);
the parameter values are checked by building the apparatus (builders that read files,
``stl_vessel``, are checked when the case is resolved, relative to the case file).  The
registry is imported lazily: :mod:`granulab.apparatus` itself builds on the case schema.
"""
from __future__ import annotations

from pydantic import Field, field_validator, model_validator

from .base import Strict

ParamValue = float | int | bool | str | list[float]


class ApparatusSection(Strict):
    """A parametrised apparatus: its walls, gas boundaries, jets and regions join the case's."""

    type: str = Field(..., min_length=1, description="apparatus builder [-]: flat_bed | top_spray | "
                      "wurster | spouted_bed | bottom_spray | rotor | stl_vessel")
    params: dict[str, ParamValue] = Field(
        default_factory=dict, description="keyword arguments of the builder [-] (SI units; see "
                                          "granulab.apparatus: each builder lists its defaults)")

    @field_validator("type")
    @classmethod
    def _known_type(cls, v: str) -> str:
        from ..apparatus.registry import APPARATUS

        if v not in APPARATUS:
            raise ValueError(f"unknown apparatus {v!r}; allowed: {', '.join(sorted(APPARATUS))}")
        return v

    @model_validator(mode="after")
    def _buildable(self):
        from ..apparatus.registry import READS_FILES, build_apparatus, raw_message
        from ..errors import CaseError

        try:
            if self.type in READS_FILES:
                from ..apparatus.registry import check_parameter_names

                check_parameter_names(self.type, self.params)
            else:
                build_apparatus(self.type, self.params)
        except CaseError as err:
            raise ValueError(raw_message(err)) from None
        except TypeError as err:
            raise ValueError(f"invalid parameters of apparatus {self.type!r}: {err}") from None
        return self
