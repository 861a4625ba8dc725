"""Saturation vapour pressure of water and the saturation humidity: a named registry.

The gas solver's humidity is the water-vapour *mass fraction* Y [-] (kg vapour per kg
moist gas, cfd/scalars.py).  At total pressure P and vapour pressure p_v

    Y = M_w p_v / (M_w p_v + M_a (P - p_v)),          M_w / M_a = 18.015 / 28.965,

so the gas at the film surface is saturated at Y_sat(T) = Y(p_sat(T)).  Correlations
(``SATURATION_MODELS``, temperature theta = T - 273.15 K in deg C):

* ``antoine``: log10(p / mmHg) = 8.07131 - 1730.63 / (233.426 + theta), 1 .. 100 deg C
  (water; Antoine constants as tabulated e.g. in Dean, Lange's Handbook of Chemistry);
* ``magnus``: p = 610.94 Pa exp(17.625 theta / (theta + 243.04)), -40 .. 50 deg C
  (Alduchov & Eskridge, J. Appl. Meteor. 35 (1996) 601, eq (21)).
"""
from __future__ import annotations

import math

from ..backend import physics

ANTOINE, MAGNUS = 1, 2
SATURATION_MODELS = {"antoine": ANTOINE, "magnus": MAGNUS}
MW_OVER_MA = 18.015 / 28.965  # molar masses of water and dry air [-]
MMHG = 133.322368  # Pa


@physics
def p_sat_antoine(T):
    """Antoine equation for water: p_sat(T) [Pa], T [K] (module doc)."""
    theta = T - 273.15
    return MMHG * 10.0 ** (8.07131 - 1730.63 / (233.426 + theta))


@physics
def p_sat_magnus(T):
    """Magnus formula (Alduchov & Eskridge 1996): p_sat(T) [Pa], T [K]."""
    theta = T - 273.15
    return 610.94 * math.exp(17.625 * theta / (theta + 243.04))


@physics
def saturation_pressure(model_id, T):
    """p_sat(T) [Pa] of correlation ``model_id``."""
    if model_id == MAGNUS:
        return p_sat_magnus(T)
    return p_sat_antoine(T)


@physics
def humidity_of_pressure(p_v, P):
    """Vapour mass fraction Y [-] at vapour pressure p_v and total pressure P [Pa]
    (capped at P: boiling gives Y = 1)."""
    p = min(p_v, P)
    return MW_OVER_MA * p / (MW_OVER_MA * p + (P - p))


@physics
def saturation_humidity(model_id, T, P):
    """Y_sat(T, P) [-]: the vapour mass fraction of saturated gas at the film surface."""
    return humidity_of_pressure(saturation_pressure(model_id, T), P)


def saturation_model_id(name: str) -> int:
    if name not in SATURATION_MODELS:
        raise KeyError(f"unknown saturation-pressure correlation {name!r}; allowed: "
                       f"{', '.join(sorted(SATURATION_MODELS))}")
    return SATURATION_MODELS[name]
