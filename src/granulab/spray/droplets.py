"""Spray droplets as discrete elements: creation, flight, deposition, overspray (004 §2.2.1,
§2.3.1, Fig 12).

Seed 004 adds the droplets of the spray to the DEM as particles: created at the rate
``N_d`` in a small virtual volume below the nozzle, they follow the nozzle gas, and
"every droplet particle that collides with the wall or with another particle will be
deposited on the surface or wall. After the collision event the droplet particle is
deleted. Droplet particles leaving the simulation domain ... are deleted as well."
The droplet size and density are the similarity-scaled ones of 004 eqs (16)-(17)
(:class:`granulab.scaling.DropletSystem`).

:class:`DropletSpray` keeps the droplets as a structure of arrays on the backend
(capacity grows by doubling; dead slots are compacted periodically):

=========== ========== ===================================================
x, v        (M, 3)     position [m], velocity [m/s]
d, mass     (M,)       diameter [m], mass [kg] (monodisperse: all m_d)
t_born      (M,)       creation time [s]
alive       (M,) int8  1 = flying
=========== ========== ===================================================

One step (:meth:`DropletSpray.step`):

1. create ``floor(carry + N_d dt)`` droplets (the fraction carries over, so the long-run
   rate is exact), uniformly in a sphere of radius ``r0`` around the nozzle point, with
   speed ``v0`` along directions uniform in solid angle within the cone half-angle,
   born at the instants within the step when the carried count crosses an integer
   (host RNG, seeded; one upload per step);
2. bin the particles in a uniform cell grid (sorted cell keys, start offsets by
   ``searchsorted``);
3. :func:`droplet_step_body`, one droplet per index: gravity, buoyancy and
   Schiller-Naumann drag towards the gas velocity (trilinear in a cell-centred field;
   still gas if none), integrated exactly over sub-steps with frozen drag; **one-way
   coupled** (the liquid mass loading of the gas is small: droplets do not act on the
   gas).  Each sub-step's straight path is tested against every particle of the cells
   it touches (swept segment-sphere test with radius ``r_p + r_d``), every wall
   (:func:`~.droplet_physics.wall_segment_entry`, reusing the DEM's ``wall_contact``)
   and the domain box; the first event on the path removes the droplet;
4. host side: per-droplet results (fate, hit index, time) are reduced per particle with
   integer hit counts (sort + unique), and each hit particle gets
   ``liquid += k m_d``, ``spray[:, 0] += k m_d``, ``spray[:, 1] += k`` and ``k`` wetted
   fraction updates with the droplet footprint, by a kernel over the *distinct* hit
   particles (no two threads write one particle: no races, no float atomics, the same
   result on every device); wall films and overspray are tallied the same way.

Why the swept test rather than a step-length limit: the segment-sphere test is exact for
the sub-step's straight path at any step size, so a droplet cannot tunnel through a
particle however fast it flies (a limit of half of ``r_p + r_d`` costs ~13 sub-steps for a
30 m/s droplet over a 2e-4 s CFD step among 1.8 mm particles, and is still only
approximate).  Ties go to the particle (then the lowest particle id: not the lowest row,
which the DEM's periodic spatial re-sort reorders, so the same droplet would otherwise
pick another of two equally near particles after a re-sort, or on another MPI rank).
The sub-step length is still bounded by the particle cell size (so a path touches at
most 4 x 4 x 4 cells) and, with a gas field, by half a gas cell (the gas velocity is
sampled at least twice per cell); a finer ``substep_length`` may be given.  The particles are frozen during the
step (their displacement over a CFD step is much smaller than their radius).

Under MPI (:mod:`granulab.parallel.spray`) every rank creates and flies all droplets
(the same seeded RNG, the gas replicated) among its *owned* particles; the ranks then
agree on each droplet's first event, the one of the one-process run (:meth:`_agree`):
the earliest (sub-step, path parameter) over the ranks, a particle before a wall before
the domain box at equal parameter, then the lowest particle id.  Each owner deposits on
its own particles; the droplet arrays, ledgers and events are the same on every rank.

Ledger: every droplet is counted once, so ``sprayed = on particles + on walls +
airborne + lost`` holds exactly in counts and to round-off in mass (:meth:`ledger`;
masses are counts times ``m_d``: the spray is monodisperse, 004 table 2).
Removal events ``(t_born, t_removed, fate, pid, wall, x)`` (fate 0 particle, 1 wall,
2 left the domain) are buffered for :meth:`drain_events`: the droplet existence-time
distribution of 004 Fig 12.  Overspray ratio as in the seed: the fraction of the sprayed
droplets that did not deposit on a particle (004: "4.49 %, i.e. 95.51 % of the droplets
successfully collide with particles"), see :func:`overspray_ratio`.
"""
from __future__ import annotations

