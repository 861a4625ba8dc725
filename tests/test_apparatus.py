"""granulab.apparatus: the seeds' granulators as parametrised apparatus.

Open gas volume (voxelised) vs the analytic volume, inlet mass flow per zone vs rho U A,
rotor plate kinematics, the [apparatus] schema's error messages, the STL vessel, and
every shipped case under cases/<apparatus>/ loading and building.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from granulab.apparatus import APPARATUS, MeshRegion, build_apparatus, resolve_apparatus
from granulab.backend import Backend
from granulab.cfd import GasSolver
from granulab.cfd.build import build_gas_model
from granulab.config import case_from_dict, dump_case, load_case
from granulab.dem.build import build_dem
from granulab.errors import CaseError
from granulab.geometry.mesh import TriangleMesh
from granulab.io.stl import write_stl

BE = Backend("cpu", np, 1)
CASES = Path(__file__).resolve().parents[1] / "src" / "granulab" / "cases"
BUILT_IN = sorted(set(APPARATUS) - {"stl_vessel"})


def case_dict(kind: str, params: dict | None = None, cells=None, particles: list | None = None,
              app=None) -> dict:
    """A minimal case around apparatus ``kind``: glass beads, a 'wall' material, the
    apparatus' own domain and (with ``cells``) a [gas] grid over it."""
    params = dict(params or {})
    app = app or build_apparatus(kind, params)
    mat = {"density": 2500.0, "youngs_modulus": 5e6, "poisson_ratio": 0.3}
    data = {
        "run": {"end_time": 0.01, "dt": 1e-5},
        "domain": {"lo": app.domain_lo.tolist(), "hi": app.domain_hi.tolist()},
        "materials": [{"name": "glass", **mat}, {"name": "wall", **mat}],
        "interactions": [{"materials": ["glass", "glass"], "restitution": 0.9, "friction": 0.3},
                         {"materials": ["glass", "wall"], "restitution": 0.9, "friction": 0.3}],
        "apparatus": {"type": kind, "params": params},
        "particles": particles or [],
    }
    if cells is not None:
        data["gas"] = {"cells": list(cells)}
    return data


def _error(data) -> str:
    with pytest.raises(CaseError) as ei:
        case = case_from_dict(data, "my.toml")
        build_gas_model(case)
        build_dem(case, BE)
    return str(ei.value)


# ------------------------------------------------------------------ open gas volume
# Why 1 % holds: fluid_fraction counts a cell whose 8 corners agree as all gas / all solid
# (exact), and samples every cut cell with 512 R3 points.  The cut cells hold the surface
# area x ~h of the volume (here 5-15 %), and the sampling error per cut cell is a few
# 1e-3 of the cell with alternating signs (a 24-cell cylinder is within 2e-4 overall,
# tests/test_geometry_voxelize.py), so the total error is ~1e-4 of the volume.  The one
# way to miss more is a solid thinner than a cell, which can pass between the corners of
# a cell without touching any: the grids below have cells thinner than the thinnest solid
# (the 3 mm Wurster tube wall: 2.5 mm cells; the 20 mm nozzle body: 5 mm cells), so a
# corner of every cell that meets a solid lies in it and the cell is sampled.
VOLUME_GRIDS = {
    "flat_bed": ({}, (30, 2, 50)),
    "top_spray": ({}, (60, 60, 100)),
    "top_spray_conical": ({"conical": True}, (60, 60, 100)),
    "wurster": ({"height": 0.25}, (60, 60, 100)),
    "spouted_bed": ({}, (40, 10, 120)),
    "bottom_spray": ({}, (58, 58, 100)),
    "rotor": ({}, (59, 59, 70)),
}


@pytest.mark.parametrize("label", sorted(VOLUME_GRIDS))
def test_voxelised_open_volume_matches_the_analytic_volume(label):
    kind = label.removesuffix("_conical")
    params, cells = VOLUME_GRIDS[label]
    case = case_from_dict(case_dict(kind, params, cells))
    model = build_gas_model(case)
    app = resolve_apparatus(case)
    voxel = float(model.open_fraction.sum()) * model.grid.cell_volume
    assert voxel == pytest.approx(app.open_volume, rel=1e-2)
    # nothing open outside the vessel's bounding box corners (the gas lies in the vessel)
    assert model.open_fraction.min() >= 0.0 and model.open_fraction.max() <= 1.0


