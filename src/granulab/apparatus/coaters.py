"""Coaters: the Wurster coater, the bottom-spray cone with a three-zone distributor and
the fluidised-bed rotor granulator.

Defaults come from the seeds (cited per parameter; "assumed" marks values a seed does not
state).  The parameter lines ``name : text [unit]`` are read by the registry.
"""
from __future__ import annotations

import math
from typing import Sequence

from ..geometry.regions import CylinderRegion, FrustumRegion, Union
from ..geometry.voxelize import Vessel
from .base import (
    AIR_DENSITY, AIR_TEMPERATURE, UP, Apparatus, ApparatusError, angle, cylinder,
    cylinder_volume, disk, face_annulus, face_disk, floor_and_lid, frustum, frustum_volume,
    increasing, inlet, jet, less, material, non_negative, outlet, plane, positive,
    rotating_floor, square_domain,
)
from .base import mass_flow as rho_u_a
from .beds import z_slab

# 000 (slides "real granulators - Wurster coater"): u_w = 8 m/s = 10.1 u_mf
U_MF_000 = 8.0 / 10.1
# 003 table 2, case 1 (non-cohesive): mass flow in zones 1, 2, 3 [kg/s]
ZONE_MASS_FLOWS_003 = (0.0099, 0.0011, 0.0094)


def _cyl(radius: float, z0: float, z1: float, inner: float = 0.0, name: str = "") -> CylinderRegion:
    return CylinderRegion([0, 0, 0], [0, 0, 1], radius, z0, z1, inner_radius=inner, name=name)


