"""Rows of the report's statistics tables, from the dict of
:func:`granulab.analysis.run_analysis.analyze` (also printed by ``granulab analyze``)."""
from __future__ import annotations

import math


def _f(x, unit: str = "", digits: int = 4, scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{float(x) * scale:.{digits}g} {unit}".strip()


def spray_zone_rows(data: dict) -> list[tuple[str, str]]:
    """Seed 004 table 4 quantities of the spray zone."""
    z = data.get("spray_zone")
    if not z:
        return []
    zone = z.get("zone") or {}
    rows = [("spray zone", f"{zone.get('mode', '?')} section, volume "
                           f"{_f(zone.get('volume'), 'L', scale=1e3)}, length {_f(zone.get('length'), 'mm', scale=1e3)}"),
            ("observed time", _f(z.get("duration"), "s")),
            ("completed passes", str(z.get("n_passes", 0)))]
    if z.get("n_passes"):
        rows += [
            ("mean residence time per pass τ_α", _f(z.get("tau_alpha_mean"), "s")),
            ("max residence time τ_α,max", _f(z.get("tau_alpha_max"), "s")),
            ("re-circulation time (N_p / pass rate)", _f(z.get("recirculation_time_from_rate"), "s")),
            ("mean time between entries (observed)", _f(z.get("recirculation_time_mean"), "s")),
            ("mean drying-zone time τ_1−α (N_p / rate − τ_α)", _f(z.get("drying_time_from_rate"), "s")),
            ("passes per particle per second", _f(z.get("passes_per_particle_per_second"), "1/s")),
            ("fraction of particles in the zone (τ_α rate / N_p)", _f(z.get("spray_zone_fraction"))),
            ("mean crossing length l_α", _f(z.get("l_alpha_mean"), "mm", scale=1e3)),
            ("max crossing length l_α,max", _f(z.get("l_alpha_max"), "mm", scale=1e3)),
            ("Weibull a (scale), b (shape) of τ_α (004 eq (18))",
             f"{_f(z.get('weibull_a'), 's')}, {_f(z.get('weibull_b'))}"),
        ]
    rows += [
        ("mean solid volume fraction in the zone", _f(z.get("solid_fraction_mean"))),
        ("mean particles in the zone", _f(z.get("particles_in_zone_mean"))),
        ("mean particle velocity in the zone v̄_α", _f(z.get("velocity_mean"), "m/s")),
        ("max particle velocity in the zone v_α,max", _f(z.get("velocity_max"), "m/s")),
        ("mean particle velocity outside the zone v̄_1−α", _f(z.get("velocity_outside_mean"), "m/s")),
    ]
    io = z.get("inside_outside")
    if io:
        for where in ("inside", "outside"):
            c = io[where]
            rows.append((f"{where} the zone (000): fraction, speed, spin, collision frequency",
                         f"{_f(c.get('fraction_of_particles'))}, {_f(c.get('mean_speed'), 'm/s')}, "
                         f"{_f(c.get('mean_angular_speed'), 'rad/s')}, {_f(c.get('collision_frequency'), '1/s')}"))
    acc = data.get("accumulated")
    if acc and acc.get("times"):
        rows.append(("never in the zone at the end (passive scalar, 002)",
                     _f(acc["fraction_never_entered"][-1] if acc["fraction_never_entered"] else None)))
        rows.append(("mean accumulated zone time at the end", _f(acc["mean"][-1], "s")))
    liq = data.get("liquid")
    if liq:
        rows.append(("liquid sprayed / on particles / overspray",
                     f"{_f(liq.get('sprayed'), 'g', scale=1e3)} / {_f(liq.get('on_particles'), 'g', scale=1e3)} / "
                     f"{_f(liq.get('overspray'), 'g', scale=1e3)}"))
    return rows


def collision_rows(data: dict) -> list[tuple[str, str]]:
    """Compartments (counts, speeds, collision frequency 002 §4.1.3, transfers) and
    collision rates."""
    rows = []
    comp = data.get("compartments")
    if comp:
        names = comp["names"]
        tr = comp["transfers_per_s"]
        for i, n in enumerate(names):
            c = comp["compartments"][n]
            if not c.get("mean_particles"):
                continue
            out = ", ".join(f"→ {names[j]} {tr[i][j]:.4g}/s" for j in range(len(names)) if j != i and tr[i][j])
            rows.append((f"compartment {n}",
                         f"{_f(c['mean_particles'])} particles, mean speed {_f(c['mean_speed'], 'm/s')}, "
                         f"collisions {_f(c['collisions'])}, frequency {_f(c['collision_frequency'], '1/s')}"
                         + (f"; transfers {out}" if out else "")))
    col = data.get("collisions")
    if col:
        rows.append(("particle–particle collisions (run)", _f(col.get("pp_collisions"))))
        rows.append(("collisions per particle per second", _f(col.get("pp_rate_per_particle"), "1/s")))
        walls = {k: v for k, v in (col.get("wall_impacts") or {}).items() if v}
        if walls:
            rows.append(("wall impacts (run)", ", ".join(f"{k} {v:.0f}" for k, v in walls.items())))
    con = data.get("contacts")
    if con:
        for name, d in con["partner_types"].items():
            if not d.get("impacts") and not d.get("mean_contacts"):
                continue
            rows.append((f"{name} contacts (001 table 6)",
                         f"impact velocity {_f(d.get('mean_impact_velocity'), 'm/s')}, "
                         f"F_n {_f(d.get('mean_normal_force'), 'N')}, F_t {_f(d.get('mean_tangential_force'), 'N')}, "
                         f"{_f(d.get('impacts_per_particle_per_s'), '1/s')} per particle, "
                         f"{_f(d.get('mean_contacts'))} at an instant"))
        rows.append(("mean simultaneous contact partners (001 table 5)", _f(con.get("mean_partners"))))
    wet = data.get("wet_contacts")
    if wet:
        for kind, name in (("pp", "particle–particle"), ("pw", "particle–wall")):
            w = wet[kind]
            rows.append((f"wet {name} contacts: film touch to rupture (001 tables 5–6)",
                         f"{_f(w.get('contacts'))} in {_f(wet['t_to'] - wet['t_from'], 's')}, "
                         f"{_f(w.get('contact_rate_per_particle'), '1/s')} per particle, impact velocity "
                         f"{_f(w.get('mean_impact_velocity'), 'm/s')}, bridge F_n {_f(w.get('mean_normal_force'), 'N')}, "
                         f"F_t {_f(w.get('mean_tangential_force'), 'N')}, lifetime {_f(w.get('mean_lifetime'), 's')}, "
                         f"{_f(w.get('bridges_mean'))} intact, {_f(w.get('capped_ruptures'))} ruptured at the cap"))
        bp = wet.get("by_partner") or {}
        for kind, name in (("pp", "P–P"), ("wall", "P–W"), ("rotor", "P–R")):
            w = bp.get(kind)
            if not w or not (w.get("contacts") or w.get("engaged_mean")):
                continue
            rows.append((f"wet contacts {name}, contact plus bridge force (001 table 6)",
                         f"contact velocity {_f(w.get('mean_contact_velocity'), 'm/s')}, "
                         f"F_n {_f(w.get('mean_normal_force'), 'N')}, F_t {_f(w.get('mean_tangential_force'), 'N')}, "
                         f"{_f(w.get('engaged_mean'))} engaged at an instant"))
        if bp:
            rows.append(("wet contact rate per particle, partners in contact (001 table 5)",
                         f"{_f(bp.get('contact_rate_per_particle'), '1/s')}, {_f(bp.get('mean_partners_in_contact'))}"))
        for name, f in (wet.get("wall_films") or {}).items():
            if isinstance(f, dict) and f.get("film_mass"):
                rows.append((f"wall film on {name} (001 eqs (20)–(21))",
                             f"{_f(f.get('film_mass'), 'kg')} on {_f(f.get('wetted_area'), 'm²')}"))
    dr = data.get("droplets")
    if dr:
        rows.append(("droplets removed: on particles / walls / lost",
                     f"{dr.get('on_particles')} / {dr.get('on_walls')} / {dr.get('lost')}"))
        rows.append(("overspray ratio (004 §3)", _f(dr.get("overspray_ratio"))))
        rows.append(("mean droplet existence time", _f(dr.get("existence_time_mean"), "s")))
    flow = data.get("flow")
    if flow and flow.get("PRN") is not None:
        rows.append(("PRN (revolutions about the axis per s), RMP (001 Table 4)",
                     f"{_f(flow['PRN'], '1/s')}, {_f(100 * flow['RMP'], '%')}"))
    vel = data.get("velocity")
    if vel:
        g = vel["gumbel"]
        rows.append(("particle speed: mean, Gumbel μ, β (000)",
                     f"{_f(vel['mean'], 'm/s')}, {_f(g['mu'], 'm/s')}, {_f(g['beta'], 'm/s')}"))
    return rows
