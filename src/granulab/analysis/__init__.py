"""Offline analysis of recorded particle data (host side, NumPy/SciPy).

Turns trajectories, snapshots and event tables from ``results.h5`` into the statistics
granulation models need: spray-zone residence-time and crossing-length distributions
with Weibull fits (seed 004), accumulated spray-zone time (seed 002), compartment
counts and transfers (seed 002), collision frequencies and contact statistics (seeds
000-002), PRN/RMP and poloidal ring-cell maps (seed 001), Gumbel velocity fits (seed 000).
"""
from __future__ import annotations

from .collisions import (
    PARTNER_NAMES,
    PARTNER_PARTICLE,
    PARTNER_ROTOR,
    PARTNER_WALL,
    collision_frequency,
    collisions_brute_force,
    contact_partner_statistics,
    contact_statistics,
)
from .compartments import compartment_counts_and_fluxes
from .fits import (
    GumbelFit,
    WeibullFit,
    cumulative,
    gumbel_cdf,
    gumbel_fit,
    gumbel_pdf,
    number_density,
    weibull_cdf,
    weibull_fit,
    weibull_mean,
    weibull_pdf,
)
from .motion import (
    cylindrical_components,
    poloidal_map,
    rotation_number_and_radial_movement,
    time_average_poloidal,
)
from .residence import (
    PASS_TABLE_KEYS,
    accumulated_residence,
    accumulated_residence_histogram,
    batch_standard_errors,
    crossing_lengths,
    pass_statistics,
    passes_from_trajectory,
    residence_times,
)
from .validation import AnalysisInputError

__all__ = [
    "AnalysisInputError",
    "GumbelFit",
    "PARTNER_NAMES",
    "PARTNER_PARTICLE",
    "PARTNER_ROTOR",
    "PARTNER_WALL",
    "PASS_TABLE_KEYS",
    "WeibullFit",
    "accumulated_residence",
    "accumulated_residence_histogram",
    "batch_standard_errors",
    "collision_frequency",
    "collisions_brute_force",
    "compartment_counts_and_fluxes",
    "contact_partner_statistics",
    "contact_statistics",
    "crossing_lengths",
    "cumulative",
    "cylindrical_components",
    "gumbel_cdf",
    "gumbel_fit",
    "gumbel_pdf",
    "number_density",
    "pass_statistics",
    "passes_from_trajectory",
    "poloidal_map",
    "residence_times",
    "rotation_number_and_radial_movement",
    "time_average_poloidal",
    "weibull_cdf",
    "weibull_fit",
    "weibull_mean",
    "weibull_pdf",
]