import json
import logging
import math

import numpy as np

from ..backend import Backend, kernel
from ..dem.neighbors import cell_coords, cell_key_body
from .droplet_physics import (
    buoyancy_factor,
    drag_relaxation_step,
    droplet_drag_beta,
    droplet_mass,
    segment_box_exit,
    segment_sphere_entry,
    trilinear_cell_centred,
    wall_segment_entry,
)
from .liquid import droplet_footprint_area, wetted_fraction_after
from .ranks import OneProcess

log = logging.getLogger(__name__)

FATE_NONE = -1
FATE_PARTICLE = 0
FATE_WALL = 1
FATE_LOST = 2
FATE_NAMES = {FATE_PARTICLE: "particle", FATE_WALL: "wall", FATE_LOST: "left domain"}

#: droplet arrays and their trailing shapes / dtypes (structure of arrays)
_DROPLET_ARRAYS = {"x": ((3,), np.float64), "v": ((3,), np.float64), "d": ((), np.float64),
                   "mass": ((), np.float64), "t_born": ((), np.float64), "alive": ((), np.int8)}
_EVENT_FIELDS = ("t_born", "t_removed", "fate", "pid", "wall", "x")


@kernel
def droplet_step_body(k, x, v, d, mass, t_born, alive, fate, hit, t_hit, sub_hit, s_hit, t, dt,
                      p_x, p_r, p_id, cell_lo, inv_cell, dims, cell_start, cell_particles,
                      wall_type, wall_params, dom_lo, dom_hi, u_cells, g_lo, g_h, has_gas,
                      rho_g, mu_g, gravity, substep_length, max_substeps):
    """Fly droplet k over the part of [t, t + dt] after its birth; stop at its first event.

    Droplets: x, v (M, 3) [m, m/s]; d, mass, t_born (M,) [m, kg, s]; alive (M,) int8.
    Outputs: fate (M,) int8 (-1 still flying, 0 particle, 1 wall, 2 left domain); hit
    (M,) int64 particle or wall index; t_hit (M,) [s] removal time; sub_hit (M,) int64
    the sub-step of the event (1, 2, ...) and s_hit (M,) [-] its path parameter in that
    sub-step (the exact order of two events: :mod:`granulab.parallel.spray`).  Particles:
    p_x (N, 3), p_r (N,) [m], p_id (N,) int64 (equal entries go to the lower id), binned
    in the grid cell_lo (3,), inv_cell [1/m], dims (3,) int64 with CSR cell_start
    (ncell + 1,), cell_particles (N,).  Walls: wall_type
    (n_w,) int32, wall_params (n_w, P).  Domain box dom_lo, dom_hi (3,) [m].  Gas:
    u_cells (nx, ny, nz, 3) [m/s] cell-centred on g_lo, g_h (3,) when has_gas == 1.
    rho_g [kg/m^3], mu_g [Pa s], gravity (3,) [m/s^2]; substep_length [m] bounds the
    sub-step displacement, max_substeps caps their number (the last one takes the rest).
    """
    fate[k] = -1
    if alive[k] == 1:
        t_cur = max(t, t_born[k])
        remaining = t + dt - t_cur
        px = x[k, 0]
        py = x[k, 1]
        pz = x[k, 2]
        vx = v[k, 0]
        vy = v[k, 1]
        vz = v[k, 2]
        d_d = d[k]
        r_d = 0.5 * d_d
        m_d = mass[k]
        g_fac = buoyancy_factor(rho_g, m_d / (math.pi * d_d * d_d * d_d / 6.0))
        gx = gravity[0] * g_fac
        gy = gravity[1] * g_fac
        gz = gravity[2] * g_fac
        n_sub = 0
        while remaining > 0.0:
            ux = 0.0
            uy = 0.0
            uz = 0.0
            if has_gas == 1:
                ux, uy, uz = trilinear_cell_centred(u_cells, g_lo, g_h, px, py, pz)
            wx = ux - vx
            wy = uy - vy
            wz = uz - vz
            beta = droplet_drag_beta(rho_g, mu_g, d_d, math.sqrt(wx * wx + wy * wy + wz * wz))
            tau = m_d / beta
            vix = ux + tau * gx
            viy = uy + tau * gy
            viz = uz + tau * gz
            # |v(s)| <= max(|v|, |v_inf|) on the step (v(s) is a convex combination)
            speed = max(math.sqrt(vx * vx + vy * vy + vz * vz),
                        math.sqrt(vix * vix + viy * viy + viz * viz))
            h = remaining
            n_sub += 1
            if speed * h > substep_length and n_sub < max_substeps:
                h = substep_length / speed
            nvx, dx = drag_relaxation_step(vx, vix, tau, h)
            nvy, dy = drag_relaxation_step(vy, viy, tau, h)
            nvz, dz = drag_relaxation_step(vz, viz, tau, h)
            qx = px + dx
            qy = py + dy
            qz = pz + dz
            # first event on the path p -> q
            s_best = 2.0
            what = -1
            idx = -1
            if p_r.shape[0] > 0:
                ax_, ay_, az_ = cell_coords(px, py, pz, cell_lo, inv_cell, dims)
                bx_, by_, bz_ = cell_coords(qx, qy, qz, cell_lo, inv_cell, dims)
                for ez in range(max(min(az_, bz_) - 1, 0), min(max(az_, bz_) + 2, dims[2])):
                    for ey in range(max(min(ay_, by_) - 1, 0), min(max(ay_, by_) + 2, dims[1])):
                        for ex in range(max(min(ax_, bx_) - 1, 0), min(max(ax_, bx_) + 2, dims[0])):
                            cell = ex + dims[0] * (ey + dims[1] * ez)
                            for q in range(cell_start[cell], cell_start[cell + 1]):
                                j = cell_particles[q]
                                s = segment_sphere_entry(px, py, pz, qx, qy, qz, p_x[j, 0],
                                                         p_x[j, 1], p_x[j, 2], p_r[j] + r_d)
                                if s >= 0.0 and (s < s_best or (s == s_best and p_id[j] < p_id[idx])):
                                    s_best = s
                                    what = 0
                                    idx = j
            for wi in range(wall_type.shape[0]):
                s = wall_segment_entry(wall_type[wi], wall_params, wi, px, py, pz, qx, qy, qz, r_d)
                if s >= 0.0 and s < s_best:
                    s_best = s
                    what = 1
                    idx = wi
            s = segment_box_exit(px, py, pz, qx, qy, qz, dom_lo, dom_hi)
            if s >= 0.0 and s < s_best:
                s_best = s
                what = 2
                idx = -1
            if what >= 0:
                px = px + s_best * dx
                py = py + s_best * dy
                pz = pz + s_best * dz
                fate[k] = what
                hit[k] = idx
                t_hit[k] = t_cur + s_best * h
                sub_hit[k] = n_sub
                s_hit[k] = s_best
                alive[k] = 0
                break
            px = qx
            py = qy
            pz = qz
            vx = nvx
            vy = nvy
            vz = nvz
            t_cur += h
            if h >= remaining:
                break
            remaining -= h
        x[k, 0] = px
        x[k, 1] = py
        x[k, 2] = pz
        v[k, 0] = vx
        v[k, 1] = vy
        v[k, 2] = vz


