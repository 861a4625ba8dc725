"""Particle state: structure of arrays on the backend's device, SI units.

Per-particle arrays (N = number of particles, n_w = number of walls, H = history width):

=============== ============ =======================================================
x, v, w         (N, 3)       position [m], velocity [m/s], angular velocity [rad/s]
force, torque   (N, 3)       total force [N] / torque [N m] of the last evaluation
f_ext           (N, 3)       with a gas only (:meth:`add_gas_arrays`): external force [N]
                             (-V_p grad p; held between gas steps); else shape (0, 3)
u_gas           (N, 3)       with a gas only: gas velocity at the particle [m/s]
drag_beta       (N,)         with a gas only: drag coefficient beta_p [kg/s]: F_drag =
                             beta_p (u_gas - v), integrated implicitly in the kicks
eps_p           (N,)         with a gas only: gas fraction at the particle [-] (of the last
                             gas step; the drag and the thermal transfer correlations)
radius          (N,)         [m] (polydisperse)
mass, inertia   (N,)         [kg], [kg m^2] (solid sphere: 2/5 m r^2)
material        (N,) int32   material index into the pair table
fixed           (N,) int8    1 = not integrated
pid             (N,) int64   stable particle id (survives re-sorting and removal)
coll            (N, 17) f32  particle-particle collisions: count, sum impact speed [m/s],
                             counts per impact-speed bin (dem.forces.COLL_BINS log bins),
                             owned pair contacts now: number, sum |F_n|, sum |F_t| [N]
liquid          (N,)         liquid mass on the particle [kg] (spray issues)
temperature     (N,)         [K] (heat transfer issue)
residence       (N, 4)       with a spray only (:meth:`add_array`): spray-zone time inside
                             [s], exits, first entry, last exit [s] (:mod:`granulab.spray`)
spray           (N, 3)       with a spray only: liquid received [kg] (cumulative), spray
                             hits (droplets or spray events), wetted surface fraction [-]
slot_wall       (N, KW) int32 wall of each wall-contact history slot (-1 = free);
                             KW = min(n_w, dem.forces.WALL_SLOTS)
hist_w          (N, KW, H)   particle-wall tangential (+ rolling) spring of each slot
wall_tally      (N, n_w, 4)  per wall: impacts, sum impact speed, current normal and
                             tangential force [N]
slot_tri        (N, S) int32 triangle of each mesh-contact history slot (-1 = free)
hist_m          (N, S, H)    mesh-contact springs (S = MESH_SLOTS, 0 if no mesh)
=============== ============ =======================================================

Models and analysis probes register further per-particle arrays with :meth:`add_array`;
subsystems declare theirs as fields (:class:`granulab.subsystems.FieldSpec`) and the run
allocates them here (docs/fields.md lists them all).

The contact list with its history (:class:`~granulab.dem.neighbors.NeighborList`) is
part of the state too: an exact restart needs it.
"""
from __future__ import annotations

import numpy as np

from ..backend import Backend
from .forces import COLL_WIDTH, WALL_SLOTS, WALL_TALLY_WIDTH
from .mesh_walls import MESH_SLOTS
from .neighbors import NeighborList

FIELDS_3 = ("x", "v", "w", "force", "torque")
FIELDS_1 = ("radius", "mass", "inertia", "liquid", "temperature")
# the gas-particle exchange arrays (:meth:`ParticleState.add_gas_arrays`)
GAS_FIELDS = {"f_ext": (3,), "u_gas": (3,), "drag_beta": (), "eps_p": ()}
GAS_FILL = {"eps_p": 1.0}  # a particle the gas has not been interpolated to yet: clear gas
FIELDS_INT = {"material": np.int32, "fixed": np.int8, "pid": np.int64}


