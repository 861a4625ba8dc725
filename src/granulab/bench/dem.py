"""``granulab bench dem``: a dense settling bed, Hertz + Mindlin history + constant-torque
rolling friction, in a box; prints particle-steps/s and memory per particle.

With ``vs_liggghts`` the identical case (same particles, positions, materials, dt, skin,
walls) is written as a LIGGGHTS 3.8.0 input and run on the same number of cores with MPI
and a balanced processor grid (:mod:`granulab.bench.liggghts`).
"""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from ..backend import get_backend
from ..dem.contact.registry import N_HERTZ, R_CDT, T_MINDLIN
from ..dem.materials import Interaction, Material, pair_table
from ..dem.solver import DEMModel, DEMSolver
from ..dem.walls import Wall, WallSet
from ..geometry.primitives import Box


@dataclass
class BedSpec:
    """The benchmark bed: glass-like beads (soft modulus, as DEM practice for beds)."""

    diameter: float = 2e-3       # m
    density: float = 2500.0      # kg/m^3
    youngs_modulus: float = 5e6  # Pa
    poisson_ratio: float = 0.3
    restitution: float = 0.9
    friction: float = 0.5
    rolling_friction: float = 0.1
    dt: float = 1e-5             # s (>= 20 steps per contact at 1 m/s)
    skin_factor: float = 0.1     # skin = 0.1 d (LIGGGHTS: neighbor 0.2e-3 bin)
    columns: int = 0             # bed footprint (0: ~sqrt(N/25), at least 30: a ~25-layer bed)
    spacing: float = 1.001       # lattice spacing / d: touching columns, in contact after ~60 steps


