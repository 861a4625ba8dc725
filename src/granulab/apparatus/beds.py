"""Fluidised-bed granulators: the flat (pseudo-2D) bed, the top-spray bed and the
prismatic spouted bed.

Every builder is a function of the dimensions and the operating point whose defaults
come from the seeds (cited per parameter; "assumed" marks values a seed does not state).
The parameter lines below ``name : text [unit]`` are read by the registry to list the
parameters with their units in error messages.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry.regions import BoxRegion, CylinderRegion, FrustumRegion, HalfSpaceRegion, Union
from ..geometry.voxelize import Vessel
from .base import mass_flow as rho_u_a
from .base import (
    AIR_DENSITY, AIR_TEMPERATURE, DOWN, Apparatus, ApparatusError, angle, box, cylinder,
    cylinder_volume, disk, face_box, floor_and_lid, frustum, frustum_volume, inlet, jet,
    less, material, non_negative, outlet, plane, positive, square_domain,
)

# 004 §2.1: u_mf = 0.56 m/s (Kunii-Levenspiel) of the 1.8 mm alumina; §3: u = 2 u_mf and 3 u_mf
U_MF_004 = 0.56


def z_slab(lo, hi, z0: float, z1: float, name: str = "") -> BoxRegion:
    """The box of the apparatus footprint between heights z0 < z1 [m]."""
    return BoxRegion([lo[0], lo[1], z0], [hi[0], hi[1], z1], name=name)


def flat_bed(width: float = 0.3, depth: float = 0.02, height: float = 0.5,
             velocity: float = 2 * U_MF_004, bed_height: float = 0.15,
             gas_density: float = AIR_DENSITY, inlet_temperature: float = AIR_TEMPERATURE,
             wall_material: str = "wall") -> Apparatus:
    """Flat pseudo-2D fluidised bed: a rectangular column fluidised over its whole floor.

    Parameters
    ----------
    width : inner width along x [m]; 0.3 (seed 004 §2.2.2)
    depth : inner depth along y [m]; 0.02 (seed 004 §2.2.2)
    height : column height, distributor to outlet [m]; 0.5 (seed 004 §2.2.2)
    velocity : superficial gas velocity at the distributor [m/s]; 2 u_mf = 1.12 (seed 004 §2.1, §3)
    bed_height : height of the "bed" insertion region [m]; 0.15 = initial fixed bed (seed 004 §2.2.2)
    gas_density : gas density for the inlet mass flow rho U A [kg/m^3]; the case's gas.density
    inlet_temperature : temperature of the fluidisation gas [K]; 293.15 (assumed)
    wall_material : material name of every wall [-]; "wall"

    Gas: one mass-flow inlet "distributor" over the floor (z = 0), outlet "outlet" at
    the top.  Regions: "bed", "freeboard".
    """
    W, D, H = positive("width", width), positive("depth", depth), positive("height", height)
    u = non_negative("velocity", velocity)
    hb = positive("bed_height", bed_height)
    less("bed_height", hb, "height", H)
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    lo, hi = np.array([-W / 2, -D / 2, 0.0]), np.array([W / 2, D / 2, H])
    area = W * D
    mdot = rho_u_a(rho, u, area)
    vessel = BoxRegion(lo, hi, name="vessel")
    return Apparatus(
        name="flat_bed",
        walls=[box("vessel", mat, lo, hi)],
        gas_boundaries=[inlet("distributor", mdot, face_box(lo, hi), T), outlet()],
        jets=[],
        gas_region=vessel,
        regions={"vessel": vessel, "bed": z_slab(lo, hi, 0.0, hb, "bed"),
                 "freeboard": z_slab(lo, hi, hb, H, "freeboard")},
        domain_lo=lo, domain_hi=hi, open_volume=W * D * H,
        description={"width": W, "depth": D, "height": H, "velocity": u, "bed_height": hb,
                     "distributor_area": area, "distributor_mass_flow": mdot,
                     "velocity_over_umf": u / U_MF_004, "seed": "004 §2.2.2"},
        units={"width": "m", "depth": "m", "height": "m", "velocity": "m/s", "bed_height": "m",
               "distributor_area": "m^2", "distributor_mass_flow": "kg/s", "velocity_over_umf": "-"},
    )


def _top_spray_vessel(R: float, H: float, conical: bool, rb: float, hc: float):
    """(vessel region, vessel volume [m^3], distributor area [m^2])."""
    if not conical:
        return CylinderRegion([0, 0, 0], [0, 0, 1], R, 0.0, H, name="vessel"), \
            cylinder_volume(R, H), math.pi * R * R
    parts = [FrustumRegion([0, 0, 0], [0, 0, 1], rb, R, hc)]
    if H > hc:
        parts.append(CylinderRegion([0, 0, 0], [0, 0, 1], R, hc, H))
    vol = frustum_volume(rb, R, hc) + cylinder_volume(R, H - hc)
    return Union(*parts, name="vessel"), vol, math.pi * rb * rb


def top_spray(diameter: float = 0.3, height: float = 0.5, velocity: float = 2 * U_MF_004,
              mass_flow: float | None = None, nozzle_height: float = 0.32,
              nozzle_diameter: float = 0.002, nozzle_mass_flow: float = 3.6 / 3600,
              nozzle_body_diameter: float = 0.02, spray_half_angle: float = 15.0,
              spray_length: float = 0.15, bed_height: float = 0.15, conical: bool = False,
              bottom_diameter: float = 0.145, cone_height: float = 0.3,
              gas_density: float = AIR_DENSITY, inlet_temperature: float = AIR_TEMPERATURE,
              wall_material: str = "wall") -> Apparatus:
    """Top-spray fluidised bed: a cylinder (or a GPCG-1-like cone under a cylinder) with
    the spray nozzle on the axis pointing down at the bed.

    Parameters
    ----------
    diameter : inner diameter of the cylinder (of the cone top when conical) [m]; 0.3 (seed 004 §2.1)
    height : vessel height, distributor to outlet [m]; 0.5 (seed 004 §2.1)
    velocity : superficial gas velocity at the distributor [m/s]; 2 u_mf = 1.12 (seed 004 §2.1, §3)
    mass_flow : fluidisation gas mass flow instead of velocity [kg/s]; seed 002 table 3.4: 0.0263 / 0.0362 / 0.0428
    nozzle_height : nozzle tip above the distributor [m]; 0.32 (seed 004 §2.1)
    nozzle_diameter : nozzle gas outlet diameter [m]; 0.002 (seed 004 §2.1)
    nozzle_mass_flow : nozzle gas mass flow, 0 = no jet [kg/s]; 3.6 kg/h (seed 004 §3)
    nozzle_body_diameter : diameter of the cylindrical nozzle body from the tip to the lid, 0 = none [m]; 0.02 (assumed; seed 004 §2.1 gives no size)
    spray_half_angle : half opening angle of the "spray_zone" cone [deg]; 15 (assumed; seed 004 fig. 8)
    spray_length : axial length of the "spray_zone" cone below the tip [m]; 0.15 (assumed; seed 004 table 4: crossing lengths up to 0.122 m)
    bed_height : height of the "bed" insertion region [m]; 0.15 = initial fixed bed (seed 004 §2.3.1)
    conical : GPCG-1-like vessel, a cone from bottom_diameter up to diameter under the cylinder [-]; false (seed 002 §3.1.1)
    bottom_diameter : distributor diameter of the conical vessel [m]; 0.145 (seed 002 table 3.4 with §4: 80 m^3/h = 4 U_mf, U_mf = 0.343 m/s, table 3.3)
    cone_height : height of the cone of the conical vessel [m]; 0.3 (assumed; seed 002 fig. 3.1 only)
    gas_density : gas density for the inlet mass flows [kg/m^3]; the case's gas.density
    inlet_temperature : temperature of the fluidisation gas [K]; 293.15 (seed 002 §3.4 uses 303.15 / 323.15)
    wall_material : material name of every wall [-]; "wall"

    Gas: mass-flow inlet "distributor" over the vessel floor, jet "nozzle" at the tip
    (pointing down, its source one nozzle diameter below the tip so that its cell is gas),
    outlet "outlet" at the top.  Regions: "bed", "spray_zone", the compartments
    "bottom" (below the end of the spray zone) and "top" (the rest; seed 002 §3.1.1),
    "freeboard".
    """
    R = 0.5 * positive("diameter", diameter)
    H = positive("height", height)
    u = non_negative("velocity", velocity)
    hn = positive("nozzle_height", nozzle_height)
    less("nozzle_height", hn, "height", H)
    dn = positive("nozzle_diameter", nozzle_diameter)
    mn = non_negative("nozzle_mass_flow", nozzle_mass_flow)
    rbody = 0.5 * non_negative("nozzle_body_diameter", nozzle_body_diameter)
    less("nozzle_body_diameter", 2 * rbody, "diameter", 2 * R)
    half = angle("spray_half_angle", spray_half_angle)
    ls = positive("spray_length", spray_length)
    less("spray_length", ls, "nozzle_height", hn)
    hb = positive("bed_height", bed_height)
    less("bed_height", hb, "height", H)
    if not isinstance(conical, bool):
        raise ApparatusError("conical", f"conical = {conical!r} must be true or false")
    rb, hc = R, 0.0
    if conical:
        rb = 0.5 * positive("bottom_diameter", bottom_diameter)
        less("bottom_diameter", 2 * rb, "diameter", 2 * R)
        hc = positive("cone_height", cone_height)
        if hc > H:
            raise ApparatusError("cone_height", f"cone_height = {hc:g} must be <= height = {H:g}")
        r_tip = rb + (R - rb) * min(hn / hc, 1.0)
        less("nozzle_body_diameter", 2 * rbody, "the cone diameter at nozzle_height", 2 * r_tip)
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    vessel, v_vessel, area = _top_spray_vessel(R, H, conical, rb, hc)
    mdot = rho_u_a(rho, u, area) if mass_flow is None else non_negative("mass_flow", mass_flow)
    lo, hi = square_domain(R, H)
    solids, walls, v_body = [], [], 0.0
    if conical:
        walls.append(frustum("cone", mat, rb, R, 0.0, hc))
        if H > hc:
            walls.append(cylinder("column", mat, R, hc, H))
    else:
        walls.append(cylinder("column", mat, R, 0.0, H))
    walls += floor_and_lid(mat, H)
    if rbody > 0.0:
        solids.append(CylinderRegion([0, 0, 0], [0, 0, 1], rbody, hn, H, name="nozzle_body"))
        walls += [cylinder("nozzle_body", mat, rbody, hn, H, side="outside"),
                  disk("nozzle_tip", mat, hn, rbody)]
        v_body = cylinder_volume(rbody, H - hn)
    gas = Vessel([vessel], solids=solids, name="gas")
    jets = [jet("nozzle", (0.0, 0.0, hn - dn), DOWN, mn, dn, T)] if mn > 0.0 else []
    z_end = hn - ls
    regions = {
        "vessel": gas,
        "bed": Vessel([vessel, z_slab(lo, hi, 0.0, hb)], solids=solids, name="bed"),
        "spray_zone": FrustumRegion.spray_cone([0.0, 0.0, hn], DOWN, half, ls, name="spray_zone"),
        "bottom": Vessel([vessel, z_slab(lo, hi, 0.0, z_end)], solids=solids, name="bottom"),
        "top": Vessel([vessel, z_slab(lo, hi, z_end, H)], solids=solids, name="top"),
        "freeboard": Vessel([vessel, z_slab(lo, hi, hb, H)], solids=solids, name="freeboard"),
    }
    u_dist = mdot / (rho * area)
    return Apparatus(
        name="top_spray", walls=walls,
        gas_boundaries=[inlet("distributor", mdot, None, T), outlet()], jets=jets,
        gas_region=gas, regions=regions, domain_lo=lo, domain_hi=hi,
        open_volume=v_vessel - v_body,
        description={"diameter": 2 * R, "height": H, "conical": conical,
                     "bottom_diameter": 2 * rb, "cone_height": hc, "velocity": u_dist,
                     "velocity_over_umf": u_dist / U_MF_004, "distributor_area": area,
                     "distributor_mass_flow": mdot, "nozzle_height": hn,
                     "nozzle_mass_flow": mn, "nozzle_velocity": mn / (rho * math.pi * dn * dn / 4),
                     "spray_zone_end": z_end, "seed": "002 §3.1.1" if conical else "004 §2.1"},
        units={"diameter": "m", "height": "m", "conical": "-", "bottom_diameter": "m",
               "cone_height": "m", "velocity": "m/s", "velocity_over_umf": "-",
               "distributor_area": "m^2", "distributor_mass_flow": "kg/s", "nozzle_height": "m",
               "nozzle_mass_flow": "kg/s", "nozzle_velocity": "m/s", "spray_zone_end": "m"},
    )


def spouted_bed(width: float = 0.2, depth: float = 0.05, height: float = 0.6,
                slot_width: float = 0.02, slot_velocity: float = 20.0,
                incline_angle: float = 60.0, background_velocity: float = 0.0,
                bed_height: float = 0.2, gas_density: float = AIR_DENSITY,
                inlet_temperature: float = AIR_TEMPERATURE,
                wall_material: str = "wall") -> Apparatus:
    """Prismatic spouted bed: a rectangular column whose floor is a trough of two inclined
    walls that meet at a central slot over the full depth, through which the spout gas
    enters (incline_angle = 0: a flat floor, a spout-fluidised bed with optional
    background gas on both sides of the slot).

    Seed 000 (slides "Spouted bed": 150 000 particles, d_p = 2 mm, 1500 kg/m^3, 0.94 kg)
    gives no dimensions or gas velocities; the defaults are assumed, in the proportions of
    a lab prismatic spouted bed.

    Parameters
    ----------
    width : inner width along x [m]; 0.2 (assumed)
    depth : inner depth along y, the slot length [m]; 0.05 (assumed)
    height : column height, slot to outlet [m]; 0.6 (assumed)
    slot_width : width of the central gas slot along x [m]; 0.02 (assumed)
    slot_velocity : gas velocity in the slot [m/s]; 20 = 25 u_mf of the seed 000 particles (assumed)
    incline_angle : angle of the trough walls above the horizontal, 0 = flat floor [deg]; 60 (assumed)
    background_velocity : superficial velocity through the flat floor beside the slot, flat floor only [m/s]; 0
    bed_height : height of the "bed" insertion region [m]; 0.2 (assumed)
    gas_density : gas density for the inlet mass flows [kg/m^3]; the case's gas.density
    inlet_temperature : temperature of the spout gas [K]; 293.15 (assumed)
    wall_material : material name of every wall [-]; "wall"

    Gas: mass-flow inlet "slot" (plus "background_left" / "background_right" on a flat
    floor), outlet "outlet".  Regions: "bed", "spout" (the bed within one slot width of
    the mid-plane), "annulus" (the rest of the bed), "freeboard".
    """
    W, D, H = positive("width", width), positive("depth", depth), positive("height", height)
    s = positive("slot_width", slot_width)
    less("slot_width", s, "width", W)
    us = non_negative("slot_velocity", slot_velocity)
    theta = math.radians(non_negative("incline_angle", incline_angle))
    if not theta < 0.5 * math.pi:
        raise ApparatusError("incline_angle", f"incline_angle = {incline_angle!r} deg must be < 90 deg")
    ub = non_negative("background_velocity", background_velocity)
    if ub > 0.0 and theta > 0.0:
        raise ApparatusError("background_velocity", "background_velocity needs a flat floor "
                             f"(incline_angle = 0); incline_angle = {incline_angle!r} deg puts "
                             "solid trough walls over the floor beside the slot")
    hb = positive("bed_height", bed_height)
    less("bed_height", hb, "height", H)
    rho = positive("gas_density", gas_density)
    T = positive("inlet_temperature", inlet_temperature)
    mat = material("wall_material", wall_material)
    lo, hi = np.array([-W / 2, -D / 2, 0.0]), np.array([W / 2, D / 2, H])
    a = 0.5 * (W - s)                      # horizontal run of one trough wall [m]
    h_trough = a * math.tan(theta)
    if h_trough >= H:
        raise ApparatusError("incline_angle", f"the trough walls reach z = {h_trough:.3g} m, "
                             f"above height = {H:g} m; lower incline_angle or widen slot_width")
    column = BoxRegion(lo, hi, name="column")
    walls = [box("column", mat, lo, hi)]
    fluid = [column]
    if theta > 0.0:
        st, ct = math.sin(theta), math.cos(theta)
        for name, x0, nx in (("trough_left", -s / 2, st), ("trough_right", s / 2, -st)):
            walls.append(plane(name, mat, (x0, 0.0, 0.0), (nx, 0.0, ct)))
            fluid.append(HalfSpaceRegion([x0, 0.0, 0.0], [nx, 0.0, ct]))
    gas = Vessel(fluid, name="gas")
    m_slot = rho_u_a(rho, us, s * D)
    bounds = [inlet("slot", m_slot, face_box((-s / 2, -D), (s / 2, D)), T)]
    if ub > 0.0:
        m_side = rho_u_a(rho, ub, a * D)
        bounds += [inlet("background_left", m_side, face_box((-W, -D), (-s / 2, D)), T),
                   inlet("background_right", m_side, face_box((s / 2, -D), (W, D)), T)]
    bounds.append(outlet())
    bed = Vessel(fluid + [z_slab(lo, hi, 0.0, hb)], name="bed")
    spout = BoxRegion([-s, lo[1], 0.0], [s, hi[1], hb], name="spout")
    return Apparatus(
        name="spouted_bed", walls=walls, gas_boundaries=bounds, jets=[], gas_region=gas,
        regions={"vessel": gas, "bed": bed, "spout": Vessel([bed, spout], name="spout"),
                 "annulus": Vessel([bed], solids=[spout], name="annulus"),
                 "freeboard": Vessel(fluid + [z_slab(lo, hi, hb, H)], name="freeboard")},
        domain_lo=lo, domain_hi=hi,
        open_volume=W * D * H - (a * h_trough * D if theta > 0.0 else 0.0),
        description={"width": W, "depth": D, "height": H, "slot_width": s,
                     "slot_velocity": us, "slot_area": s * D, "slot_mass_flow": m_slot,
                     "incline_angle": math.degrees(theta), "trough_height": h_trough,
                     "background_velocity": ub, "seed": "000 (spouted bed slides)"},
        units={"width": "m", "depth": "m", "height": "m", "slot_width": "m",
               "slot_velocity": "m/s", "slot_area": "m^2", "slot_mass_flow": "kg/s",
               "incline_angle": "deg", "trough_height": "m", "background_velocity": "m/s"},
    )