def test_open_volumes_are_the_closed_forms():
    R, H = 0.15, 0.5
    assert build_apparatus("rotor").open_volume == pytest.approx(math.pi * 0.1475**2 * 0.35)
    top = build_apparatus("top_spray")
    assert top.open_volume == pytest.approx(math.pi * R * R * H - math.pi * 0.01**2 * (H - 0.32))
    w = build_apparatus("wurster")
    shell = math.pi * (0.0265**2 - 0.0235**2) * 0.15
    assert w.open_volume == pytest.approx(math.pi * 0.075**2 * 0.5 - shell, rel=1e-12)
    sp = build_apparatus("spouted_bed")
    a = 0.09
    assert sp.open_volume == pytest.approx(0.2 * 0.05 * 0.6 - a * a * math.tan(math.radians(60)) * 0.05)


# ------------------------------------------------------------------ inlet mass flows
FLOW_GRIDS = {
    "flat_bed": ({}, (30, 2, 25)),
    "top_spray": ({}, (20, 20, 25)),
    "wurster": ({}, (30, 30, 50)),
    "spouted_bed": ({}, (40, 10, 60)),
    "spouted_flat": ({"incline_angle": 0.0, "background_velocity": 1.0}, (40, 10, 60)),
    "bottom_spray": ({}, (58, 58, 50)),
    "rotor": ({}, (59, 59, 35)),
}


def _expected_rho_u_a(kind, app, rho):
    """rho U A (A analytic) per zone, from the seed operating point in the description."""
    d = app.description
    if kind == "flat_bed":
        return {"distributor": rho * d["velocity"] * d["width"] * d["depth"]}
    if kind == "top_spray":
        return {"distributor": rho * d["velocity"] * math.pi * (d["diameter"] / 2) ** 2}
    if kind == "wurster":
        rt, R = d["tube_diameter"] / 2, d["vessel_diameter"] / 2
        return {"wurster_zone": rho * 8.0 * math.pi * rt * rt,
                "annulus_zone": rho * 3.0 * math.pi * (R * R - rt * rt)}
    if kind == "spouted_bed":
        out = {"slot": rho * d["slot_velocity"] * d["slot_width"] * d["depth"]}
        if d["background_velocity"] > 0:
            side = rho * d["background_velocity"] * (d["width"] - d["slot_width"]) / 2 * d["depth"]
            out.update(background_left=side, background_right=side)
        return out
    if kind == "bottom_spray":                     # seed 003 table 2, case 1
        return {"zone1": 0.0099, "zone2": 0.0011, "zone3": 0.0094}
    if kind == "rotor":                            # 32 m/s through the 2 mm gap
        return {"gap": rho * 32.0 * math.pi * (0.1475**2 - 0.1455**2)}
    raise AssertionError(kind)


@pytest.mark.parametrize("label", sorted(FLOW_GRIDS))
def test_inlet_mass_flow_per_zone_is_rho_u_a(label):
    kind = "spouted_bed" if label == "spouted_flat" else label
    params, cells = FLOW_GRIDS[label]
    case = case_from_dict(case_dict(kind, params, cells))
    app = resolve_apparatus(case)
    solver = GasSolver(build_gas_model(case), BE)
    solver.step()
    flows = solver.boundary_mass_flows()
    expected = _expected_rho_u_a(kind, app, case.gas.density)
    configured = {b.name: b.mass_flow for b in app.gas_boundaries if b.type == "inlet"}
    assert set(configured) == set(expected)
    for name, mdot in expected.items():
        assert configured[name] == pytest.approx(mdot, rel=1e-12), name
        assert flows[name] == pytest.approx(mdot, rel=1e-6), name
    total_in = sum(expected.values()) + sum(j.mass_flow for j in app.jets)
    assert flows["outlet"] == pytest.approx(total_in, rel=1e-5)


def test_bottom_spray_zone_velocities_follow_seed_003():
    d = build_apparatus("bottom_spray", {"gas_density": 1.204}).description
    u1, u2, u3 = d["zone_velocities"]
    # zone 1 fast under the spray zone, zone 2 much slower, zone 3 a little faster than 2
    assert u1 > 5 * u2 and u2 < u3 < 1.5 * u2
    assert sum(d["zone_mass_flows"]) == pytest.approx(0.0204)


