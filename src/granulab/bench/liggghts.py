"""The LIGGGHTS side of ``granulab bench dem --vs-liggghts``.

granulab and LIGGGHTS 3.8.0 (LIGGGHTS-PUBLIC, the Debian/Ubuntu package ``liggghts``)
run the *same* dense settling bed -- the same particles (positions, radii, density,
optional velocities), the same box walls, contact laws, material values, time step,
skin and number of steps, on the same number of cores -- and the benchmark reports
particle-steps per second of each.  This module writes the LIGGGHTS case, picks its
MPI processor grid, runs it and parses its log.

Configuration given to LIGGGHTS (what an expert user would choose for speed, with the
physics held identical to granulab's case):

* ``units si``, ``atom_style granular``, ``atom_modify map array`` (fastest ID lookup),
  spatial atom sorting left at its default (every 1000 steps, on by default), which is
  the counterpart of granulab's periodic re-sort by cell.
* ``boundary f f f`` with the simulation box equal to the wall box: the MPI domain
  decomposition then covers only the apparatus, not empty shrink-wrapped margins.
* Walls: six ``fix wall/gran ... primitive type 1 xplane|yplane|zplane`` analytic
  planes (cheaper than a triangle mesh of the box; the same contact models as the
  particle pairs, including rolling friction, so walls cost and act the same as in
  granulab's analytic box walls).
* ``pair_style gran model hertz tangential history rolling_friction cdt`` and
  ``pair_coeff * *``: Hertz normal spring with restitution-based viscous damping,
  Mindlin tangential spring with history and Coulomb limit, constant directional
  torque rolling friction.  Material values via ``fix property/global``
  (youngsModulus, poissonsRatio, coefficientRestitution, coefficientFriction,
  coefficientRollingFriction), one atom type shared by particles and walls.
  Model keywords are left at the 3.8.0 defaults (``tangential_damping on``,
  ``limitForce off``).  The two codes map e to the damping coefficient differently
  (LIGGGHTS: ``gamma_n = -2 sqrt(5/6) ln e / sqrt(ln^2 e + pi^2) sqrt(S_n m*)``;
  granulab: a calibrated alpha(e), 001 eqs (11), (13)); the cost per contact is the
  same.
* ``newton off`` and ``communicate single vel yes``: both are *required* by LIGGGHTS
  for granular pair styles with shear history (ghost velocities are needed for the
  damping terms).
* ``neighbor <skin> bin`` and ``neigh_modify delay 0 every 1 check yes``: the list is
  rebuilt exactly when some particle has moved half the skin, which is granulab's
  rule (the LAMMPS default ``delay 10`` would risk missed contacts).
* ``processors px py pz`` from :func:`choose_processor_grid`: LIGGGHTS does not load
  balance, and its default grid minimises sub-domain surface for the *box* shape, so
  for a bed settled at the bottom of a tall column it splits z and leaves one rank
  with (nearly) all the particles.  We split where the particles are.
* Young's modulus below 5e6 Pa: ``soft_particles yes`` (LIGGGHTS refuses softer SI
  materials without it; it changes no physics).
* ``fix nve/sphere`` (velocity Verlet for translation and rotation, as granulab),
  ``fix gravity``, ``timestep dt``.
* Output: ``thermo`` only at the first and last step, no dump during the timed run.
  ``thermo_modify lost warn`` so a lost particle is reported (and detected here by the
  atom count) rather than aborting the benchmark.
* MPI: ``mpirun --allow-run-as-root --oversubscribe -np P liggghts -in in.bench`` with
  ``OMP_NUM_THREADS=1``; Open MPI binds ranks to cores by default for P <= 2.

The throughput reported is ``atoms * steps / loop_time`` from LIGGGHTS's own
``Loop time of X on P procs for S steps with N atoms`` line, which excludes the setup
(reading the data file, the first neighbour build).

Measuring: Open MPI ranks busy-poll while they wait for their neighbour, so on a
machine where other processes compete for the cores a P-rank LIGGGHTS run slows down
far more than a threaded code does (on a shared 2-core box at load 4-5 the same
20 000-particle, 2-rank run took 5.5 s to 98 s).  Compare on an otherwise idle machine,
interleave the two codes, repeat, and report the best of N with the load average.
"""
from __future__ import annotations

import itertools
import logging
import math
import os
import re
import shlex
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CaseError

logger = logging.getLogger(__name__)

INPUT_NAME = "in.bench"
DATA_NAME = "data.bench"
LOG_NAME = "log.bench"
STDOUT_NAME = "stdout.bench"
FINAL_DUMP_NAME = "final.dump"

