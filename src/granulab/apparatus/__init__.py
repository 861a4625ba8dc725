"""The seeds' granulators as parametrised apparatus (DESIGN.md principle 5).

``APPARATUS[name](**params)`` builds an :class:`Apparatus`: DEM walls, gas boundaries on
the domain faces, nozzle jets, the open gas volume and named regions, all from one set of
dimensions and an operating point.  A case selects one with::

    [apparatus]
    type = "wurster"
    params = { tube_gap = 0.02, wurster_velocity = 7.0 }

and :func:`resolve_apparatus` turns that section into the :class:`Apparatus` that
``dem.build`` (walls) and ``cfd.build`` (boundaries, jets, gas geometry) consume.

Builders: :func:`flat_bed`, :func:`top_spray` (``conical=True``: GPCG-1-like),
:func:`wurster`, :func:`spouted_bed`, :func:`bottom_spray`, :func:`rotor`,
:func:`stl_vessel`.
"""
from .base import Apparatus, ApparatusError
from .beds import flat_bed, spouted_bed, top_spray
from .coaters import bottom_spray, rotor, wurster
from .registry import (
    APPARATUS, Parameter, build_apparatus, check_parameter_names, describe_parameters,
    get_builder, parameters, raw_message, resolve_apparatus,
)
from .stl import MeshRegion, stl_vessel

__all__ = [
    "APPARATUS", "Apparatus", "ApparatusError", "MeshRegion", "Parameter", "bottom_spray",
    "build_apparatus", "check_parameter_names", "describe_parameters", "flat_bed",
    "get_builder", "parameters", "raw_message", "resolve_apparatus", "rotor", "spouted_bed",
    "stl_vessel", "top_spray", "wurster",
]