def test_jets_come_from_the_apparatus():
    case = case_from_dict(case_dict("wurster", {}, (30, 30, 50)))
    model = build_gas_model(case)
    jet = next(j for j in model.jets if j.name == "nozzle")
    # seed 000: nozzle gas 100 m/s; rho v pi d^2 / 4 with d = 2 mm
    assert jet.mass_flow == pytest.approx(1.204 * 100.0 * math.pi * 0.002**2 / 4, rel=1e-12)
    assert tuple(jet.direction) == (0.0, 0.0, 1.0)


# ------------------------------------------------------------------ rotor kinematics
def test_rotor_plate_surface_speed_is_2_pi_r_rpm_over_60():
    from granulab.dem.forces import wall_relative_velocity

    rpm = 100.0                                      # seed 001 §3.2
    case = case_from_dict(case_dict("rotor", {"rpm": rpm}, (30, 30, 20)))
    model, _, _ = build_dem(case, BE)
    walls = model.walls
    k = walls.names.index("rotor_plate")
    kin = np.ascontiguousarray(walls.kin)
    v0 = np.zeros((1, 3))
    for r, phi in [(0.02, 0.3), (0.1, 2.0), (0.1455, -1.0)]:
        p = np.array([r * math.cos(phi), r * math.sin(phi), 0.001])
        # a particle at rest touching the plate: its velocity relative to the plate is
        # minus the plate's surface velocity there
        rel = wall_relative_velocity(kin, k, p[0], p[1], p[2], v0, v0, 0, 0.001, 0.0, 0.0, 1.0)
        v_wall = -np.array(rel[:3])
        speed = 2 * math.pi * r * rpm / 60
        assert np.linalg.norm(v_wall) == pytest.approx(speed, rel=1e-12)
        assert v_wall[2] == 0.0
        assert abs(v_wall[:2] @ p[:2]) <= 1e-12 * speed * r
        assert np.cross(p, v_wall)[2] > 0                 # counter-clockwise about +z
        assert np.array(rel[3:]) == pytest.approx([0.0, 0.0, 2 * math.pi * rpm / 60])
    # the chamber wall stands still
    kc = walls.names.index("chamber")
    assert np.all(walls.kin[kc, :6] == 0.0)


def test_rotor_gas_floor_turns_with_the_plate():
    case = case_from_dict(case_dict("rotor", {"rpm": 100.0}, (30, 30, 20)))
    model = build_gas_model(case)
    g = model.grid
    N = g.n_padded
    wv = model.arrays.wall_velocity
    # ghost cell below interior cell (i, j, 0): padded (i+1, j+1, 0)
    omega = 2 * math.pi * 100.0 / 60
    for i, j in [(15, 15), (5, 12), (20, 3)]:
        ghost = ((i + 1) * g.padded_shape[1] + (j + 1)) * g.padded_shape[2] + 0
        x, y = g.centres(0)[i], g.centres(1)[j]
        if math.hypot(x, y) >= 0.1455:
            continue
        assert wv[0 * N + ghost] == pytest.approx(-omega * y, rel=1e-12)
        assert wv[1 * N + ghost] == pytest.approx(omega * x, rel=1e-12)


# ------------------------------------------------------------------ schema errors
def test_unknown_apparatus_type_lists_the_registry():
    data = case_dict("rotor")
    data["apparatus"]["type"] = "fluid_bed"
    msg = _error(data)
    assert "apparatus.type" in msg and "fluid_bed" in msg
    assert "allowed: bottom_spray, flat_bed, rotor, spouted_bed, stl_vessel, top_spray, wurster" in msg


def test_unknown_parameter_names_it_and_lists_parameters_with_defaults_and_units():
    data = case_dict("rotor")
    data["apparatus"]["params"] = {"rpmm": 120.0}
    msg = _error(data)
    assert "apparatus.params.rpmm" in msg
    for text in ("vessel_diameter = 0.295 [m]", "gap_width = 0.002 [m]", "gap_velocity = 32.0 [m/s]",
                 "rpm = 100.0 [1/min]", "wall_material = 'wall' [-]"):
        assert text in msg, text