#: Largest initial wall overlap accepted, as a fraction of the radius: a bed settled
#: under its own weight, still vibrating, presses into the floor by up to ~1-2 % of r;
#: much more would start the run with an explosive wall force, so it is refused.
WALL_OVERLAP_TOLERANCE = 0.05

#: Environment variable naming the LIGGGHTS executable (overrides the PATH search).
BINARY_ENV = "GRANULAB_LIGGGHTS"
#: Executable names tried on PATH, in order (Debian package, then common build names).
BINARY_NAMES = ("liggghts", "lmp_auto", "lmp_mpi", "liggghts_mpi")

#: LIGGGHTS 3.8.0 refuses youngsModulus < 5e6 Pa in SI units unless the input says
#: ``soft_particles yes`` (global_properties.cpp); the writer adds it below this value.
MIN_YOUNGS_MODULUS = 5.0e6


class LiggghtsInputError(CaseError):
    """Bad input to the LIGGGHTS case writer (names the parameter, value and range)."""


class LiggghtsOutputError(RuntimeError):
    """The LIGGGHTS log does not contain what a finished run prints."""


# --------------------------------------------------------------------------- binary

def liggghts_available() -> str | None:
    """Path of the LIGGGHTS executable, or None when it is not installed.

    ``$GRANULAB_LIGGGHTS`` wins when it names an executable file; otherwise the names
    in :data:`BINARY_NAMES` are searched on PATH.
    """
    override = os.environ.get(BINARY_ENV)
    if override:
        path = shutil.which(override)
        if path:
            return path
        logger.warning("%s=%r is not an executable; searching PATH", BINARY_ENV, override)
    for name in BINARY_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def liggghts_command(n_procs: int, binary: str, mpirun: str | None) -> list[str]:
    """The command line that runs ``in.bench`` on ``n_procs`` MPI ranks."""
    if mpirun is None:
        return [binary, "-in", INPUT_NAME, "-log", LOG_NAME]
    return [mpirun, "--allow-run-as-root", "--oversubscribe", "-np", str(n_procs),
            binary, "-in", INPUT_NAME, "-log", LOG_NAME]


# ------------------------------------------------------------------ processor grid

def _check_box(box_lo: Any, box_hi: Any) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(box_lo, dtype=np.float64).reshape(-1)
    hi = np.asarray(box_hi, dtype=np.float64).reshape(-1)
    if lo.shape != (3,) or hi.shape != (3,):
        raise LiggghtsInputError(f"box_lo and box_hi must have shape (3,), got {lo.shape} "
                                 f"and {hi.shape}", key="box_lo")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise LiggghtsInputError(f"box_hi must exceed box_lo in every direction (finite); "
                                 f"got box_lo={lo.tolist()}, box_hi={hi.tolist()}",
                                 key="box_hi")
    return lo, hi


def _check_positions(positions: Any) -> np.ndarray:
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] < 1:
        raise LiggghtsInputError(f"positions must have shape (N, 3) with N >= 1, got "
                                 f"{x.shape}", key="positions")
    if not np.all(np.isfinite(x)):
        raise LiggghtsInputError("positions contain NaN or inf", key="positions")
    return x