class ParticleState:
    """All per-particle arrays plus the contact list (see module docstring)."""

    def __init__(self, backend: Backend, n: int, n_walls: int, history_width: int,
                 skin: float, resort_every: int = 10, mesh: bool = False,
                 reach: float = 0.0):
        xp = backend.xp
        self.be = backend
        self.n = n
        self.n_walls = n_walls
        self.H = history_width
        for name in FIELDS_3:
            setattr(self, name, xp.zeros((n, 3)))
        for name in FIELDS_1:
            setattr(self, name, xp.zeros(n))
        for name, dt in FIELDS_INT.items():
            setattr(self, name, xp.zeros(n, dtype=dt))
        for name, shape in GAS_FIELDS.items():  # placeholders until a gas is coupled
            setattr(self, name, xp.zeros((0, *shape)))
        self.coll = xp.zeros((n, COLL_WIDTH), dtype=np.float32)  # counts exact to 2^24
        nw = max(n_walls, 1)
        kw = min(nw, WALL_SLOTS)
        self.slot_wall = xp.full((n, kw), -1, dtype=np.int32)
        self.hist_w = xp.zeros((n, kw, history_width))
        self.wall_tally = xp.zeros((n, nw, WALL_TALLY_WIDTH), dtype=np.float32)  # counts exact to 2^24
        ns = MESH_SLOTS if mesh else 0
        self.slot_tri = xp.full((n, ns), -1, dtype=np.int32)
        self.hist_m = xp.zeros((n, ns, history_width))
        self.wall_near = xp.zeros(n, dtype=np.int64)
        self._extra: dict[str, tuple[tuple[int, ...], object, float]] = {}
        self.contacts = NeighborList(backend, n, history_width, skin, resort_every,
                                     reach=reach)
        self.time = 0.0
        self.step_count = 0

    # --- per-particle array bookkeeping ---------------------------------------------
    def particle_array_names(self) -> list[str]:
        return [*FIELDS_3, *FIELDS_1, *FIELDS_INT, "coll", "slot_wall", "hist_w",
                "wall_tally", "slot_tri", "hist_m", "wall_near", *self._extra]

    def add_gas_arrays(self) -> None:
        """Allocate f_ext, u_gas, drag_beta (zero) and eps_p (one) for a gas coupling: a
        DEM-only run does not hold them (the kernels see empty arrays and skip those
        terms).  Registered arrays: re-sorted, resized, migrated between MPI ranks and
        checkpointed with the particles, so row i is always particle i's."""
        for name, shape in GAS_FIELDS.items():
            if name not in self._extra:
                delattr(self, name)
                self.add_array(name, shape, fill=GAS_FILL.get(name, 0.0))

    def add_array(self, name: str, shape: tuple[int, ...] = (), dtype=np.float64,
                  fill: float = 0.0) -> None:
        """Register one more per-particle array ``name`` of shape (N, *shape) (an analysis
        probe's or a model's), filled with ``fill``: it is then re-sorted, resized,
        checkpointed and restored with the others."""
        if name in self._extra:
            return
        if hasattr(self, name):
            raise ValueError(f"particle array {name!r} exists already")
        self._extra[name] = (tuple(shape), dtype, fill)
        setattr(self, name, self.be.xp.full((self.n, *shape), fill, dtype=dtype))

    def permute(self, order) -> None:
        """Reorder every per-particle array: new i = old order[i] (re-sorting)."""
        for name in self.particle_array_names():
            a = getattr(self, name)
            setattr(self, name, a[order])
        # contacts.x_ref is reset to x by the rebuild that follows every re-sort

    def resize(self, keep, new: dict[str, np.ndarray] | None = None) -> None:
        """Keep the particles ``keep`` (device or host int array of indices, in order) and
        append the particles in ``new`` (host arrays: positions, radii, density, and
        optionally material, velocities, pids).  Contact history of kept pairs survives;
        the next step rebuilds the neighbour list."""
        xp = self.be.xp
        keep = xp.asarray(keep, dtype=np.int64)
        n_new = 0 if new is None else len(new["radii"])
        rows = self.new_rows(new) if n_new else None
        for name in self.particle_array_names():
            a = getattr(self, name)[keep]
            if n_new:
                a = xp.concatenate([a, xp.asarray(rows[name])])
            setattr(self, name, a)
        n_keep = int(keep.shape[0])
        self.contacts.resize(keep, n_new)
        self.n = n_keep + n_new
        self.contacts.valid = False

    def new_rows(self, new: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Host rows of every per-particle array for the particles ``new`` (as
        :meth:`resize` takes them, which appends these rows): fill values, then
        position, radius, mass, inertia, material, velocity, id (the MPI layer inserts
        a pour's particles as rows of the rank that owns them,
        :mod:`granulab.parallel.flow`)."""
        r = np.asarray(new["radii"], dtype=np.float64)
        k = r.shape[0]
        rows = {}
        for name in self.particle_array_names():
            a = getattr(self, name)
            pad = np.zeros((k,) + tuple(a.shape[1:]), dtype=a.dtype)
            if name in ("slot_tri", "slot_wall"):
                pad[...] = -1
            elif name in self._extra and self._extra[name][2] != 0:
                pad[...] = self._extra[name][2]
            rows[name] = pad
        rho = np.broadcast_to(np.asarray(new["density"], dtype=np.float64), r.shape)
        m = rho * 4.0 / 3.0 * np.pi * r ** 3
        rows["x"][...] = np.asarray(new["positions"], dtype=np.float64).reshape(k, 3)
        rows["radius"][...] = r
        rows["mass"][...] = m
        rows["inertia"][...] = 0.4 * m * r ** 2
        if "material" in new:
            rows["material"][...] = np.asarray(new["material"], dtype=np.int32)
        if "velocities" in new:
            rows["v"][...] = np.asarray(new["velocities"], dtype=np.float64).reshape(k, 3)
        rows["pid"][...] = np.asarray(new["pids"], dtype=np.int64)
        return rows

    def set_particles(self, positions, radii, density, material=None, velocities=None,
                      pids=None) -> None:
        """Fill from host arrays: positions (N,3) [m], radii (N,) [m], density (N,) or
        scalar [kg/m^3]; solid spheres."""
        xp = self.be.xp
        r = np.asarray(radii, dtype=np.float64)
        rho = np.broadcast_to(np.asarray(density, dtype=np.float64), r.shape)
        m = rho * 4.0 / 3.0 * np.pi * r ** 3
        self.x[...] = xp.asarray(np.asarray(positions, dtype=np.float64))
        self.radius[...] = xp.asarray(r)
        self.mass[...] = xp.asarray(m)
        self.inertia[...] = xp.asarray(0.4 * m * r ** 2)
        if material is not None:
            self.material[...] = xp.asarray(np.asarray(material, dtype=np.int32))
        if velocities is not None:
            self.v[...] = xp.asarray(np.asarray(velocities, dtype=np.float64))
        self.pid[...] = xp.asarray(np.arange(self.n, dtype=np.int64) if pids is None
                                   else np.asarray(pids, dtype=np.int64))
        self.contacts.valid = False

    # --- derived quantities ------------------------------------------------------------
    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy [J]."""
        xp = self.be.xp
        return float(0.5 * xp.sum(self.mass * xp.sum(self.v ** 2, axis=1))
                     + 0.5 * xp.sum(self.inertia * xp.sum(self.w ** 2, axis=1)))

    def nbytes(self) -> int:
        """Device memory held by the state [bytes]."""
        total = sum(int(getattr(self, n).nbytes) for n in self.particle_array_names())
        return total + self.contacts.nbytes()

    def to_host(self) -> dict[str, np.ndarray]:
        """Every array (and the contact list) as NumPy, for checkpoints and output."""
        be = self.be
        d = {name: be.to_host(getattr(self, name)) for name in self.particle_array_names()}
        nl = self.contacts
        d.update({"nl_start": be.to_host(nl.start), "nl_j": be.to_host(nl.j),
                  "nl_hist": be.to_host(nl.hist), "nl_touch": be.to_host(nl.touch),
                  "nl_x_ref": be.to_host(nl.x_ref)})
        return d

    def load_host(self, d: dict[str, np.ndarray], time: float, step: int,
                  contacts_valid: bool) -> None:
        """Inverse of :meth:`to_host` (exact restart).  A registered array (:meth:`add_array`)
        missing from ``d`` -- a field declared after the checkpoint was written -- starts
        at its fill value."""
        xp = self.be.xp
        if "touch_w" in d:  # checkpoint with one wall-history row per wall: to slots
            d = dict(d)
            d["slot_wall"], d["hist_w"] = _wall_slots(np.asarray(d.pop("touch_w")),
                                                      np.asarray(d["hist_w"]),
                                                      int(self.slot_wall.shape[1]))
        n = int(np.asarray(d["x"]).shape[0])
        for name in self.particle_array_names():
            if name not in d and name in self._extra:
                # a field registered after the checkpoint was written: its fill value
                shape, dtype, fill = self._extra[name]
                setattr(self, name, xp.full((n, *shape), fill, dtype=dtype))
                continue
            setattr(self, name, xp.asarray(d[name]))
        start, j, hist, touch = d["nl_start"], d["nl_j"], d["nl_hist"], d["nl_touch"]
        if "nl_mirror" in d:  # checkpoint of the full (both-direction) list: keep owner slots
            start, j, hist, touch = _owner_slots(np.asarray(start), np.asarray(j),
                                                 np.asarray(hist), np.asarray(touch))
        self.n = int(self.x.shape[0])
        self.contacts.load(start, j, hist, touch, d["nl_x_ref"], contacts_valid)
        self.time = time
        self.step_count = step


def _owner_slots(start: np.ndarray, j: np.ndarray, hist: np.ndarray, touch: np.ndarray):
    """The half list (j > owner) of a full CSR list saved by granulab <= 0.1 checkpoints:
    the owner slots hold each pair's springs and contact flag."""
    n = start.shape[0] - 1
    owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(start))
    keep = j.astype(np.int64) > owner
    new_start = np.zeros(n + 1, dtype=np.int64)
    new_start[1:] = np.cumsum(np.bincount(owner[keep], minlength=n))
    return new_start, j[keep], hist[keep], np.minimum(touch[keep], 1).astype(np.int8)


def _wall_slots(touch_w: np.ndarray, hist_w: np.ndarray, kw: int):
    """(slot_wall (N, kw), hist_w (N, kw, H)) from per-wall flags (N, n_w) and springs
    (N, n_w, H) of granulab <= 0.1 checkpoints: the touching walls in wall order."""
    n, nw = touch_w.shape
    slot = np.full((n, kw), -1, dtype=np.int32)
    hist = np.zeros((n, kw, hist_w.shape[2]))
    fill = np.zeros(n, dtype=np.int64)
    for wi in range(nw):
        take = (touch_w[:, wi] != 0) & (fill < kw)
        rows = np.nonzero(take)[0]
        slot[rows, fill[rows]] = wi
        hist[rows, fill[rows]] = hist_w[rows, wi]
        fill[rows] += 1
    return slot, hist