@pytest.mark.parametrize("kind,params,words", [
    ("wurster", {"tube_diameter": 0.2}, ["tube_diameter", "vessel_diameter"]),
    ("rotor", {"gap_width": -0.002}, ["gap_width", "> 0"]),
    ("bottom_spray", {"zone_radii": [0.02, 0.01, 0.03]}, ["zone_radii", "increase"]),
    ("top_spray", {"conical": "yes"}, ["conical", "true or false"]),
    ("spouted_bed", {"background_velocity": 1.0}, ["background_velocity", "flat floor"]),
])
def test_out_of_range_parameters_name_the_parameter(kind, params, words):
    data = case_dict("rotor")
    data["apparatus"] = {"type": kind, "params": params}
    msg = _error(data)
    for w in words:
        assert w in msg, (w, msg)


def test_case_checks_against_the_apparatus():
    # the gas density must be the solver's
    data = case_dict("rotor", {"gas_density": 1.0}, (30, 30, 20))
    assert "apparatus.params.gas_density" in _error(data)
    # the distributor must be the domain's z- face when there is gas
    data = case_dict("rotor", {}, (30, 30, 20))
    data["domain"]["lo"][2] = -0.01
    msg = _error(data)
    assert "[domain]" in msg and "z exactly 0 .. 0.35 m" in msg
    # the wall material must exist and pair with every particle material
    data = case_dict("rotor", {"wall_material": "steel"})
    assert "apparatus.params.wall_material" in _error(data)


def test_gas_model_errors_about_apparatus_zones_name_the_zone():
    # 48 mm cells: no face-cell centre lies in zone 1 (5 <= r < 15 mm) of the distributor
    msg = _error(case_dict("bottom_spray", {}, (6, 6, 10)))
    assert "[apparatus]" in msg and "boundary 'zone1'" in msg and "refine gas.cells" in msg


def test_named_regions_insert_particles_and_unknown_names_list_the_regions():
    blk = {"material": "glass", "count": 200, "size": {"kind": "mono", "diameter": 0.004},
           "region": {"type": "named", "name": "bed"}}
    case = case_from_dict(case_dict("wurster", {}, None, [blk]))
    _, state, _ = build_dem(case, BE)
    x = np.asarray(state.x)
    app = resolve_apparatus(case)
    assert state.n == 200 and np.all(app.regions["bed"].contains(x))
    blk["region"]["name"] = "beds"
    msg = _error(case_dict("wurster", {}, None, [blk]))
    assert "particles.0.region.name" in msg and "annulus, bed, fountain, gap" in msg


def test_apparatus_round_trips_through_toml(tmp_path):
    case = case_from_dict(case_dict("bottom_spray", {"zone_mass_flows": [0.009, 0.001, 0.0085]}))
    p = tmp_path / "c.toml"
    p.write_text(dump_case(case))
    again = load_case(p)
    assert again.apparatus == case.apparatus
    assert resolve_apparatus(again).inlet_mass_flows() == {"zone1": 0.009, "zone2": 0.001,
                                                           "zone3": 0.0085}


def test_resolve_is_cached_per_case_and_rebuilt_on_change():
    case = case_from_dict(case_dict("rotor"))
    a = resolve_apparatus(case)
    assert resolve_apparatus(case) is a
    case.apparatus.params = {"rpm": 50.0}
    b = resolve_apparatus(case)
    assert b is not a and b.description["rpm"] == 50.0


# ------------------------------------------------------------------ STL vessel
def _prism(n: int, radius: float, height: float) -> np.ndarray:
    """Closed n-gon prism, outward normals: (T, 3, 3)."""
    ang = 2 * np.pi * np.arange(n) / n
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang)], axis=1)
    tris = []
    for k in range(n):
        a, b = ring[k], ring[(k + 1) % n]
        A0, B0, A1, B1 = [*a, 0.0], [*b, 0.0], [*a, height], [*b, height]
        tris += [[A0, B0, B1], [A0, B1, A1]]                      # side
        tris += [[[0, 0, 0], B0, A0], [[0, 0, height], A1, B1]]   # floor (down), lid (up)
    return np.array(tris, dtype=float)