def wurster(vessel_diameter: float = 0.15, height: float = 0.5, tube_diameter: float = 0.05,
            tube_length: float = 0.15, tube_gap: float = 0.015,
            tube_wall_thickness: float = 0.003, wurster_velocity: float = 8.0,
            annulus_velocity: float = 3.0, nozzle_velocity: float = 100.0,
            nozzle_diameter: float = 0.002, nozzle_height: float = 0.01,
            spray_half_angle: float = 15.0, spray_length: float = 0.08,
            bed_height: float = 0.1, gas_density: float = AIR_DENSITY,
            inlet_temperature: float = AIR_TEMPERATURE, wall_material: str = "wall") -> Apparatus:
    """Wurster coater: a cylinder with a draft tube above the bottom spray nozzle; fast gas
    under the tube (the Wurster zone) carries the particles up through the tube, slower
    gas fluidises the annulus where they return.

    The tube is a thin two-sided DEM wall (side = "both") at radius tube_diameter/2; for
    the gas it is a solid shell of tube_wall_thickness about that radius.  Seed 000 gives
    the particles (150 000, 2 mm, 1500 kg/m^3, 0.94 kg) and the velocities, not the
    vessel: its dimensions are assumed, those of a 6-inch lab Wurster insert.

    Parameters
    ----------
    vessel_diameter : inner diameter of the product container [m]; 0.15 (assumed)
    height : vessel height, distributor to outlet [m]; 0.5 (assumed)
    tube_diameter : draft tube diameter (the DEM wall radius is half of it) [m]; 0.05 (assumed)
    tube_length : draft tube length [m]; 0.15 (assumed)
    tube_gap : gap between the distributor and the tube's lower end [m]; 0.015 (assumed)
    tube_wall_thickness : thickness of the tube for the gas, 0 = no gas obstacle [m]; 0.003 (assumed)
    wurster_velocity : superficial gas velocity in the Wurster zone under the tube [m/s]; 8 = 10.1 u_mf (seed 000, Wurster coater)
    annulus_velocity : superficial gas velocity in the annulus [m/s]; 3 = 3.8 u_mf (seed 000, Wurster coater)
    nozzle_velocity : nozzle gas velocity, 0 = no jet [m/s]; 100 (seed 000 compares 20 / 100 / 160)
    nozzle_diameter : nozzle gas outlet diameter [m]; 0.002 (assumed)
    nozzle_height : nozzle tip above the distributor on the axis [m]; 0.01 (assumed)
    spray_half_angle : half opening angle of the "spray_zone" cone [deg]; 15 (assumed)
    spray_length : axial length of the "spray_zone" cone above the tip [m]; 0.08 (assumed)
    bed_height : height of the "bed" insertion region [m]; 0.1 (holds the seed 000 bed of 0.94 kg when poured loosely)
    gas_density : gas density for the inlet mass flows [kg/m^3]; the case's gas.density
    inlet_temperature : temperature of the fluidisation gas [K]; 293.15 (assumed)
    wall_material : material name of every wall [-]; "wall"

    Gas: mass-flow inlets "wurster_zone" (disk r < tube radius) and "annulus_zone"
    (r >= tube radius, out to the vessel wall), jet "nozzle" (up), outlet "outlet".
    Regions: "bed", "wurster_tube" (inside the tube), "annulus" (between tube and wall,
    over the tube length), "gap" (below the tube), "fountain" (above the tube),
    "spray_zone".
    """
    R = 0.5 * positive("vessel_diameter", vessel_diameter)
    H = positive("height", height)
    rt = 0.5 * positive("tube_diameter", tube_diameter)
    t = non_negative("tube_wall_thickness", tube_wall_thickness)
    less("tube_wall_thickness", t, "tube_diameter", 2 * rt)
    less("tube_diameter", 2 * rt, "vessel_diameter - tube_wall_thickness", 2 * R - t)
    L = positive("tube_length", tube_length)
    gap = positive("tube_gap", tube_gap)
    less("tube_length", L, "height - tube_gap", H - gap)
    uw = non_negative("wurster_velocity", wurster_velocity)
    ua = non_negative("annulus_velocity", annulus_velocity)
    vn = non_negative("nozzle_velocity", nozzle_velocity)
    dn = positive("nozzle_diameter", nozzle_diameter)
    hn = positive("nozzle_height", nozzle_height)
    less("nozzle_height", hn, "tube_gap + tube_length", gap + L)
    half = angle("spray_half_angle", spray_half_angle)
    ls = positive("spray_length", spray_length)
    less("spray_length", ls, "height - nozzle_height", H - hn)
    hb = positive("bed_height", bed_height)
    less("bed_height", hb, "height", H)
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    vessel = _cyl(R, 0.0, H, name="vessel")
    z1 = gap + L
    solids = [_cyl(rt + t / 2, gap, z1, inner=rt - t / 2, name="tube_wall")] if t > 0 else []
    gas = Vessel([vessel], solids=solids, name="gas")
    a_w, a_a = math.pi * rt * rt, math.pi * (R * R - rt * rt)
    m_w, m_a = rho_u_a(rho, uw, a_w), rho_u_a(rho, ua, a_a)
    m_n = rho_u_a(rho, vn, math.pi * dn * dn / 4)
    lo, hi = square_domain(R, H)
    walls = [cylinder("container", mat, R, 0.0, H),
             cylinder("draft_tube", mat, rt, gap, z1, side="both")] + floor_and_lid(mat, H)
    bounds = [inlet("wurster_zone", m_w, face_disk(rt), T),
              inlet("annulus_zone", m_a, face_annulus(rt, 2 * R), T), outlet()]
    jets = [jet("nozzle", (0.0, 0.0, hn), UP, m_n, dn, T)] if m_n > 0.0 else []
    regions = {
        "vessel": gas,
        "bed": Vessel([vessel, z_slab(lo, hi, 0.0, hb)], solids=solids, name="bed"),
        "wurster_tube": _cyl(rt - t / 2, gap, z1, name="wurster_tube"),
        "annulus": _cyl(R, gap, z1, inner=rt + t / 2, name="annulus"),
        "gap": _cyl(R, 0.0, gap, name="gap"),
        "fountain": _cyl(R, z1, H, name="fountain"),
        "spray_zone": FrustumRegion.spray_cone([0.0, 0.0, hn], UP, half, ls, name="spray_zone"),
    }
    return Apparatus(
        name="wurster", walls=walls, gas_boundaries=bounds, jets=jets, gas_region=gas,
        regions=regions, domain_lo=lo, domain_hi=hi,
        open_volume=cylinder_volume(R, H) - 2.0 * math.pi * rt * t * L,
        description={"vessel_diameter": 2 * R, "height": H, "tube_diameter": 2 * rt,
                     "tube_length": L, "tube_gap": gap, "tube_wall_thickness": t,
                     "wurster_velocity": uw, "annulus_velocity": ua,
                     "wurster_area": a_w, "annulus_area": a_a, "wurster_mass_flow": m_w,
                     "annulus_mass_flow": m_a, "nozzle_velocity": vn, "nozzle_mass_flow": m_n,
                     "wurster_velocity_over_umf": uw / U_MF_000, "seed": "000 (Wurster coater)"},
        units={"vessel_diameter": "m", "height": "m", "tube_diameter": "m", "tube_length": "m",
               "tube_gap": "m", "tube_wall_thickness": "m", "wurster_velocity": "m/s",
               "annulus_velocity": "m/s", "wurster_area": "m^2", "annulus_area": "m^2",
               "wurster_mass_flow": "kg/s", "annulus_mass_flow": "kg/s",
               "nozzle_velocity": "m/s", "nozzle_mass_flow": "kg/s",
               "wurster_velocity_over_umf": "-"},
    )


