"""Case schema of ``[thermal]``: particle heat and mass transfer, film drying and layering
growth (issue 14; physics in :mod:`granulab.thermal`)."""
from __future__ import annotations

from pydantic import Field

from .base import Positive, Strict


class ThermalSection(Strict):
    """Heat and mass transfer, film drying, conduction and layering growth; with a gas, gas.transport_scalars must be true.

    Gas <-> particle and film (000 slides "heat and mass transfer"), particle-particle /
    particle-wall conduction (002 eq (11)), layering growth (000 dR_p/dt)."""

    transfer: str = Field("ranz_marshall", description="Nusselt / Sherwood correlation: "
                          "ranz_marshall | gunn [-] (granulab.thermal.correlations)")
    saturation: str = Field("antoine", description="saturation vapour pressure of water: "
                            "antoine | magnus [-] (granulab.thermal.saturation)")
    interval: int | None = Field(None, ge=1, le=100_000, description="DEM steps between "
                                 "thermal updates [-]; default: coupling.substeps with a gas, else 50")
    initial_temperature: Positive | None = Field(
        None, description="initial particle (and film) temperature [K]; default: gas.initial_temperature, else 293.15")
    particle_heat_capacity: Positive = Field(840.0, description="particle (solid) heat capacity c_s [J/kg/K]")
    particle_conductivity: Positive = Field(1.0, description="particle thermal conductivity k_s [W/m/K] "
                                            "(contact conduction, 002 eq (11))")
    conduction: bool = Field(True, description="particle-particle (and, with wall_temperature, "
                             "particle-wall) conduction through the contact area [-]")
    wall_temperature: Positive | None = Field(
        None, description="temperature of every wall for particle-wall conduction [K]; "
        "default: adiabatic walls (no wall conduction)")
    wall_conductivity: Positive = Field(1.0, description="wall thermal conductivity [W/m/K]")
    liquid_heat_capacity: Positive = Field(4186.0, description="film liquid (water) heat capacity c_l [J/kg/K]")
    liquid_conductivity: Positive = Field(0.6, description="film liquid thermal conductivity [W/m/K]")
    vapour_heat_capacity: Positive = Field(1880.0, description="water vapour heat capacity c_pv [J/kg/K]")
    latent_heat: Positive = Field(2.501e6, description="latent heat of vaporisation at 273.15 K, "
                                  "L(T) = L0 + (c_pv - c_l)(T - 273.15) [J/kg]")
    critical_film_thickness: Positive = Field(
        10e-6, description="film thickness below which the falling-rate period starts: the wetted "
        "fraction and the thickness then shrink together as sqrt(film mass) [m]")
    spray_temperature: Positive = Field(293.15, description="temperature of the sprayed suspension [K]")
    pressure: Positive = Field(101325.0, description="absolute gas pressure for the saturation "
                               "humidity [Pa]")
    growth: bool = Field(True, description="the suspension's solids stay on the particle as a layer "
                         "(000 dR_p/dt): radius, mass and inertia grow [-]")
    skin_fraction: float = Field(0.25, gt=0.0, le=1.0, description="rebuild the neighbour list when "
                                 "the largest radius growth since the last rebuild exceeds this "
                                 "fraction of the skin [-]")
