"""``granulab analyze DIR``: the statistics of a finished (or running) results directory.

Reads ``results.h5`` (the ``spray_passes`` and ``droplets`` event tables, the particle
snapshots, the ``dem`` series, the compartment summary of the online probe) and returns
one JSON-ready dict; :func:`write_analysis` stores it as ``analysis.json`` (atomic) and
the report shows it.  Sections:

* ``spray_zone``: seed 004 table 4 -- mean / max residence time per pass, re-circulation
  and drying-zone time, mean solid volume fraction, mean / max crossing length, mean /
  max particle velocity in the zone and mean speed outside it (v_(1-alpha)), Weibull
  (a, b) of the residence times (004 eq (18)); plus the distributions (q0 of tau and l)
  for the figures;
* ``accumulated``: the passive-scalar residence time of seed 002 (per snapshot: the
  fraction of particles that never entered, mean and CoV of the accumulated time);
* ``compartments``: counts, transfers per second and collision frequencies (002 §4.1.3);
* ``collisions``: particle-particle collision rate per particle and per wall impacts;
* ``contacts``: seed 001 tables 5-6 -- per partner type (particle-particle, -wall,
  -rotor) mean contact forces, impact velocity and rate; simultaneous contact partners;
* ``droplets``: existence-time distribution and overspray ratio (004 Fig. 12), and the
  wall film per wall and wall cell (001 Fig. 1b; cells of one gas-cell edge);
* ``velocity``: Gumbel fit of the particle speed (seed 000);
* ``flow`` (axisymmetric apparatus): time-averaged poloidal maps of solid fraction and
  tangential / radial / axial velocity and spin, PRN and RMP (seed 001).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..io import ANALYSIS_FILE, RESULTS_FILE_NAME, atomic_write_text
from .fits import gumbel_fit, number_density, weibull_pdf
from .residence import (PASS_TABLE_KEYS, batch_standard_errors, crossing_lengths, pass_statistics,
                        residence_times)



def _clean(obj):
    """NaN/inf -> None and NumPy scalars/arrays -> Python, recursively (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _series_window(series: dict, col: str, t_from: float, t_to: float = math.inf) -> np.ndarray:
    """The finite values of column ``col`` at times in [t_from, t_to] (empty if absent)."""
    if col not in series:
        return np.zeros(0)
    t, y = np.asarray(series["time"]), np.asarray(series[col], dtype=float)
    return y[(t >= t_from) & (t <= t_to) & np.isfinite(y)]


def _series_mean(series: dict, col: str, t_from: float, t_to: float = math.inf) -> float:
    y = _series_window(series, col, t_from, t_to)
    return float(np.mean(y)) if y.size else math.nan


def _series_max(series: dict, col: str, t_from: float = -math.inf, t_to: float = math.inf) -> float:
    y = _series_window(series, col, t_from, t_to)
    return float(np.max(y)) if y.size else math.nan


def outside_zone_speed(series: dict, t_from: float, t_to: float = math.inf) -> float:
    """Mean particle speed outside the spray zone, 004 table 4's "mean particle velocity in
    the fluidised bed v_(1-alpha)" [m/s], from the stats rows in [t_from, t_to]: per row
    ``(N <|v|> - k <|v|>_zone) / (N - k)`` (N ``particles``, ``mean_speed``; k
    ``spray_zone_particles``, ``spray_zone_mean_speed``), averaged over the rows."""
    need = ("time", "particles", "mean_speed", "spray_zone_particles", "spray_zone_mean_speed")
    if any(c not in series for c in need):
        return math.nan
    t = np.asarray(series["time"], float)
    n, vm = np.asarray(series["particles"], float), np.asarray(series["mean_speed"], float)
    k, vz = np.asarray(series["spray_zone_particles"], float), np.asarray(series["spray_zone_mean_speed"], float)
    with np.errstate(invalid="ignore", divide="ignore"):
        v_out = (n * vm - np.where(k > 0, k * vz, 0.0)) / (n - k)
    sel = (t >= t_from) & (t <= t_to) & (n > k) & np.isfinite(v_out)
    return float(np.mean(v_out[sel])) if sel.any() else math.nan


def window_passes(passes: dict, t_from: float, t_to: float) -> dict:
    """The passes of a pass table that enter at or after ``t_from`` and leave at or before
    ``t_to`` [s] (the pass-table keys only)."""
    if not len(passes.get("pid", ())):
        return {}
    t_in, t_out = np.asarray(passes["t_in"], float), np.asarray(passes["t_out"], float)
    sel = (t_in >= t_from) & (t_out <= t_to)
    return {k: np.asarray(passes[k])[sel] for k in PASS_TABLE_KEYS}


def spray_zone_statistics(passes: dict, series: dict, t0: float, t1: float,
                          n_particles: int, bins: int = 30) -> dict:
    """Seed 004 table 4 from the pass table and the stats series over the window [t0, t1]
    [s]: the passes entering and leaving within it, the stats rows within it."""
    duration = max(t1 - t0, 1e-300)
    out: dict = {"duration": duration, "t_from": t0, "t_to": t1, "n_particles": int(n_particles)}
    passes = window_passes(passes, t0, t1)
    if len(passes.get("pid", ())):
        out.update(pass_statistics(passes, duration, max(n_particles, 1)))
        out.update(batch_standard_errors(passes, t0, t1, max(n_particles, 1)))
        tau, length = residence_times(passes), crossing_lengths(passes)
        c, q = number_density(tau, bins=bins)
        out["tau_distribution"] = {"centres": c, "q0": q}
        c, q = number_density(length, bins=bins)
        out["l_distribution"] = {"centres": c, "q0": q}
        if math.isfinite(out.get("weibull_a", math.nan)):
            out["weibull_curve"] = {"t": out["tau_distribution"]["centres"],
                                    "pdf": weibull_pdf(np.asarray(out["tau_distribution"]["centres"]),
                                                       out["weibull_a"], out["weibull_b"])}
    else:
        out["n_passes"] = 0
    out["solid_fraction_mean"] = _series_mean(series, "spray_zone_solid_fraction", t0, t1)
    out["particles_in_zone_mean"] = _series_mean(series, "spray_zone_particles", t0, t1)
    out["velocity_mean"] = _series_mean(series, "spray_zone_mean_speed", t0, t1)
    out["velocity_max"] = _series_max(series, "spray_zone_max_speed", t0, t1)
    out["velocity_outside_mean"] = outside_zone_speed(series, t0, t1)
    return out


def accumulated_statistics(times, zone_times: list) -> dict:
    """Per snapshot: fraction never in the zone, mean [s], CoV [-] of accumulated time."""
    never, mean, cov = [], [], []
    for z in zone_times:
        z = np.asarray(z, dtype=float)
        if z.size == 0:
            never.append(math.nan), mean.append(math.nan), cov.append(math.nan)
            continue
        m = float(z.mean())
        never.append(float(np.mean(z == 0.0)))
        mean.append(m)
        cov.append(float(z.std() / m) if m > 0 else math.nan)
    return {"times": list(map(float, times)), "fraction_never_entered": never,
            "mean": mean, "cov": cov}


def wall_film_cells(events: dict, wall_names: list[str], cell: float) -> dict:
    """Liquid deposited by droplets on the walls, per wall and per wall cell (seed 001
    Fig. 1b: the wall film is held per wall cell): the deposit points of the droplets
    removed on a wall (fate 1) binned into cubes of edge ``cell`` [m] on a grid anchored
    at the origin.  Returns {wall name: {"mass": kg, "droplets": n, "cells": [[x, y, z,
    droplets], ...]}} (cell centres [m], non-empty cells only, most loaded first)."""
    fate = np.asarray(events["fate"])
    wall = np.asarray(events["wall"])
    x = np.asarray(events["x"], float).reshape(-1, 3)
    out = {}
    for w in np.unique(wall[(fate == 1) & (wall >= 0)]):
        sel = (fate == 1) & (wall == w)
        idx = np.floor(x[sel] / cell).astype(np.int64)
        keys, counts = np.unique(idx, axis=0, return_counts=True)
        order = np.argsort(-counts)
        name = wall_names[int(w)] if int(w) < len(wall_names) else str(int(w))
        out[name] = {"droplets": int(sel.sum()),
                     "cells": [[*((keys[k] + 0.5) * cell).tolist(), int(counts[k])] for k in order]}
    return out


def droplet_statistics(events: dict, bins: int = 30) -> dict:
    """Existence times t_removed - t_born of removed droplets and their fates (004 Fig. 12)."""
    t = np.asarray(events["t_removed"], float) - np.asarray(events["t_born"], float)
    fate = np.asarray(events["fate"])
    out = {"removed": int(t.size), "on_particles": int(np.sum(fate == 0)),
           "on_walls": int(np.sum(fate == 1)), "lost": int(np.sum(fate == 2))}
    if t.size:
        out["existence_time_mean"] = float(t.mean())
        srt = np.sort(t)
        out["existence_time_cdf"] = {"t": srt[:: max(1, srt.size // 200)],
                                     "Q0": (np.arange(srt.size)[:: max(1, srt.size // 200)] + 1) / srt.size}
        out["existence_time_on_particles_mean"] = float(t[fate == 0].mean()) if np.any(fate == 0) else math.nan
    return out


AXISYMMETRIC = ("top_spray", "wurster", "bottom_spray", "rotor")


def _flow_maps(res, snaps) -> dict | None:
    """Poloidal (r, z) ring-cell maps averaged over the second half, and PRN / RMP over the
    whole run (seed 001 Figs 3, 5-7, Table 4), for an axisymmetric apparatus (axis z
    through the origin).  Ring cells over the particles' extent, >= 2 diameters, at most 20 x 40."""
    from .motion import rotation_number_and_radial_movement, time_average_poloidal

    try:
        app = res.case.apparatus
    except Exception:  # noqa: BLE001 - no case: no maps
        return None
    if app is None or app.type not in AXISYMMETRIC or len(snaps) < 3:
        return None
    times = res.times("particles")
    t_from = res.default_t_from("particles")
    late = [s for s, t in zip(snaps, times) if t >= t_from - 1e-12]
    x_all = np.concatenate([s["x"] for s in late])
    r_max = float(np.max(np.hypot(x_all[:, 0], x_all[:, 1]))) * 1.0001
    z_lo, z_hi = float(x_all[:, 2].min()), float(x_all[:, 2].max()) * 1.0001
    # centre binning needs cells of >= 2 particle diameters (else the solid fraction of a
    # cell jumps with each particle centre): at most 20 x 40 cells
    d2 = 4.0 * float(np.mean(late[-1]["radius"]))
    nr = max(2, min(20, int(r_max / d2)))
    nz = max(2, min(40, int((z_hi - z_lo) / d2)))
    r_edges, z_edges = np.linspace(0.0, r_max, nr + 1), np.linspace(z_lo, z_hi, nz + 1)
    axis_p, axis_d = np.zeros(3), np.array([0.0, 0.0, 1.0])
    maps = time_average_poloidal([(s["x"], s["v"], s["radius"], s["w"]) for s in late],
                                 axis_p, axis_d, r_edges, z_edges)
    out = {"t_from": t_from, "snapshots": len(late),
           "maps": {k: maps[k] for k in ("solid_fraction", "u_theta", "u_r", "u_z", "u_poloidal", "omega")
                    if k in maps},
           "r_edges": r_edges, "z_edges": z_edges}
    same = all(len(s["pid"]) == len(snaps[0]["pid"]) and np.array_equal(np.sort(s["pid"]), np.sort(snaps[0]["pid"]))
               for s in snaps)
    if same:
        traj = np.stack([s["x"][np.argsort(s["pid"])] for s in snaps])
        prn, rmp = rotation_number_and_radial_movement(np.asarray(times), traj, axis_p, axis_d)
        out["PRN"], out["RMP"] = float(prn), float(rmp)
    return out


def analyze(results_dir: str | Path) -> dict:
    """All sections (module docstring) for one results directory."""
    from ..results import Results

    res = Results(results_dir)
    out: dict = {"results": str(Path(results_dir).resolve())}
    if not res.has_hdf5:
        out["note"] = "no results.h5 (output.hdf5 = false): nothing to analyse"
        return out
    series = res.series_arrays("dem")
    times = np.asarray(series.get("time", np.zeros(0)))
    t0 = float(times[0]) if times.size else 0.0
    t1 = float(times[-1]) if times.size else 0.0
    n_particles = int(series["particles"][-1]) if "particles" in series and len(series["particles"]) else 0
    events = res.events_names()
    if "spray_passes" in events or "spray_zone_particles" in series:
        passes = res.events("spray_passes") if "spray_passes" in events else {}
        out["spray_zone"] = spray_zone_statistics(passes, series, t0, t1, n_particles)
        out["spray_zone"]["zone"] = res.attr_json("spray_zone")
        zp = res.attr_json("spray_zone_summary")
        if zp is not None:  # inside vs outside the zone (seed 000 Wurster / top-spray table)
            out["spray_zone"]["inside_outside"] = {
                "inside": zp["compartments"]["spray_zone"], "outside": zp["compartments"]["outside"],
                "impact_speed_edges": zp["impact_speed_edges"]}
    if res.has_snapshots("particles"):
        snaps = [res.particles(k) for k in range(len(res.times("particles")))]
        if snaps and "residence" in snaps[0]:
            out["accumulated"] = accumulated_statistics(
                res.times("particles"), [s["residence"][:, 0] for s in snaps])
        t_from = res.default_t_from("particles")
        sel = [s for s, t in zip(snaps, res.times("particles")) if t >= t_from - 1e-12]
        speeds = np.concatenate([np.linalg.norm(s["v"], axis=1) for s in sel]) if sel else np.zeros(0)
        if speeds.size >= 10 and np.ptp(speeds) > 0:
            fit = gumbel_fit(speeds)
            out["velocity"] = {"samples": int(speeds.size), "mean": float(speeds.mean()),
                               "gumbel": fit._asdict(), "t_from": t_from}
        flow = _flow_maps(res, snaps)
        if flow is not None:
            out["flow"] = flow
    comp = res.attr_json("compartment_summary")
    if comp is not None:
        out["compartments"] = comp
    contact = res.attr_json("contact_summary")
    if contact is not None:
        out["contacts"] = contact
    if "collisions" in series and times.size >= 2 and n_particles:
        coll = np.asarray(series["collisions"], float)
        dt_total = t1 - t0
        out["collisions"] = {
            "pp_collisions": float((coll[-1] - coll[0]) / 2.0),
            "pp_rate_per_particle": float((coll[-1] - coll[0]) / (n_particles * dt_total)) if dt_total > 0 else math.nan,
            "wall_impacts": {k[len("wall_impacts["):-1]: float(series[k][-1] - series[k][0])
                             for k in series if k.startswith("wall_impacts[")},
        }
    if "droplets" in events:
        ev = res.events("droplets")
        out["droplets"] = droplet_statistics(ev)
        g = res.case.gas
        cell = (min((h - l) / n for l, h, n in zip(res.case.domain.lo, res.case.domain.hi, g.cells))
                if g is not None else 0.01)
        out["droplets"]["wall_film"] = wall_film_cells(ev, res.attr_json("wall_names") or [], cell)
        out["droplets"]["wall_film_cell"] = cell
        if "liquid_sprayed" in series:
            sprayed, on_p = float(series["liquid_sprayed"][-1]), float(series["liquid_on_particles"][-1])
            out["droplets"]["overspray_ratio"] = 1.0 - on_p / sprayed if sprayed > 0 else math.nan
    from .wet import wet_statistics

    t_wet = res.default_t_from("particles") if res.has_snapshots("particles") else None
    wet = wet_statistics(series, n_particles, t_wet)
    if wet is not None:
        out["wet_contacts"] = wet
    for k in ("liquid_sprayed", "liquid_on_particles", "liquid_overspray", "liquid_on_walls",
              "liquid_airborne", "liquid_lost"):
        if k in series and len(series[k]):
            out.setdefault("liquid", {})[k[len("liquid_"):]] = float(series[k][-1])
    return _clean(out)


def write_analysis(results_dir: str | Path) -> tuple[Path, dict]:
    """Run :func:`analyze` and write ``analysis.json`` atomically; returns (path, dict)."""
    data = analyze(results_dir)
    path = Path(results_dir) / ANALYSIS_FILE
    atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False))
    return path, data


_LAST: dict[tuple, dict] = {}


def load_or_analyze(results) -> dict:
    """The statistics of ``results`` (a :class:`~granulab.results.Results`): its
    ``analysis.json`` when present, else computed by :func:`analyze` (not written).  The
    last answer is kept for the same unchanged file, so that the report and its figures
    read or compute it once."""
    f = results.dir / ANALYSIS_FILE
    src = f if f.is_file() else results.dir / RESULTS_FILE_NAME
    key = (str(results.dir.resolve()), str(src), src.stat().st_mtime_ns if src.exists() else 0)
    if key not in _LAST:
        _LAST.clear()
        _LAST[key] = json.loads(f.read_text()) if src == f else analyze(results.dir)
    return _LAST[key]