def bottom_spray(bottom_diameter: float = 0.1, top_diameter: float = 0.29,
                 cone_height: float = 0.25, height: float = 0.5,
                 zone_radii: Sequence[float] = (0.005, 0.015, 0.0225),
                 zone_mass_flows: Sequence[float] = ZONE_MASS_FLOWS_003,
                 nozzle_mass_flow: float = 0.0, nozzle_diameter: float = 0.002,
                 nozzle_height: float = 0.005, spray_half_angle: float = 10.0,
                 spray_length: float = 0.1, bed_height: float = 0.1,
                 gas_density: float = AIR_DENSITY, inlet_temperature: float = AIR_TEMPERATURE,
                 wall_material: str = "wall") -> Apparatus:
    """Bottom-spray fluid-bed coater: a cone (under a cylindrical freeboard) fluidised
    through a distributor plate of three annular zones around the central spray nozzle:
    zone 1 (fast, under the spray zone), zone 2 (slow annulus), zone 3 (near the wall,
    a little faster than zone 2 against dead zones) (seed 003 §4, fig. 4).

    Seed 003 gives the zone mass flows (table 2) but no dimensions; the cone and the zone
    radii are assumed so that the zone velocities follow the seed's description (with the
    defaults, zone 1 / 2 / 3: 13.1 / 1.04 / 1.25 m/s, u_mf = 0.79 m/s of the 1.8 mm,
    1800 kg/m^3 particles of 003 table 1); the freeboard top and height match the seed's
    92 x 156 x 92 cells of 3.2 mm (003 table 1).

    Parameters
    ----------
    bottom_diameter : diameter of the distributor plate (cone bottom) [m]; 0.1 (assumed)
    top_diameter : diameter of the cone top and the freeboard [m]; 0.29 (assumed from 92 cells of 3.2 mm, seed 003 table 1)
    cone_height : height of the cone [m]; 0.25 (assumed)
    height : vessel height, distributor to outlet [m]; 0.5 (assumed from 156 cells of 3.2 mm, seed 003 table 1)
    zone_radii : outer radii of the nozzle, zone 1 and zone 2; zone 3 reaches the wall [m]; [0.005, 0.015, 0.0225] (assumed)
    zone_mass_flows : gas mass flows of zones 1, 2, 3 [kg/s]; [0.0099, 0.0011, 0.0094] (seed 003 table 2, case 1)
    nozzle_mass_flow : atomising gas of the spray nozzle, 0 = no jet [kg/s]; 0 (seed 003 gives none)
    nozzle_diameter : nozzle gas outlet diameter [m]; 0.002 (assumed)
    nozzle_height : nozzle tip above the distributor [m]; 0.005 (assumed)
    spray_half_angle : half opening angle of the "spray_zone" cone [deg]; 10 = spray angle 20 deg / 2 (seed 003 table 1)
    spray_length : axial length of the "spray_zone" cone [m]; 0.1 (assumed)
    bed_height : height of the "bed" insertion region [m]; 0.1 (holds the seed 003 bed of 1.09 kg poured loosely)
    gas_density : gas density, for the zone velocities in the description [kg/m^3]; the case's gas.density
    inlet_temperature : temperature of the fluidisation gas [K]; 293.15 (assumed)
    wall_material : material name of every wall [-]; "wall"

    Gas: mass-flow inlets "zone1", "zone2", "zone3" (zone 3 out to the wall), the nozzle
    disk is a wall, jet "nozzle" when nozzle_mass_flow > 0, outlet "outlet".  Regions:
    "bed", "spray_zone", "freeboard".
    """
    rb = 0.5 * positive("bottom_diameter", bottom_diameter)
    rt = 0.5 * positive("top_diameter", top_diameter)
    less("bottom_diameter", 2 * rb, "top_diameter", 2 * rt)
    hc = positive("cone_height", cone_height)
    H = positive("height", height)
    if hc > H:
        raise ApparatusError("cone_height", f"cone_height = {hc:g} must be <= height = {H:g}")
    radii = increasing("zone_radii", zone_radii, 0.0, rb,
                       "nozzle, zone 1 and zone 2 outer radii inside bottom_diameter / 2")
    if len(radii) != 3:
        raise ApparatusError("zone_radii", f"zone_radii = {list(zone_radii)!r} needs 3 radii "
                             "(nozzle, zone 1, zone 2) [m]")
    flows = [non_negative("zone_mass_flows", m) for m in zone_mass_flows]
    if len(flows) != 3:
        raise ApparatusError("zone_mass_flows", f"zone_mass_flows = {list(zone_mass_flows)!r} "
                             "needs 3 mass flows (zones 1, 2, 3) [kg/s]")
    mn = non_negative("nozzle_mass_flow", nozzle_mass_flow)
    dn = positive("nozzle_diameter", nozzle_diameter)
    hn = positive("nozzle_height", nozzle_height)
    half = angle("spray_half_angle", spray_half_angle)
    ls = positive("spray_length", spray_length)
    less("spray_length", ls, "height - nozzle_height", H - hn)
    hb = positive("bed_height", bed_height)
    less("bed_height", hb, "height", H)
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    parts = [FrustumRegion([0, 0, 0], [0, 0, 1], rb, rt, hc)]
    walls = [frustum("cone", mat, rb, rt, 0.0, hc)]
    if H > hc:
        parts.append(_cyl(rt, hc, H))
        walls.append(cylinder("freeboard", mat, rt, hc, H))
    walls += floor_and_lid(mat, H)
    vessel = Union(*parts, name="vessel")
    lo, hi = square_domain(rt, H)
    edges = [radii[0], radii[1], radii[2], rb]
    areas = [math.pi * (b * b - a * a) for a, b in zip(edges, edges[1:])]
    outer = [radii[1], radii[2], 2 * rb]      # zone 3 takes every open face cell to the wall
    bounds = [inlet(f"zone{k + 1}", flows[k], face_annulus(edges[k], outer[k]), T)
              for k in range(3)] + [outlet()]
    jets = [jet("nozzle", (0.0, 0.0, hn), UP, mn, dn, T)] if mn > 0.0 else []
    vel = [m / (rho * a) for m, a in zip(flows, areas)]
    return Apparatus(
        name="bottom_spray", walls=walls, gas_boundaries=bounds, jets=jets,
        gas_region=vessel,
        regions={"vessel": vessel, "bed": Vessel([vessel, z_slab(lo, hi, 0.0, hb)], name="bed"),
                 "spray_zone": FrustumRegion.spray_cone([0.0, 0.0, hn], UP, half, ls,
                                                        name="spray_zone"),
                 "freeboard": Vessel([vessel, z_slab(lo, hi, hb, H)], name="freeboard")},
        domain_lo=lo, domain_hi=hi,
        open_volume=frustum_volume(rb, rt, hc) + cylinder_volume(rt, H - hc),
        description={"bottom_diameter": 2 * rb, "top_diameter": 2 * rt, "cone_height": hc,
                     "height": H, "zone_radii": radii, "zone_areas": areas,
                     "zone_mass_flows": flows, "zone_velocities": vel,
                     "nozzle_area": math.pi * radii[0] ** 2, "seed": "003 table 2"},
        units={"bottom_diameter": "m", "top_diameter": "m", "cone_height": "m", "height": "m",
               "zone_radii": "m", "zone_areas": "m^2", "zone_mass_flows": "kg/s",
               "zone_velocities": "m/s", "nozzle_area": "m^2"},
    )