def test_stl_vessel_volume_flow_and_inside_test(tmp_path):
    n, R, H = 48, 0.05, 0.12
    write_stl(tmp_path / "vessel.stl", _prism(n, R, H) * 1000.0)   # in mm
    area = 0.5 * n * R * R * math.sin(2 * math.pi / n)
    params = {"path": "vessel.stl", "scale": 0.001, "velocity": 0.8}
    data = case_dict("rotor")
    data["apparatus"] = {"type": "stl_vessel", "params": params}
    data["domain"] = {"lo": [-R, -R, 0.0], "hi": [R, R, H]}
    data["gas"] = {"cells": [32, 32, 40]}
    (tmp_path / "case.toml").write_text(dump_case(case_from_dict(data)))
    case = load_case(tmp_path / "case.toml")              # path relative to the case file
    app = resolve_apparatus(case)
    assert app.open_volume == pytest.approx(area * H, rel=1e-6)   # binary STL: float32
    model = build_gas_model(case)
    voxel = float(model.open_fraction.sum()) * model.grid.cell_volume
    assert voxel == pytest.approx(area * H, rel=1e-2)
    solver = GasSolver(model, BE)
    solver.step()
    assert solver.boundary_mass_flows()["distributor"] == pytest.approx(1.204 * 0.8 * area, rel=1e-6)
    dem, _, _ = build_dem(case, BE)
    assert dem.meshes is not None and "vessel" in dem.walls.names
    # ray parity agrees with the winding number
    mesh = TriangleMesh(_prism(n, R, H))
    pts = np.random.default_rng(3).uniform([-R, -R, -0.01], [R, R, H + 0.01], (4000, 3))
    assert np.array_equal(MeshRegion(mesh).contains(pts), mesh.contains(pts))


# ------------------------------------------------------------------ shipped cases
SMALL = sorted(CASES.glob("*/*_small.toml"))
SEED_LIKE = sorted(p for p in CASES.glob("*/*.toml")
                   if p.parent.name in APPARATUS and not p.name.endswith("_small.toml"))


def test_every_apparatus_ships_a_seed_like_and_a_small_case():
    for kind in BUILT_IN:
        files = [p.name for p in (CASES / kind).glob("*.toml")]
        assert any(f.endswith("_small.toml") for f in files), kind
        assert any(not f.endswith("_small.toml") for f in files), kind


@pytest.mark.parametrize("path", SMALL, ids=lambda p: p.stem)
def test_small_cases_build_and_run_a_few_steps(path, tmp_path):
    from granulab.simulation import Simulation

    case = load_case(path)
    assert case.apparatus is not None and case.apparatus.type == path.parent.name
    assert sum(p.count for p in case.particles) <= 3000
    case.output.vtk = case.output.hdf5 = case.output.report = False
    sim = Simulation(case, out_dir=tmp_path / "out", device="cpu")
    assert sim.gas is not None and sim.state.n == sum(p.count for p in case.particles)
    sim.run(until=5 * sim.dt)
    assert np.all(np.isfinite(np.asarray(sim.state.x)))


# name-checked only, the full-size build of the case they vary being tested (CI time):
# seed 003 cases 3 and 4 are case 2 with other distributor flows (a full-size build is a
# 200 000-particle fill and a 271 000-cell gas grid, 15-20 s); 004's 3 u_mf is its 2 u_mf
# with the other gas velocity (the same 100 000-particle fill; 13 s under CI load); seed
# 001 cases (b)-(e) are case (a) with other liquid values (the same bed, gas grid and wet
# subsystem; 3-6 s each).  tests/test_cli_run.py does the same in its shipped-case sweep.
FLOW_VARIANTS = {"xps_bottom_spray_case3", "xps_bottom_spray_case4", "borner_top_spray_3umf",
                 "grohn_rotor_wet_b_5vol", "grohn_rotor_wet_c_low_tension",
                 "grohn_rotor_wet_d_high_viscosity", "grohn_rotor_wet_e_coating"}


@pytest.mark.slow
@pytest.mark.parametrize("path", SEED_LIKE, ids=lambda p: p.stem)
def test_seed_like_cases_build(path, tmp_path):
    from granulab.preflight import check_case
    from granulab.simulation import Simulation

    case = load_case(path)
    assert case.apparatus is not None and case.apparatus.type == path.parent.name
    if path.stem in FLOW_VARIANTS:
        check_case(case)
        return
    sim = Simulation(case, out_dir=tmp_path / "out", device="cpu")
    assert sim.state.n == sum(p.count for p in case.particles)
    assert sim.gas is not None


def test_apparatus_reference_doc_is_current():
    # docs/apparatus.md is generated from the builders: regenerate it when they change
    from granulab.apparatus.reference import apparatus_reference_markdown

    doc = Path(__file__).resolve().parents[1] / "docs" / "apparatus.md"
    assert doc.read_text() == apparatus_reference_markdown()