def bed_positions(n: int, spec: BedSpec, rng: np.random.Generator):
    """Close-packed (FCC, ABC-stacked triangular layers) bed at centre distance
    ``spacing * d``: 12 neighbours within the skin, the contacts of a dense bed once
    gravity closes the gaps.  Returns (positions (n,3), box lo, hi)."""
    d = spec.diameter
    a = spec.spacing * d
    nx = spec.columns or max(30, int(math.sqrt(n / 25.0)))
    ny = max(1, int(round(nx * 2 / math.sqrt(3))))
    per_layer = nx * ny
    layers = math.ceil(n / per_layer)
    k = np.arange(n)
    ix, iy, iz = k % nx, (k // nx) % ny, k // per_layer
    shift = iz % 3  # ABC stacking offsets of the triangular layers
    x = (ix + 0.5 * (iy % 2) + 0.5 * (shift == 1) + 0.5) * a
    y = (iy * math.sqrt(3) / 2 + (shift == 1) * math.sqrt(3) / 6 + (shift == 2) * math.sqrt(3) / 3) * a + 0.5 * a
    z = iz * math.sqrt(2.0 / 3.0) * a + 0.5 * a
    pos = np.stack([x, y, z], axis=1)
    pos += rng.uniform(-0.25, 0.25, (n, 3)) * (a - d)  # break the symmetry, never overlap
    lo = np.zeros(3)
    hi = np.array([(nx + 1.5) * a, (ny * math.sqrt(3) / 2 + 1.5) * a,
                   (layers * math.sqrt(2.0 / 3.0) + 2) * a + d])
    return pos, lo, hi


def make_bed(n: int, spec: BedSpec, device: str = "auto", threads: int | None = None, seed: int = 1):
    """Build the benchmark model, state and solver (also used by tests)."""
    from ..backend.device import prefer_threading_layer

    prefer_threading_layer(n)
    be = get_backend(device, threads)
    rng = np.random.default_rng(seed)
    pos, lo, hi = bed_positions(n, spec, rng)
    mats = [Material("glass", spec.density, spec.youngs_modulus, spec.poisson_ratio),
            Material("steel", 7800.0, spec.youngs_modulus, spec.poisson_ratio)]
    it = Interaction(spec.restitution, spec.friction, spec.rolling_friction)
    pp = pair_table(mats, {(0, 0): it, (0, 1): it})
    walls = WallSet([Wall("box", Box(lo, hi, side="inside"), 1)])
    margin = spec.diameter
    model = DEMModel(mats, pp, (N_HERTZ, T_MINDLIN, R_CDT), walls, lo - margin, hi + margin,
                     skin=spec.skin_factor * spec.diameter)
    state = model.state(be, n)
    state.set_particles(pos, np.full(n, 0.5 * spec.diameter), spec.density)
    return model, state, DEMSolver(model, be), (pos, lo, hi)


def run_dem_benchmark(particles: int, steps: int, device: str = "auto", threads: int | None = None,
                      vs_liggghts: bool = False, spec: BedSpec | None = None,
                      warmup: int = 20) -> dict:
    """Time ``steps`` steps of the settling bed; returns the JSON-ready dict."""
    spec = spec or BedSpec()
    model, state, solver, _ = make_bed(particles, spec, device, threads)
    be = solver.be
    t0 = time.perf_counter()
    for _ in range(warmup):  # compiles the kernels (cached afterwards)
        solver.step(state, spec.dt)
    be.synchronize()
    t_compile = time.perf_counter() - t0
    rebuilds0 = state.contacts.rebuilds
    skipped0 = state.contacts.checks_skipped
    t0 = time.perf_counter()
    for _ in range(steps):
        solver.step(state, spec.dt)
    be.synchronize()
    el = time.perf_counter() - t0
    res = {
        "benchmark": "dem_settling_bed",
        "particles": particles,
        "steps": steps,
        **be.describe(),
        "dt": spec.dt,
        "model": "hertz+mindlin(history)+rolling(constant_torque)",
        "seconds": el,
        "particle_steps_per_s": particles * steps / el,
        "bytes_per_particle": state.nbytes() / particles,
        "neighbor_pairs_per_particle": state.contacts.pairs / particles,
        # coordination number: touching partners per particle (each pair counts for both)
        "contacts_per_particle": 2.0 * float(be.xp.count_nonzero(state.contacts.touch)) / particles,
        "rebuilds": state.contacts.rebuilds - rebuilds0,
        # skin checks the host skipped on the bound (GPU default; DEMSolver.needs_rebuild)
        "rebuild_checks_skipped": state.contacts.checks_skipped - skipped0,
        "rebuild_check_every": solver.check_every,
        "warmup_seconds": t_compile,
    }
    if vs_liggghts:
        res.update(run_liggghts_bed(particles, steps, spec, be.threads))
        if res.get("liggghts_particle_steps_per_s"):
            res["ratio"] = res["particle_steps_per_s"] / res["liggghts_particle_steps_per_s"]
    return res


def run_liggghts_bed(n: int, steps: int, spec: BedSpec, procs: int, seed: int = 1) -> dict:
    """Run the identical bed (same seed -> same positions as :func:`make_bed`) in
    LIGGGHTS on ``procs`` MPI ranks with a balanced processor grid; returns its dict
    (``liggghts_particle_steps_per_s``, ... or ``error``)."""
    from . import liggghts

    if liggghts.liggghts_available() is None:
        return {"error": "LIGGGHTS not installed (apt-get install liggghts)"}
    pos, lo, hi = bed_positions(n, spec, np.random.default_rng(seed))
    grid = liggghts.choose_processor_grid(procs, lo, hi, pos,
                                          ghost_width=spec.diameter * (1 + spec.skin_factor))
    with tempfile.TemporaryDirectory(prefix="granulab-liggghts-") as wd:
        liggghts.write_liggghts_input(
            wd, pos, np.full(n, 0.5 * spec.diameter), spec.density, spec.youngs_modulus,
            spec.poisson_ratio, spec.restitution, spec.friction, spec.rolling_friction,
            lo, hi, spec.dt, steps, spec.skin_factor * spec.diameter, (0.0, 0.0, -9.81), grid)
        out = liggghts.run_liggghts(wd, procs, timeout_s=3600)
    out = dict(out or {})
    out["liggghts_processor_grid"] = list(grid)
    out["liggghts_steps"] = steps
    return out