@kernel
def deposit_on_particles_body(q, particle, hits, m_d, footprint, radius, liquid, spray):
    """Add the ``hits[q]`` droplets that hit particle ``particle[q]`` this step (distinct
    particles: one thread per particle, no races).

    liquid (N,) [kg] += k m_d; spray (N, 3): [0] cumulative droplet mass received [kg],
    [1] droplet hits [-], [2] wetted fraction phi [-], updated once per hit with the
    footprint area ``footprint`` [m^2] (:func:`wetted_fraction_after`).
    """
    i = particle[q]
    n = hits[q]
    dm = n * m_d
    liquid[i] += dm
    spray[i, 0] += dm
    spray[i, 1] += n
    phi = spray[i, 2]
    r = radius[i]
    for _ in range(n):
        phi = wetted_fraction_after(phi, footprint, r)
    spray[i, 2] = phi


def sample_nozzle_droplets(rng: np.random.Generator, n: int, nozzle_position, axis,
                           half_angle: float, speed: float, r0: float):
    """Host: ``n`` droplet positions uniform in the sphere of radius ``r0`` [m] around the
    nozzle point and velocities of magnitude ``speed`` [m/s] with directions uniform in
    solid angle within ``half_angle`` [rad] of the unit ``axis``.  Returns (x, v), (n, 3)."""
    u = rng.random((n, 5))
    # position: cos(polar) uniform in [-1, 1], azimuth uniform, radius r0 U^(1/3)
    cz = 2.0 * u[:, 0] - 1.0
    sz = np.sqrt(np.maximum(0.0, 1.0 - cz * cz))
    az = 2.0 * math.pi * u[:, 1]
    rad = r0 * np.cbrt(u[:, 2])
    pos = np.asarray(nozzle_position, dtype=np.float64) + rad[:, None] * np.stack(
        [sz * np.cos(az), sz * np.sin(az), cz], axis=1)
    # velocity: cos(theta) uniform in [cos(half_angle), 1] (uniform in solid angle)
    ct = 1.0 - u[:, 3] * (1.0 - math.cos(half_angle))
    st = np.sqrt(np.maximum(0.0, 1.0 - ct * ct))
    ph = 2.0 * math.pi * u[:, 4]
    e1, e2 = _perpendicular_basis(axis)
    dirs = (ct[:, None] * axis + (st * np.cos(ph))[:, None] * e1 + (st * np.sin(ph))[:, None] * e2)
    return pos, speed * dirs