def _factorisations(n: int) -> list[tuple[int, int, int]]:
    out = []
    for px in range(1, n + 1):
        if n % px:
            continue
        for py in range(1, n // px + 1):
            if (n // px) % py == 0:
                out.append((px, py, n // px // py))
    return out


def _rank_loads(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, grid: tuple[int, int, int],
                ghost_width: float) -> np.ndarray:
    """Owned + ghost particles per rank for LIGGGHTS's uniform split of the box.

    x: (N, 3) [m].  A particle within ``ghost_width`` of a face shared with a neighbour
    sub-domain is a ghost there (also across edges and corners).  Returns (P,).
    """
    p = np.asarray(grid)
    width = (hi - lo) / p
    idx = np.clip(np.floor((x - lo) / width).astype(np.int64), 0, p - 1)
    local = x - (lo + idx * width)                   # position inside own sub-domain
    near = [np.stack([(local[:, d] < ghost_width) & (idx[:, d] > 0),
                      np.zeros(len(x), bool),
                      (width[d] - local[:, d] < ghost_width) & (idx[:, d] < p[d] - 1)])
            for d in range(3)]                       # near[d][k]: offset k-1 possible
    n_ranks = int(p.prod())
    load = np.zeros(n_ranks)
    for off in itertools.product((-1, 0, 1), repeat=3):
        mask = np.ones(len(x), bool)
        for d in range(3):
            if off[d] != 0:
                mask &= near[d][off[d] + 1]
        target = idx[mask] + np.asarray(off)
        flat = (target[:, 0] * p[1] + target[:, 1]) * p[2] + target[:, 2]
        load += np.bincount(flat, minlength=n_ranks)
    return load


def choose_processor_grid(n_procs: int, box_lo: Any, box_hi: Any, positions: Any, *,
                          ghost_width: float | None = None) -> tuple[int, int, int]:
    """Balanced LIGGGHTS ``processors px py pz`` for these particles in this box.

    LIGGGHTS splits the box into px*py*pz equal bricks and never rebalances.  Every
    factorisation of ``n_procs`` is scored by the largest per-rank work, estimated as
    owned + ghost particles (``newton off``: pairs across a sub-domain face are
    computed on both sides; ghosts also cost communication).  Splits whose brick is
    thinner than ``ghost_width`` are refused (LIGGGHTS would need multi-hop ghost
    exchange).  Grids within 1 % of the best score are ties, broken by the least cut
    area through the particles' bounding box, then by fewer z (vertical) cuts, then by
    cutting the longer horizontal direction more.  So a bed at the bottom of a tall
    column gets (2, 1, 1) for 2 ranks, a thin layer is never cut in z, a tall pillar
    filling the box is cut in z.

    n_procs: number of MPI ranks (>= 1).  box_lo, box_hi: (3,) [m].
    positions: (N, 3) particle centres [m].  ghost_width: ghost cut-off [m]
    (LIGGGHTS: 2 r_max + skin); default 1.2 (V_occupied / N)^(1/3), about one
    particle diameter plus skin for a dense bed.
    """
    if isinstance(n_procs, bool) or not isinstance(n_procs, (int, np.integer)) or n_procs < 1:
        raise LiggghtsInputError(f"n_procs must be an integer >= 1, got {n_procs!r}",
                                 key="n_procs")
    lo, hi = _check_box(box_lo, box_hi)
    x = _check_positions(positions)
    extent = np.maximum(x.max(axis=0) - x.min(axis=0), 0.0)
    if ghost_width is None:
        span = np.where(extent > 0.0, extent, (hi - lo) / max(len(x), 1) ** (1 / 3))
        ghost_width = 1.2 * float(np.prod(span) / len(x)) ** (1.0 / 3.0)
    if not (math.isfinite(ghost_width) and ghost_width >= 0.0):
        raise LiggghtsInputError(f"ghost_width must be finite and >= 0 m, got {ghost_width}",
                                 key="ghost_width")
    n = int(n_procs)
    size = hi - lo
    occupied = np.maximum(extent, ghost_width)
    scored = []
    for grid in _factorisations(n):
        if any(g > 1 and size[d] / g < ghost_width for d, g in enumerate(grid)):
            continue
        cost = float(_rank_loads(x, lo, hi, grid, ghost_width).max())
        cut_area = sum((grid[d] - 1) * occupied[(d + 1) % 3] * occupied[(d + 2) % 3]
                       for d in range(3))
        horizontal_order = 0 if (grid[0] >= grid[1]) == (size[0] >= size[1]) else 1
        scored.append((cost, cut_area, grid[2], horizontal_order, grid))
    if not scored:
        raise LiggghtsInputError(
            f"n_procs={n} cannot be split: every factorisation gives bricks thinner than "
            f"the ghost width {ghost_width:.3g} m in box {size.tolist()} m", key="n_procs")
    best = min(s[0] for s in scored)
    ties = [s for s in scored if s[0] <= best * 1.01]
    choice = min(ties, key=lambda s: (s[1], s[2], s[3], s[4]))[4]
    logger.info("processor grid for %d ranks: %s (max rank load %.0f particles)",
                n, choice, best)
    return choice


# -------------------------------------------------------------------- input writer

def _positive(name: str, value: Any, *, minimum: float = 0.0, inclusive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise LiggghtsInputError(f"{name} must be a number, got {value!r}", key=name) from None
    ok = v >= minimum if inclusive else v > minimum
    if not (math.isfinite(v) and ok):
        rel = ">=" if inclusive else ">"
        raise LiggghtsInputError(f"{name} must be finite and {rel} {minimum:g}, got {value!r}",
                                 key=name)
    return v


def _in_range(name: str, value: Any, low: float, high: float, *, low_open: bool,
              high_open: bool) -> float:
    v = _positive(name, value, minimum=-math.inf)
    bad = (v <= low if low_open else v < low) or (v >= high if high_open else v > high)
    if bad:
        lb, hb = ("(" if low_open else "["), (")" if high_open else "]")
        raise LiggghtsInputError(f"{name} must be in {lb}{low:g}, {high:g}{hb}, got {value!r}",
                                 key=name)
    return v


def _g(v: float) -> str:
    """A float written so that LIGGGHTS reads back the same double (shortest repr)."""
    return repr(float(v))


def _check_grid(procs_grid: Any) -> tuple[int, int, int] | None:
    if procs_grid is None:
        return None
    try:
        grid = tuple(int(g) for g in procs_grid)
        exact = all(int(g) == g for g in procs_grid)
    except (TypeError, ValueError):
        grid, exact = (), False
    if len(grid) != 3 or not exact or min(grid) < 1:
        raise LiggghtsInputError(f"procs_grid must be three integers >= 1 (or None for "
                                 f"LIGGGHTS's default), got {procs_grid!r}", key="procs_grid")
    return grid  # type: ignore[return-value]


def write_liggghts_input(workdir: str | os.PathLike, positions: Any, radii: Any,
                         density: Any, E: float, nu: float, e: float, mu_s: float,
                         mu_r: float, box_lo: Any, box_hi: Any, dt: float, steps: int,
                         skin: float, gravity: Any, procs_grid: Any,
                         velocities: Any = None, *, final_dump: bool = False) -> Path:
    """Write ``in.bench`` and ``data.bench`` for the benchmark bed; return the input path.

    positions: (N, 3) centres [m], each sphere inside the box (centre at least
    (1 - WALL_OVERLAP_TOLERANCE) radii from every wall).  radii: (N,) [m] > 0.
    density: scalar or (N,) [kg/m^3].
    E [Pa] > 0 (below 5e6 Pa ``soft_particles yes`` is written), nu in (0, 0.5),
    e (normal restitution) in (0, 1], mu_s (sliding friction) >= 0, mu_r (rolling
    friction, dimensionless) >= 0.
    box_lo, box_hi: (3,) wall box [m]; dt [s] > 0; steps >= 1; skin [m] > 0;
    gravity: (3,) [m/s^2]; procs_grid: (px, py, pz) or None (LIGGGHTS's default
    ``* * *``).  velocities: optional (N, 3) [m/s] or (N, 6) with angular velocity
    [rad/s] appended.  final_dump: append a ``write_dump`` of id x y z (17 digits)
    to ``final.dump`` after the run (tests only; never inside the timed loop).
    """
    lo, hi = _check_box(box_lo, box_hi)
    x = _check_positions(positions)
    n = len(x)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if r.shape != (n,) or not np.all(np.isfinite(r)) or not np.all(r > 0):
        raise LiggghtsInputError(f"radii must have shape ({n},) with finite values > 0 m, "
                                 f"got shape {r.shape}", key="radii")
    rho = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)) \
        if np.ndim(density) in (0, 1) and np.size(density) in (1, n) else None
    if rho is None or not np.all(np.isfinite(rho)) or not np.all(rho > 0):
        raise LiggghtsInputError(f"density must be a scalar or ({n},) array of finite "
                                 f"values > 0 kg/m^3, got {density!r:.80}", key="density")
    tol = WALL_OVERLAP_TOLERANCE * r
    outside = np.any((x - r[:, None] < lo - tol[:, None]) | (x + r[:, None] > hi + tol[:, None]),
                     axis=1)
    if outside.any():
        i = int(np.argmax(outside))
        raise LiggghtsInputError(
            f"particle {i} (centre {x[i].tolist()} m, radius {r[i]:.6g} m) overlaps or "
            f"leaves the box [{lo.tolist()}, {hi.tolist()}] m; {int(outside.sum())} "
            f"particles do", key="positions")
    E = _positive("E", E)
    nu = _in_range("nu", nu, 0.0, 0.5, low_open=True, high_open=True)
    e = _in_range("e", e, 0.0, 1.0, low_open=True, high_open=False)
    mu_s = _positive("mu_s", mu_s, inclusive=True)
    mu_r = _positive("mu_r", mu_r, inclusive=True)
    dt = _positive("dt", dt)
    skin = _positive("skin", skin)
    if isinstance(steps, bool) or int(steps) != steps or int(steps) < 1:
        raise LiggghtsInputError(f"steps must be an integer >= 1, got {steps!r}", key="steps")
    steps = int(steps)
    g = np.asarray(gravity, dtype=np.float64).reshape(-1)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise LiggghtsInputError(f"gravity must be a finite (3,) vector in m/s^2, got "
                                 f"{gravity!r}", key="gravity")
    grid = _check_grid(procs_grid)
    vel = None
    if velocities is not None:
        vel = np.asarray(velocities, dtype=np.float64)
        if vel.ndim != 2 or vel.shape[0] != n or vel.shape[1] not in (3, 6) \
                or not np.all(np.isfinite(vel)):
            raise LiggghtsInputError(f"velocities must be a finite ({n}, 3) or ({n}, 6) "
                                     f"array, got shape {vel.shape}", key="velocities")
        if vel.shape[1] == 3:
            vel = np.hstack([vel, np.zeros((n, 3))])

    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    _write_data(work / DATA_NAME, x, r, rho, lo, hi, vel)
    text = _input_script(n, E, nu, e, mu_s, mu_r, lo, hi, dt, steps, skin, g, grid,
                         final_dump)
    path = work / INPUT_NAME
    path.write_text(text)
    logger.info("wrote LIGGGHTS case %s (%d particles, %d steps)", path, n, steps)
    return path


def _write_data(path: Path, x: np.ndarray, r: np.ndarray, rho: np.ndarray, lo: np.ndarray,
                hi: np.ndarray, vel: np.ndarray | None) -> None:
    n = len(x)
    ids = np.arange(1, n + 1)
    with open(path, "w") as f:
        f.write("LIGGGHTS data file written by granulab.bench.liggghts "
                "(atom_style granular, SI units)\n\n")
        f.write(f"{n} atoms\n1 atom types\n\n")
        for d, name in enumerate("xyz"):
            f.write(f"{_g(lo[d])} {_g(hi[d])} {name}lo {name}hi\n")
        f.write("\nAtoms\n\n")
        # atom_style granular line: atom-ID atom-type diameter density x y z
        table = np.column_stack([ids, np.ones(n), 2.0 * r, rho, x])
        np.savetxt(f, table, fmt=["%d", "%d"] + ["%.17g"] * 5)
        if vel is not None:
            f.write("\nVelocities\n\n")
            # sphere/granular line: atom-ID vx vy vz wx wy wz
            np.savetxt(f, np.column_stack([ids, vel]), fmt=["%d"] + ["%.17g"] * 6)


def _input_script(n: int, E: float, nu: float, e: float, mu_s: float, mu_r: float,
                  lo: np.ndarray, hi: np.ndarray, dt: float, steps: int, skin: float,
                  g: np.ndarray, grid: tuple[int, int, int] | None, final_dump: bool) -> str:
    models = "model hertz tangential history rolling_friction cdt"
    procs = "* * *" if grid is None else " ".join(str(v) for v in grid)
    lines = [
        "# granulab DEM benchmark: dense settling bed (granulab.bench.liggghts)",
        f"# {n} particles, {steps} steps of {_g(dt)} s; see the module docstring for "
        "why each setting",
        "atom_style      granular",
        "atom_modify     map array",
        "boundary        f f f",
        "newton          off",
        "communicate     single vel yes",
        "units           si",
        f"processors      {procs}",
        f"read_data       {DATA_NAME}",
        *(["soft_particles  yes"] if E < MIN_YOUNGS_MODULUS else []),
        f"neighbor        {_g(skin)} bin",
        "neigh_modify    delay 0 every 1 check yes",
        "",
        f"fix m1 all property/global youngsModulus peratomtype {_g(E)}",
        f"fix m2 all property/global poissonsRatio peratomtype {_g(nu)}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair 1 {_g(e)}",
        f"fix m4 all property/global coefficientFriction peratomtypepair 1 {_g(mu_s)}",
        "fix m5 all property/global coefficientRollingFriction peratomtypepair 1 "
        f"{_g(mu_r)}",
        "",
        f"pair_style      gran {models}",
        "pair_coeff      * *",
        "",
    ]
    for d, axis in enumerate("xyz"):
        for side, value in (("lo", lo[d]), ("hi", hi[d])):
            lines.append(f"fix wall_{axis}{side} all wall/gran {models} primitive type 1 "
                         f"{axis}plane {_g(value)}")
    g_mag = float(np.linalg.norm(g))
    lines.append("")
    if g_mag > 0.0:
        gx, gy, gz = (_g(c / g_mag) for c in g)
        lines.append(f"fix gravity all gravity {_g(g_mag)} vector {gx} {gy} {gz}")
    lines += [
        "fix integrate all nve/sphere",
        f"timestep        {_g(dt)}",
        "",
        "thermo_style    custom step atoms ke",
        "thermo_modify   lost warn norm no",
        f"thermo          {steps}",
        f"run             {steps}",
    ]
    if final_dump:
        lines.append(f"write_dump      all custom {FINAL_DUMP_NAME} id x y z modify sort id "
                     'format "%d %.17g %.17g %.17g"')
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ readers/parsers

@dataclass
class LiggghtsData:
    """Contents of a ``read_data`` file (atom_style granular), sorted by atom id.

    ids (N,), types (N,), radii (N,) [m], density (N,) [kg/m^3], positions (N, 3) [m],
    velocities (N, 6) [m/s, rad/s] or None, box_lo, box_hi (3,) [m].
    """

    ids: np.ndarray
    types: np.ndarray
    radii: np.ndarray
    density: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    box_lo: np.ndarray
    box_hi: np.ndarray


def read_liggghts_data(path: str | os.PathLike) -> LiggghtsData:
    """Parse a data file written by :func:`write_liggghts_input` (or by hand, same layout)."""
    lines = Path(path).read_text().splitlines()
    n_atoms, lo, hi = None, np.zeros(3), np.zeros(3)
    sections: dict[str, list[list[float]]] = {}
    current = None
    for raw in lines[1:]:
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if words[0] in ("Atoms", "Velocities"):
            current = words[0]
            sections[current] = []
        elif current is not None:
            sections[current].append([float(w) for w in words])
        elif words[-1] == "atoms":
            n_atoms = int(words[0])
        elif len(words) == 4 and words[2].endswith("lo"):
            d = "xyz".index(words[2][0])
            lo[d], hi[d] = float(words[0]), float(words[1])
    atoms = np.asarray(sections.get("Atoms", []), dtype=np.float64).reshape(-1, 7)
    if n_atoms is None or len(atoms) != n_atoms:
        raise LiggghtsOutputError(f"{path}: header says {n_atoms} atoms, Atoms section has "
                                  f"{len(atoms)} lines")
    atoms = atoms[np.argsort(atoms[:, 0], kind="stable")]
    vel = None
    if "Velocities" in sections:
        v = np.asarray(sections["Velocities"], dtype=np.float64).reshape(-1, 7)
        vel = v[np.argsort(v[:, 0], kind="stable")][:, 1:]
    return LiggghtsData(ids=atoms[:, 0].astype(np.int64), types=atoms[:, 1].astype(np.int64),
                        radii=0.5 * atoms[:, 2], density=atoms[:, 3],
                        positions=atoms[:, 4:7].copy(), velocities=vel, box_lo=lo, box_hi=hi)


def read_dump_frame(path: str | os.PathLike) -> tuple[int, np.ndarray, np.ndarray]:
    """Last frame of a ``custom id x y z`` dump: (step, ids (N,), positions (N, 3) [m])."""
    lines = Path(path).read_text().splitlines()
    starts = [i for i, l in enumerate(lines) if l.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise LiggghtsOutputError(f"{path}: no 'ITEM: TIMESTEP' in dump file")
    block = lines[starts[-1]:]
    step = int(block[1])
    n = int(block[3])
    header = block[8].split()[2:]
    cols = [header.index(c) for c in ("id", "x", "y", "z")]
    table = np.array([[float(w) for w in l.split()] for l in block[9:9 + n]]).reshape(n, -1)
    table = table[np.argsort(table[:, cols[0]], kind="stable")]
    return step, table[:, cols[0]].astype(np.int64), table[:, cols[1:]]


_LOOP_RE = re.compile(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_GRID_RE = re.compile(r"(\d+) by (\d+) by (\d+) MPI processor grid")
_BREAKDOWN_RE = re.compile(r"^(\w+)\s+time \(%\) = (\S+) \((\S+)\)", re.M)
_HIST_RE = re.compile(r"^(Nlocal|Nghost|Neighs):\s+(\S+) ave (\S+) max (\S+) min", re.M)
_SCALARS = {
    "liggghts_total_neighbors": (re.compile(r"Total # of neighbors = (\d+)"), int),
    "liggghts_ave_neighs_per_atom": (re.compile(r"Ave neighs/atom = (\S+)"), float),
    "liggghts_neighbor_list_builds": (re.compile(r"Neighbor list builds = (\d+)"), int),
    "liggghts_dangerous_builds": (re.compile(r"Dangerous builds = (\d+)"), int),
}


def parse_liggghts_log(text: str) -> dict[str, Any]:
    """Numbers from the screen/log output of the *last* ``run`` in ``text``.

    Returns liggghts_loop_time_s, liggghts_procs, liggghts_steps, liggghts_atoms,
    liggghts_particle_steps_per_s (= atoms*steps/loop time), liggghts_procs_grid
    (the grid LIGGGHTS used), liggghts_version, the time breakdown
    ``liggghts_time_<pair|neigh|comm|outpt|other>_s``, per-rank ave/max/min of
    Nlocal, Nghost, Neighs, neighbour totals, list builds and dangerous builds
    (keys absent when the log lacks them).
    """
    loops = list(_LOOP_RE.finditer(text))
    if not loops:
        raise LiggghtsOutputError("no 'Loop time of X on P procs for S steps with N atoms' "
                                  "line: the run did not finish; log tail:\n" + text[-2000:])
    last = loops[-1]
    loop_time, procs, steps, atoms = (float(last[1]), int(last[2]), int(last[3]),
                                      int(last[4]))
    out: dict[str, Any] = {
        "liggghts_loop_time_s": loop_time,
        "liggghts_procs": procs,
        "liggghts_steps": steps,
        "liggghts_atoms": atoms,
        "liggghts_particle_steps_per_s": atoms * steps / loop_time if loop_time > 0
        else math.inf,
    }
    grids = _GRID_RE.findall(text)
    if grids:
        out["liggghts_procs_grid"] = tuple(int(v) for v in grids[-1])
    first = text.lstrip().splitlines()[0] if text.strip() else ""
    version = re.search(r"Version (.+?)(,|\))", first)
    if version:
        out["liggghts_version"] = version[1]
    tail = text[last.end():]
    for name, seconds, _percent in _BREAKDOWN_RE.findall(tail):
        out[f"liggghts_time_{name.lower()}_s"] = float(seconds)
    for name, ave, vmax, vmin in _HIST_RE.findall(tail):
        key = f"liggghts_{name.lower()}"
        out[key + "_ave"], out[key + "_max"], out[key + "_min"] = (float(ave), float(vmax),
                                                                   float(vmin))
    for key, (pattern, cast) in _SCALARS.items():
        found = pattern.search(tail)
        if found:
            out[key] = cast(found[1])
    return out


def _data_atom_count(path: Path) -> int | None:
    with open(path) as f:
        for _, line in zip(range(20), f):
            words = line.split()
            if len(words) == 2 and words[1] == "atoms":
                return int(words[0])
    return None


# --------------------------------------------------------------------------- runner

def run_liggghts(workdir: str | os.PathLike, n_procs: int, timeout_s: float) -> dict[str, Any]:
    """Run the case in ``workdir`` on ``n_procs`` MPI ranks and parse its log.

    Never raises for an environment problem: the returned dict has ``error`` = None on
    success, else a sentence saying why there are no numbers (LIGGGHTS or mpirun not
    installed, timeout, non-zero exit, lost particles).  On success it holds the keys
    of :func:`parse_liggghts_log` plus liggghts_expected_atoms, liggghts_lost_atoms,
    liggghts_command (the exact command line), liggghts_binary and liggghts_wall_s
    (whole process, setup included).
    """
    work = Path(workdir)
    result: dict[str, Any] = {"error": None, "liggghts_loop_time_s": None,
                              "liggghts_particle_steps_per_s": None}
    if isinstance(n_procs, bool) or not isinstance(n_procs, (int, np.integer)) or n_procs < 1:
        raise LiggghtsInputError(f"n_procs must be an integer >= 1, got {n_procs!r}",
                                 key="n_procs")
    timeout_s = _positive("timeout_s", timeout_s)
    if not (work / INPUT_NAME).is_file() or not (work / DATA_NAME).is_file():
        raise LiggghtsInputError(f"{work} has no {INPUT_NAME}/{DATA_NAME}; call "
                                 "write_liggghts_input first", key="workdir")
    binary = liggghts_available()
    if binary is None:
        result["error"] = (f"LIGGGHTS not installed: none of {', '.join(BINARY_NAMES)} on "
                           f"PATH and ${BINARY_ENV} unset (Debian/Ubuntu: apt-get install "
                           "liggghts)")
        return result
    mpirun = shutil.which("mpirun")
    if mpirun is None and n_procs > 1:
        result["error"] = f"mpirun not found on PATH; cannot run LIGGGHTS on {n_procs} ranks"
        return result
    cmd = liggghts_command(int(n_procs), binary, mpirun)
    result["liggghts_command"] = shlex.join(cmd)
    result["liggghts_binary"] = binary
    expected = _data_atom_count(work / DATA_NAME)
    result["liggghts_expected_atoms"] = expected
    env = dict(os.environ, OMP_NUM_THREADS="1")
    logger.info("running %s in %s", result["liggghts_command"], work)
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True,
                              timeout=timeout_s)
    except subprocess.TimeoutExpired:
        result["error"] = f"LIGGGHTS did not finish within timeout_s={timeout_s:g} s"
        return result
    result["liggghts_wall_s"] = time.perf_counter() - start
    (work / STDOUT_NAME).write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        result["error"] = (f"LIGGGHTS exited with code {proc.returncode}; output tail:\n"
                           + (proc.stdout + proc.stderr)[-2000:])
        return result
    try:
        result.update(parse_liggghts_log(proc.stdout))
    except LiggghtsOutputError as exc:
        result["error"] = str(exc)
        return result
    if expected is not None:
        result["liggghts_lost_atoms"] = expected - result["liggghts_atoms"]
        if result["liggghts_lost_atoms"] != 0:
            result["error"] = (f"LIGGGHTS lost {result['liggghts_lost_atoms']} of {expected} "
                               "particles: the throughput is not comparable")
    return result


# ------------------------------------------------------------------------ the case

def cubic_lattice_bed(n_particles: int, diameter: float, n_wide: int, *,
                      spacing: float = 1.02, vertical_spacing: float = 1.05,
                      jitter: float = 0.0, headroom: float = 1.0,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A loose simple-cubic stack that settles into a dense bed under gravity.

    ``n_wide`` x ``n_wide`` particles per layer, centres ``spacing*diameter`` apart
    horizontally and ``vertical_spacing*diameter`` vertically, the first layer
    ``(vertical_spacing - 1) * diameter`` above the floor (so every particle falls),
    layers filled bottom up (the last one partly).  ``jitter`` [diameters] displaces
    centres horizontally at random (uniform, <= (spacing - 1)/2 so nothing overlaps)
    so the stack collapses instead of standing.  The box is the lattice's footprint;
    its height is ``headroom`` times the stack height (> 1: a column with free board).

    Returns positions (N, 3) [m], radii (N,) [m], box_lo (3,), box_hi (3,) [m].
    """
    if int(n_particles) != n_particles or n_particles < 1:
        raise LiggghtsInputError(f"n_particles must be an integer >= 1, got {n_particles!r}",
                                 key="n_particles")
    if int(n_wide) != n_wide or n_wide < 1:
        raise LiggghtsInputError(f"n_wide must be an integer >= 1, got {n_wide!r}",
                                 key="n_wide")
    d = _positive("diameter", diameter)
    spacing = _positive("spacing", spacing, minimum=1.0, inclusive=True)
    vertical_spacing = _positive("vertical_spacing", vertical_spacing, minimum=1.0,
                                 inclusive=True)
    jitter = _positive("jitter", jitter, inclusive=True)
    if jitter > (spacing - 1.0) / 2.0 + 1e-12:
        raise LiggghtsInputError(f"jitter must be <= (spacing - 1)/2 = {(spacing - 1) / 2:g} "
                                 f"diameters so particles do not overlap, got {jitter!r}",
                                 key="jitter")
    headroom = _positive("headroom", headroom, minimum=1.0, inclusive=True)
    n, w = int(n_particles), int(n_wide)
    k = np.arange(n)
    ix, iy, iz = k % w, (k // w) % w, k // (w * w)
    a, c = spacing * d, vertical_spacing * d
    pos = np.column_stack([(ix + 0.5) * a, (iy + 0.5) * a,
                           (vertical_spacing - 1.0) * d + 0.5 * d + iz * c])
    if jitter > 0.0:
        rng = np.random.default_rng(seed)
        pos[:, :2] += rng.uniform(-jitter * d, jitter * d, size=(n, 2))
    layers = int(iz.max()) + 1
    height = (vertical_spacing - 1.0) * d + layers * c
    box_lo = np.zeros(3)
    box_hi = np.array([w * a, w * a, headroom * height])
    return pos, np.full(n, 0.5 * d), box_lo, box_hi


def benchmark_liggghts(workdir: str | os.PathLike, positions: Any, radii: Any, density: Any,
                       E: float, nu: float, e: float, mu_s: float, mu_r: float, box_lo: Any,
                       box_hi: Any, dt: float, steps: int, skin: float, gravity: Any,
                       n_procs: int, timeout_s: float, velocities: Any = None,
                       procs_grid: Any = "auto") -> dict[str, Any]:
    """Write, run and parse in one call (what ``granulab bench dem --vs-liggghts`` needs).

    procs_grid: "auto" (:func:`choose_processor_grid` with ghost width 2 r_max + skin),
    None (LIGGGHTS's default) or (px, py, pz).  Returns :func:`run_liggghts`'s dict plus
    liggghts_requested_grid and liggghts_input (the input script text).
    """
    if isinstance(procs_grid, str):
        if procs_grid != "auto":
            raise LiggghtsInputError(f"procs_grid must be 'auto', None or (px, py, pz), got "
                                     f"{procs_grid!r}", key="procs_grid")
        r_max = float(np.max(np.asarray(radii, dtype=np.float64)))
        procs_grid = choose_processor_grid(n_procs, box_lo, box_hi, positions,
                                           ghost_width=2.0 * r_max + float(skin))
    elif procs_grid is not None:
        grid = _check_grid(procs_grid)
        if grid is not None and math.prod(grid) != n_procs:
            raise LiggghtsInputError(f"procs_grid {grid} has {math.prod(grid)} ranks but "
                                     f"n_procs={n_procs}", key="procs_grid")
    path = write_liggghts_input(workdir, positions, radii, density, E, nu, e, mu_s, mu_r,
                                box_lo, box_hi, dt, steps, skin, gravity, procs_grid,
                                velocities)
    result = run_liggghts(workdir, n_procs, timeout_s)
    result["liggghts_requested_grid"] = None if procs_grid is None else tuple(procs_grid)
    result["liggghts_input"] = path.read_text()
    return result