def rotor(vessel_diameter: float = 0.295, height: float = 0.35, gap_width: float = 0.002,
          gap_velocity: float = 32.0, rpm: float = 100.0, bed_height: float = 0.08,
          gas_density: float = 1.2, inlet_temperature: float = AIR_TEMPERATURE,
          wall_material: str = "wall") -> Apparatus:
    """Fluidised-bed rotor granulator: a stationary cylinder over a rotating flat plate; the
    gas enters vertically through the annular gap between plate and wall.

    The plate is a DEM disk wall moving with ``rpm`` about +z (its surface speed at radius
    r is 2 pi r rpm / 60) and, for the gas, a rotating no-slip floor; the gap is a
    mass-flow inlet with rho u_gap A_gap.  Seed 001 §3.1 gives a plate diameter of 268 mm,
    which does not fit a 2 mm gap in a 295 mm chamber (it leaves 13.5 mm); the 2 mm gap
    is the one consistent with 32 m/s and 200 m^3/h (212 m^3/h here), so the plate
    diameter is vessel_diameter - 2 gap_width = 291 mm.  The gap must be narrower than
    the particles (2.8 mm in seed 001): nothing else stops them falling through it.  A
    Cartesian gas grid coarser than the gap spreads its flow over the ring of face cells
    along the wall (same mass flow, lower velocity).

    Parameters
    ----------
    vessel_diameter : diameter of the cylindrical process chamber [m]; 0.295 (seed 001 §3.1)
    height : chamber height, plate to outlet [m]; 0.35 (assumed; seed 001 fig. 2 only)
    gap_width : width of the annular gap between plate and wall [m]; 0.002 (seed 001 §3.1)
    gap_velocity : gas velocity in the gap [m/s]; 32 (seed 001 table 1)
    rpm : rotation speed of the plate about +z [1/min]; 100 (seed 001 §3.2, table 3)
    bed_height : height of the "bed" insertion region above the plate [m]; 0.08 (holds the 1 kg bed of seed 001 table 2 poured loosely)
    gas_density : gas density for the gap mass flow [kg/m^3]; 1.2 (seed 001 table 1)
    inlet_temperature : temperature of the fluidisation gas [K]; 293.15 = 20 °C (seed 001 table 1)
    wall_material : material name of every wall and the plate [-]; "wall"

    Gas: mass-flow inlet "gap" (annulus from the plate rim out to the wall), rotating
    floor "rotor_plate", outlet "outlet".  Regions: "bed", "plate_zone" (within 10 mm of
    the plate, where seed 001 §4.1 finds the densest bed), "gap_zone" (20 mm wide and
    30 mm high above the gap and the plate rim, seed 001 §4.1).
    """
    R = 0.5 * positive("vessel_diameter", vessel_diameter)
    H = positive("height", height)
    g = positive("gap_width", gap_width)
    less("gap_width", g, "vessel_diameter / 2", R)
    ug = non_negative("gap_velocity", gap_velocity)
    if isinstance(rpm, bool) or not isinstance(rpm, (int, float)) or not math.isfinite(rpm):
        raise ApparatusError("rpm", f"rpm = {rpm!r} must be a finite number")
    hb = positive("bed_height", bed_height)
    less("bed_height", hb, "height", H)
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    rp = R - g
    a_gap = math.pi * (R * R - rp * rp)
    m_gap = rho_u_a(rho, ug, a_gap)
    vessel = _cyl(R, 0.0, H, name="vessel")
    lo, hi = square_domain(R, H)
    walls = [cylinder("chamber", mat, R, 0.0, H), disk("rotor_plate", mat, 0.0, rp, rpm=float(rpm)),
             plane("lid", mat, (0.0, 0.0, H), (0.0, 0.0, -1.0))]
    bounds = [inlet("gap", m_gap, face_annulus(rp, 2 * R), T),
              rotating_floor("rotor_plate", rp, float(rpm)), outlet()]
    omega = 2.0 * math.pi * float(rpm) / 60.0
    return Apparatus(
        name="rotor", walls=walls, gas_boundaries=bounds, jets=[], gas_region=vessel,
        regions={"vessel": vessel, "bed": _cyl(R, 0.0, hb, name="bed"),
                 "plate_zone": _cyl(R, 0.0, min(0.01, H), name="plate_zone"),
                 "gap_zone": _cyl(R, 0.0, min(0.03, H), inner=max(rp - 0.02, 0.0),
                                  name="gap_zone")},
        domain_lo=lo, domain_hi=hi, open_volume=cylinder_volume(R, H),
        description={"vessel_diameter": 2 * R, "height": H, "gap_width": g,
                     "plate_diameter": 2 * rp, "gap_velocity": ug, "gap_area": a_gap,
                     "gap_mass_flow": m_gap, "gap_volume_flow": ug * a_gap * 3600.0,
                     "rpm": float(rpm), "plate_rim_speed": omega * rp, "seed": "001 §3.1, table 1"},
        units={"vessel_diameter": "m", "height": "m", "gap_width": "m", "plate_diameter": "m",
               "gap_velocity": "m/s", "gap_area": "m^2", "gap_mass_flow": "kg/s",
               "gap_volume_flow": "m^3/h", "rpm": "1/min", "plate_rim_speed": "m/s"},
    )
