"""Spray: spray-zone geometry and residence tracking, liquid deposition models (issue 6).

* :mod:`.zone`: :class:`SprayZone` (revolved / extruded polygons; cone, frustum) and the
  kernel point test :func:`zone_contains`;
* :mod:`.tracker`: :class:`ZoneTracker`, exact entry/exit times and points per particle;
* :mod:`.process`: :class:`SprayProcess` (tracker + deposition model + liquid ledger),
  :func:`build_spray` from a case's ``[spray]``.
"""
from .process import DEPOSITION_MODELS, SprayProcess, build_spray, zone_from_spec
from .tracker import ZoneTracker
from .zone import EXTRUDED, REVOLVED, SprayZone, zone_contains

__all__ = ["DEPOSITION_MODELS", "EXTRUDED", "REVOLVED", "SprayProcess", "SprayZone",
           "ZoneTracker", "build_spray", "zone_contains", "zone_from_spec"]