def _perpendicular_basis(axis):
    """Two unit vectors completing the unit ``axis`` to a right-handed basis."""
    a = np.asarray(axis, dtype=np.float64)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def overspray_ratio(n_sprayed: int, n_on_particles: int) -> float:
    """Overspray ratio [-] as in 004 §3 / Fig 12: the fraction of the sprayed droplets
    that did not deposit on a particle (on walls, left the domain, or still airborne; the
    seed reads it once the existence-time distribution has levelled off, ~0.1 s)."""
    return 1.0 - n_on_particles / n_sprayed if n_sprayed else 0.0


class DropletSpray:
    """Discrete spray droplets of one nozzle on a backend (see module docstring).

    Parameters (SI): ``nozzle_position`` (3,) [m]; ``nozzle_direction`` (3,) spray axis
    (normalised here); ``half_angle`` cone half-angle [rad]; ``speed`` droplet speed at
    creation v0 [m/s]; ``rate`` N_d [1/s]; ``d_d`` droplet diameter [m]; ``rho_d`` droplet
    density [kg/m^3] (004 eqs (16)-(17) scaled values); ``r0`` radius of the creation
    sphere [m]; ``domain_lo``, ``domain_hi`` (3,) box outside which droplets are lost
    [m]; ``walls``: a :class:`~granulab.dem.walls.WallSet` (or None); ``gas_density``
    [kg/m^3], ``gas_viscosity`` dynamic [Pa s]; ``gravity`` (3,) [m/s^2]; ``seed`` of the
    creation RNG; ``spread_factor`` footprint diameter over d_d [-]; ``substep_length``
    optional bound on a sub-step's displacement [m]; ``max_substeps`` per droplet step;
    ``capacity`` initial slots; ``compact_every`` steps between compactions.
    """

    def __init__(self, backend: Backend, nozzle_position, nozzle_direction, half_angle: float,
                 speed: float, rate: float, d_d: float, rho_d: float, r0: float,
                 domain_lo, domain_hi, walls=None, *, gas_density: float = 1.204,
                 gas_viscosity: float = 1.81e-5, gravity=(0.0, 0.0, -9.81), seed: int = 0,
                 spread_factor: float = 1.0, substep_length: float | None = None,
                 max_substeps: int = 10000, capacity: int = 1024, compact_every: int = 64):
        axis = np.asarray(nozzle_direction, dtype=np.float64)
        checks = {"half_angle": (half_angle, 0.0 <= half_angle <= math.pi),
                  "speed": (speed, speed >= 0.0), "rate": (rate, rate >= 0.0),
                  "d_d": (d_d, d_d > 0.0), "rho_d": (rho_d, rho_d > gas_density),
                  "r0": (r0, r0 >= 0.0), "gas_viscosity": (gas_viscosity, gas_viscosity > 0.0),
                  "nozzle_direction": (nozzle_direction, np.linalg.norm(axis) > 0.0),
                  "max_substeps": (max_substeps, max_substeps >= 1)}
        for name, (value, ok) in checks.items():
            if not ok:
                raise ValueError(f"DropletSpray: {name} = {value!r} is out of range "
                                 "(half_angle in [0, pi] rad; speed, rate, r0 >= 0; d_d > 0 m; "
                                 "rho_d > gas_density; gas_viscosity > 0; max_substeps >= 1)")
        self.be = backend
        xp = backend.xp
        self.nozzle_position = np.asarray(nozzle_position, dtype=np.float64).reshape(3)
        self.nozzle_direction = axis / np.linalg.norm(axis)
        self.half_angle = float(half_angle)
        self.speed = float(speed)
        self.rate = float(rate)
        self.d_d = float(d_d)
        self.rho_d = float(rho_d)
        self.r0 = float(r0)
        self.m_d = float(droplet_mass(self.d_d, self.rho_d))
        self.footprint = float(droplet_footprint_area(self.d_d, float(spread_factor)))
        self.domain_lo = np.asarray(domain_lo, dtype=np.float64).reshape(3)
        self.domain_hi = np.asarray(domain_hi, dtype=np.float64).reshape(3)
        self.rho_g = float(gas_density)
        self.mu_g = float(gas_viscosity)
        self.substep_length = math.inf if substep_length is None else float(substep_length)
        self.max_substeps = int(max_substeps)
        self.compact_every = int(compact_every)
        self.rng = np.random.default_rng(seed)
        self._dom_lo = xp.asarray(self.domain_lo)
        self._dom_hi = xp.asarray(self.domain_hi)
        self._gravity = xp.asarray(np.asarray(gravity, dtype=np.float64).reshape(3))
        if walls is None or len(walls) == 0:
            self.n_walls = 0
            self.wall_names: list[str] = []
            self._wall_type = xp.zeros(0, dtype=np.int32)
            self._wall_params = xp.zeros((0, 16))
        else:
            self.n_walls = len(walls)
            self.wall_names = list(walls.names)
            self._wall_type = xp.asarray(np.asarray(walls.type, dtype=np.int32))
            self._wall_params = xp.asarray(np.asarray(walls.params, dtype=np.float64))
        self._no_gas = xp.zeros((1, 1, 1, 3))
        self._no_grid = xp.ones(3)
        self._allocate(max(int(capacity), 1))
        self.m = 0                       # slots in use (alive or dead, before compaction)
        self.carry = 0.0                 # fractional droplet count carried to the next step
        self.steps = 0
        self.counts = {"sprayed": 0, "on_particles": 0, "on_walls": 0, "lost": 0,
                       "on_wall_films": 0}
        self.wall_hits = np.zeros(self.n_walls, dtype=np.int64)
        #: ``sink(wall (n,), x (n, 3), m_d) -> (n,) bool``: takes the liquid of the droplets
        #: that reached a wall into the wall's film cells (set by the run when the walls
        #: have cells: liquid bridges); those count as ``on_wall_films`` (a stock there)
        self.wall_sink = None
        self._events: list[dict[str, np.ndarray]] = []
        #: where the particles are (:mod:`.ranks`): all here, or one MPI rank's owned rows
        #: (every rank then flies all droplets and the ranks agree on each one's first event)
        self.ranks = OneProcess()

    # --- storage ---------------------------------------------------------------------
    def _allocate(self, capacity: int) -> None:
        xp = self.be.xp
        self.capacity = capacity
        for name, (shape, dtype) in _DROPLET_ARRAYS.items():
            setattr(self, name, xp.zeros((capacity,) + shape, dtype=dtype))
        self._fate = xp.full(capacity, FATE_NONE, dtype=np.int8)
        self._hit = xp.full(capacity, -1, dtype=np.int64)
        self._t_hit = xp.zeros(capacity)
        self._sub_hit = xp.zeros(capacity, dtype=np.int64)
        self._s_hit = xp.zeros(capacity)

    def _grow(self, needed: int) -> None:
        """Double the capacity until ``needed`` slots fit; in-use slots are kept."""
        if needed <= self.capacity:
            return
        old = {name: getattr(self, name) for name in _DROPLET_ARRAYS}
        cap = self.capacity
        while cap < needed:
            cap *= 2
        log.debug("droplet capacity %d -> %d", self.capacity, cap)
        self._allocate(cap)
        for name, a in old.items():
            getattr(self, name)[:self.m] = a[:self.m]

    def compact(self) -> None:
        """Move the flying droplets to the front, in order; dead slots are dropped."""
        xp = self.be.xp
        keep = xp.nonzero(self.alive[:self.m])[0]
        n = int(keep.shape[0])
        for name in _DROPLET_ARRAYS:
            a = getattr(self, name)
            a[:n] = a[keep]
        self.m = n

    @property
    def n_airborne(self) -> int:
        """Droplets flying now."""
        c = self.counts
        return c["sprayed"] - c["on_particles"] - c["on_walls"] - c["lost"]

    # --- creation --------------------------------------------------------------------
    def _create(self, t: float, dt: float) -> int:
        """Append this step's new droplets (host RNG, one upload); returns their number."""
        total = self.carry + self.rate * dt
        n = int(math.floor(total))
        if n > 0:
            # creation instants: where the carried count crosses 1, 2, ..., n
            t_b = t + (np.arange(1, n + 1, dtype=np.float64) - self.carry) / self.rate
            t_b = np.clip(t_b, t, t + dt)
            pos, vel = sample_nozzle_droplets(self.rng, n, self.nozzle_position,
                                              self.nozzle_direction, self.half_angle,
                                              self.speed, self.r0)
            self.add_droplets(pos, vel, t_b)
        self.carry = total - n
        return n

    def add_droplets(self, positions, velocities, t_born) -> None:
        """Append droplets of this spray's size given on the host: positions, velocities
        (n, 3) [m, m/s], t_born (n,) or scalar [s] (counted as sprayed; one upload)."""
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        n = pos.shape[0]
        if n == 0:
            return
        packed = np.empty((n, 9))
        packed[:, 0:3] = pos
        packed[:, 3:6] = np.asarray(velocities, dtype=np.float64).reshape(n, 3)
        packed[:, 6] = self.d_d
        packed[:, 7] = self.m_d
        packed[:, 8] = t_born
        self._grow(self.m + n)
        dev = self.be.asarray(packed)
        sl = slice(self.m, self.m + n)
        self.x[sl] = dev[:, 0:3]
        self.v[sl] = dev[:, 3:6]
        self.d[sl] = dev[:, 6]
        self.mass[sl] = dev[:, 7]
        self.t_born[sl] = dev[:, 8]
        self.alive[sl] = 1
        self.m += n
        self.counts["sprayed"] += n

    # --- particle grid ---------------------------------------------------------------
    def _particle_grid(self, x, radius):
        """Uniform grid of the particles over the domain box: (lo, inv_cell, dims, cell
        size, cell_start, cell_particles).  Cell >= 2 (r_p,max + r_d), so a path point's
        cell and its neighbours hold every particle it can touch."""
        be, xp = self.be, self.be.xp
        n = int(radius.shape[0])
        span = self.domain_hi - self.domain_lo
        # the cell size (it bounds the sub-steps) from all particles, on every rank alike
        n_all, r_max = self.ranks.extent(n, float(radius.max()) if n else 0.0)
        cell = max(2.0 * (r_max + 0.5 * self.d_d), 1e-300)
        dims = np.maximum(np.floor(span / cell).astype(np.int64), 1)
        while dims.prod() > max(8 * n_all, 64):  # dilute: coarser cells, same correctness
            cell *= 1.26
            dims = np.maximum(np.floor(span / cell).astype(np.int64), 1)
        cell = max(cell, float(np.max(span / dims)))  # the cells cover the box
        inv_cell = 1.0 / cell
        lo = xp.asarray(self.domain_lo)
        dims_d = xp.asarray(dims)
        key = xp.zeros(n, dtype=np.int64)
        cell_key_body(be, n, x=x, lo=lo, inv_cell=inv_cell, dims=dims_d, n=n, key=key)
        order = xp.argsort(key)
        ncell = int(dims.prod())
        cell_start = xp.searchsorted(key[order] // max(n, 1), xp.arange(ncell + 1, dtype=np.int64))
        return lo, inv_cell, dims_d, cell, cell_start, order

    # --- one step --------------------------------------------------------------------
    def step(self, t: float, dt: float, x, radius, pid, liquid, spray, u_cells=None,
             grid_lo=None, grid_h=None) -> dict[str, int]:
        """Advance the spray from ``t`` to ``t + dt`` [s] among the particles.

        Particles (device arrays, frozen during the step): x (N, 3) [m], radius (N,) [m],
        pid (N,) int64 (recorded in the events); updated in place: liquid (N,) [kg] and
        spray (N, 3) [received mass kg, hits, wetted fraction].  On an MPI rank
        (:attr:`ranks`) only its first ``ranks.n_owned(N)`` rows are hit.  Gas: u_cells
        (nx, ny, nz, 3) [m/s] cell-centred on the grid grid_lo (3,), grid_h (3,) [m];
        None: still gas.  Returns this step's counts (created, on_particles, on_walls,
        lost).
        """
        be, xp = self.be, self.be.xp
        k = self.ranks.n_owned(int(radius.shape[0]))
        x, radius, pid, liquid, spray = x[:k], radius[:k], pid[:k], liquid[:k], spray[:k]
        created = self._create(t, dt)
        lo, inv_cell, dims, cell, cell_start, cell_particles = self._particle_grid(x, radius)
        sub = min(self.substep_length, cell)
        if u_cells is None:
            gas, g_lo, g_h, has_gas = self._no_gas, self._no_grid, self._no_grid, 0
        else:
            if u_cells.ndim != 4 or u_cells.shape[3] != 3:
                raise ValueError(f"u_cells must be (nx, ny, nz, 3), got {tuple(u_cells.shape)}")
            g_h_host = np.asarray(grid_h, dtype=np.float64).reshape(3)
            sub = min(sub, 0.5 * float(g_h_host.min()))
            gas, has_gas = u_cells, 1
            g_lo = xp.asarray(np.asarray(grid_lo, dtype=np.float64).reshape(3))
            g_h = xp.asarray(g_h_host)
        droplet_step_body(be, self.m, x=self.x, v=self.v, d=self.d, mass=self.mass,
            t_born=self.t_born, alive=self.alive, fate=self._fate, hit=self._hit, t_hit=self._t_hit,
            sub_hit=self._sub_hit, s_hit=self._s_hit, t=float(t), dt=float(dt), p_x=x, p_r=radius,
            p_id=pid, cell_lo=lo, inv_cell=inv_cell, dims=dims, cell_start=cell_start,
            cell_particles=cell_particles, wall_type=self._wall_type,
            wall_params=self._wall_params, dom_lo=self._dom_lo, dom_hi=self._dom_hi, u_cells=gas,
            g_lo=g_lo, g_h=g_h, has_gas=has_gas, rho_g=self.rho_g, mu_g=self.mu_g,
            gravity=self._gravity, substep_length=float(sub), max_substeps=self.max_substeps)
        event_pid = self._agree(pid) if self.ranks.collective else None
        out = self._account(pid, radius, liquid, spray, event_pid)
        out["created"] = created
        self.steps += 1
        if self.compact_every > 0 and self.steps % self.compact_every == 0:
            self.compact()
        return out

    def _agree(self, pid):
        """Collective (a decomposed run, every rank flying all droplets among its owned
        particles): each droplet's first event over the ranks (``ranks.first_events``)
        written into every rank's droplet arrays alike (fate, time, position, velocity;
        ``hit`` the local row where this rank owns the particle hit, else -1).  Returns
        the removed droplets' particle ids (slot order, -1 for walls and exits)."""
        be, xp = self.be, self.be.xp
        h = be.to_host
        rem = xp.nonzero(self._fate[:self.m] >= 0)[0]
        fate = h(self._fate[rem]).astype(np.int64)
        row = h(self._hit[rem]).astype(np.int64)
        ident = row.copy()
        on_p = fate == FATE_PARTICLE
        if np.any(on_p):
            ident[on_p] = h(pid[xp.asarray(row[on_p])])
        win, mine = self.ranks.first_events({
            "slot": h(rem).astype(np.int64), "sub": h(self._sub_hit[rem]), "s": h(self._s_hit[rem]),
            "fate": fate, "id": ident, "row": row, "t": h(self._t_hit[rem]),
            "x": h(self.x[rem]), "v": h(self.v[rem])})
        if win["slot"].size:
            slots = xp.asarray(win["slot"])
            self._fate[slots] = xp.asarray(win["fate"].astype(np.int8))
            self._hit[slots] = xp.asarray(np.where((win["fate"] == FATE_PARTICLE) & ~mine, -1,
                                                   win["row"]))
            self._t_hit[slots] = xp.asarray(win["t"])
            self.x[slots] = xp.asarray(win["x"])
            self.v[slots] = xp.asarray(win["v"])
            self.alive[slots] = 0
        return np.where(win["fate"] == FATE_PARTICLE, win["id"], -1)

    def _account(self, pid, radius, liquid, spray, event_pid=None) -> dict[str, int]:
        """Host side of a step: events, particle deposits, wall and overspray tallies.
        ``event_pid``: the removed droplets' particle ids agreed over the ranks
        (:meth:`_agree`; deposits then only on this rank's rows, ``hit >= 0``)."""
        be, xp = self.be, self.be.xp
        removed = xp.nonzero(self._fate[:self.m] >= 0)[0]
        n_rem = int(removed.shape[0])
        out = {"on_particles": 0, "on_walls": 0, "lost": 0}
        if n_rem == 0:
            return out
        fate_d = self._fate[removed]
        hit_d = self._hit[removed]
        on_p = fate_d == FATE_PARTICLE
        if event_pid is not None:
            on_p &= hit_d >= 0  # the particles hit on another rank are deposited there
        hit_p = hit_d[on_p]
        if int(hit_p.shape[0]):
            particles, hits = xp.unique(hit_p, return_counts=True)
            deposit_on_particles_body(be, int(particles.shape[0]), particle=particles,
                hits=hits.astype(np.int64), m_d=self.m_d, footprint=self.footprint, radius=radius,
                liquid=liquid, spray=spray)
        fate = be.to_host(fate_d).astype(np.int8)
        hit = be.to_host(hit_d)
        pid_h = np.full(n_rem, -1, dtype=np.int64) if event_pid is None else event_pid
        if event_pid is None and int(hit_p.shape[0]):
            pid_h[fate == FATE_PARTICLE] = be.to_host(pid[hit_p])
        wall = np.where(fate == FATE_WALL, hit, -1).astype(np.int64)
        if self.n_walls:
            self.wall_hits += np.bincount(wall[wall >= 0], minlength=self.n_walls)
        x_rem = be.to_host(self.x[removed])
        self._events.append({"t_born": be.to_host(self.t_born[removed]),
                             "t_removed": be.to_host(self._t_hit[removed]),
                             "fate": fate, "pid": pid_h, "wall": wall, "x": x_rem})
        on_w = fate == FATE_WALL
        if self.wall_sink is not None and np.any(on_w):
            took = self.wall_sink(wall[on_w], x_rem[on_w], self.m_d)
            self.counts["on_wall_films"] += int(np.count_nonzero(took))
        for key, code in (("on_particles", FATE_PARTICLE), ("on_walls", FATE_WALL),
                          ("lost", FATE_LOST)):
            out[key] = int(np.count_nonzero(fate == code))
            self.counts[key] += out[key]
        return out

    # --- results ---------------------------------------------------------------------
    def ledger(self) -> dict[str, float]:
        """Liquid mass balance [kg] (and droplet counts ``n_*``): ``sprayed = on_particles
        + on_walls + airborne + lost`` (exact in counts; ``residual`` is the mass
        round-off), plus ``overspray_ratio`` (:func:`overspray_ratio`)."""
        c = self.counts
        out = {"n_sprayed": c["sprayed"], "n_on_particles": c["on_particles"],
               "n_on_walls": c["on_walls"], "n_airborne": self.n_airborne, "n_lost": c["lost"],
               "n_on_wall_films": c.get("on_wall_films", 0)}
        for key in ("sprayed", "on_particles", "on_walls", "airborne", "lost", "on_wall_films"):
            out[key] = out["n_" + key] * self.m_d
        out["residual"] = out["sprayed"] - (out["on_particles"] + out["on_walls"]
                                            + out["airborne"] + out["lost"])
        out["overspray_ratio"] = overspray_ratio(c["sprayed"], c["on_particles"])
        return out

    def wall_films(self) -> dict[str, dict[str, float]]:
        """Liquid deposited per wall: ``{name: {"mass": kg, "count": droplets}}`` (not
        binned over the wall's area)."""
        return {name: {"mass": int(n) * self.m_d, "count": int(n)}
                for name, n in zip(self.wall_names, self.wall_hits)}

    def drain_events(self) -> dict[str, np.ndarray]:
        """Removal events since the last drain, in removal order (host arrays):
        t_born, t_removed [s], fate (0 particle, 1 wall, 2 left domain) int8, pid (-1 if
        not a particle) int64, wall index (-1) int64, x (n, 3) removal position [m].
        Existence time = t_removed - t_born (004 Fig 12)."""
        ev = self._events
        self._events = []
        empty = {"t_born": np.zeros(0), "t_removed": np.zeros(0), "fate": np.zeros(0, np.int8),
                 "pid": np.zeros(0, np.int64), "wall": np.zeros(0, np.int64), "x": np.zeros((0, 3))}
        if not ev:
            return empty
        return {k: np.concatenate([e[k] for e in ev]) for k in _EVENT_FIELDS}

    def airborne(self) -> dict[str, np.ndarray]:
        """Host copies of the flying droplets: x, v (n, 3), d, mass, t_born (n,)."""
        be = self.be
        keep = self.be.xp.nonzero(self.alive[:self.m])[0]
        return {name: be.to_host(getattr(self, name)[keep]) for name in ("x", "v", "d", "mass", "t_born")}

    # --- restart ---------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything an exact restart needs: droplet slots in use, carry, counters,
        wall tallies, undrained events and the RNG state (JSON string)."""
        be = self.be
        d = {f"droplet_{name}": be.to_host(getattr(self, name)[:self.m]).copy()
             for name in _DROPLET_ARRAYS}
        pending = self.drain_events()
        self._events = [pending] if pending["fate"].shape[0] else []
        d.update({f"event_{k}": v.copy() for k, v in pending.items()})
        d["wall_hits"] = self.wall_hits.copy()
        d["scalars"] = json.dumps({"m": self.m, "capacity": self.capacity, "carry": self.carry,
                                   "steps": self.steps, "counts": self.counts,
                                   "rng": self.rng.bit_generator.state})
        return d

    def load_state_dict(self, d: dict) -> None:
        """Inverse of :meth:`state_dict` (bit-exact)."""
        s = json.loads(str(d["scalars"]))
        self._allocate(int(s["capacity"]))
        self.m = int(s["m"])
        for name in _DROPLET_ARRAYS:
            getattr(self, name)[:self.m] = self.be.asarray(np.asarray(d[f"droplet_{name}"]))
        self.carry = float(s["carry"])
        self.steps = int(s["steps"])
        self.counts = {"on_wall_films": 0, **{k: int(v) for k, v in s["counts"].items()}}
        self.rng.bit_generator.state = s["rng"]
        self.wall_hits = np.asarray(d["wall_hits"], dtype=np.int64).copy()
        ev = {k: np.asarray(d[f"event_{k}"]).copy() for k in _EVENT_FIELDS}
        self._events = [ev] if ev["fate"].shape[0] else []
