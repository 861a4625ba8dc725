"""DEM model and solver: ``DEMModel.state()`` allocates, ``DEMSolver.step(state, dt)``
advances one velocity-Verlet step (DESIGN.md principle 4: no I/O in the solver)."""
from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..backend import Backend
from ..errors import SimulationDiverged
from .contact.cohesion import interaction_range
from .bridges import WET_WIDTH, bridge_exchange_body
from .contact.liquid_bridge import LB_WIDTH
from .contact.registry import C_LB, C_NONE, history_width
from .forces import MODELS_WIDTH, dem_force_body, dem_gather_body, wall_near_body
from .integrator import kick_body, kick_drift_body
from .materials import Material
from .mesh_walls import MeshSet
from .state import ParticleState
from .wall_film import CG_WIDTH, WallFilmCells, wall_cell_exchange_body
from .walls import WallSet

log = logging.getLogger(__name__)


@dataclass
class DEMModel:
    """Everything the DEM needs besides the particle state.

    pp : (n_mat, n_mat, PAIR_WIDTH) pair table; models : (normal, tangential, rolling)
    ids; cohesion : cohesion model id (:data:`.contact.registry.COHESION_MODELS`);
    gravity (3,) [m/s^2]; walls : WallSet; domain_lo/hi (3,) [m]: a particle
    outside stops the run; skin [m]: neighbour-list skin; resort_every: re-sort the
    particles by cell every that many rebuilds.
    """

    materials: list[Material]
    pp: np.ndarray
    models: tuple[int, int, int]
    walls: WallSet
    domain_lo: np.ndarray
    domain_hi: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    skin: float = 1e-4
    resort_every: int = 10
    meshes: MeshSet | None = None
    cohesion: int = C_NONE
    #: edge [m] of the wall film cells (liquid bridges only, :mod:`.wall_film`)
    wall_cell_size: float = 0.01
    #: seconds spent building (walls, particles, checks_and_state), set by build_dem
    build_timings: dict = field(default_factory=dict)

    @property
    def model_ids(self) -> tuple[int, int, int, int]:
        """(normal, tangential, rolling, cohesion) ids, the kernels' ``models`` array."""
        return (*self.models[:3], self.cohesion)

    @property
    def history_width(self) -> int:
        return history_width(self.model_ids)

    @property
    def reach(self) -> float:
        """Interaction range [m]: the largest gap at which a pair is computed (0.0 dry)."""
        return interaction_range(self.cohesion, self.pp)

    @property
    def wet(self) -> bool:
        """True with liquid bridges (the cohesion model ``liquid_bridge``)."""
        return self.cohesion == C_LB

    def state(self, backend: Backend, n: int) -> ParticleState:
        st = ParticleState(backend, n, len(self.walls), self.history_width, self.skin,
                           self.resort_every, mesh=self.meshes is not None and len(self.meshes) > 0,
                           reach=self.reach)
        if self.wet:  # liquid held in bridges and the wet tallies (declared by the wet subsystem)
            st.add_array("bridge_liquid")
            st.add_array("wet_tally", (WET_WIDTH,))
            st.contacts.lb_col = self.history_width - LB_WIDTH
        return st


class DEMSolver:
    """Velocity Verlet + cell-list neighbours + gathered contact forces."""

    def __init__(self, model: DEMModel, backend: Backend):
        self.model = model
        self.be = backend
        xp = backend.xp
        self.pp = xp.asarray(model.pp)
        ids = tuple(int(m) for m in model.model_ids)
        assert len(ids) == MODELS_WIDTH
        #: the force kernel's model ids, a compile-time constant of its generated source
        self.models = ids
        #: at most this many steps from one exact (host-read) skin check to the next; the
        #: steps between are skipped on a proven bound (:meth:`needs_rebuild`).  1 = every
        #: step (the CPU default: a host read is free there); GPUs skip up to 7 of 8
        self.check_every = max(1, int(os.environ.get(
            "GRANULAB_REBUILD_CHECK_EVERY", "1" if backend.name == "cpu" else "8")))
        self.reach = model.reach
        self.gravity = xp.asarray(np.asarray(model.gravity, dtype=np.float64))
        self._upload_walls()
        self.forces_ready = False
        #: 1 when a gas acts on the particles (implicit drag in the kicks; coupling sets it)
        self.coupled = 0
        self.wet = model.wet
        self._no_wet = (xp.zeros(0), xp.zeros((0, WET_WIDTH)))
        #: the wall film cells (liquid bridges only): layout on the host, and on the device
        #: their liquid ``wall_film (K,)`` [kg] (the wet subsystem's state), their areas
        #: and the cell pass's scratch
        self.cells = None
        self.wall_film = xp.zeros(0)
        self.cell_area = xp.zeros(0)
        self.cell_grid = xp.zeros((0, CG_WIDTH))
        if self.wet:
            self.cells = WallFilmCells(model.walls, model.meshes, model.domain_lo,
                                       model.domain_hi, model.wall_cell_size)
            self.wall_film = xp.asarray(self.cells.initial_film(model.pp, model.walls.material))
            self.cell_area = xp.asarray(self.cells.area)
            self.cell_grid = xp.asarray(self.cells.grid)
            self._cell_req = xp.zeros(self.cells.n)

    def _upload_walls(self, meshes: bool = True) -> None:
        """Copy the wall arrays (and, if ``meshes``, the triangles and their grid) to the
        device."""
        xp = self.be.xp
        w = self.model.walls
        self.wall_type = xp.asarray(w.type)
        self.wall_params = xp.asarray(w.params)
        self.wall_kin = xp.asarray(w.kin)
        self.wall_mat = xp.asarray(w.material)
        if not meshes:
            return
        m = self.model.meshes or MeshSet([], 1.0, 1.0)
        self.tri = xp.asarray(m.tri)
        self.tri_wall = xp.asarray(m.tri_wall)
        self.m_lo = xp.asarray(m.lo)
        self.m_inv_cell = float(m.inv_cell)
        self.m_dims = xp.asarray(np.asarray(m.dims, dtype=np.int64))
        self.m_cell_start = xp.asarray(m.cell_start)
        self.m_tri_index = xp.asarray(m.tri_index)

    # ------------------------------------------------------------------------------
    def rebuild_neighbors(self, state: ParticleState) -> None:
        """Bin, optionally re-sort, rebuild the contact list; check for blow-up."""
        xp = self.be.xp
        nl = state.contacts
        if state.n == 0:
            nl.valid = True
            return
        lo = self.be.to_host(xp.min(state.x, axis=0))
        hi = self.be.to_host(xp.max(state.x, axis=0))
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            bad = self.be.to_host(xp.any(~xp.isfinite(state.x), axis=1))
            k = int(np.argmax(bad))
            raise SimulationDiverged(
                f"non-finite particle position at t = {state.time:.6g} s (step "
                f"{state.step_count}): particle id {int(self.be.to_host(state.pid)[k])}; "
                "the time step is probably too large for the forces (contact or drag)")
        dlo, dhi = self.model.domain_lo, self.model.domain_hi
        if np.any(lo < dlo) or np.any(hi > dhi):
            xh = self.be.to_host(state.x)
            out = np.any((xh < dlo) | (xh > dhi), axis=1)
            k = int(np.argmax(out))
            pid = int(self.be.to_host(state.pid)[k])
            vk = self.be.to_host(state.v)[k]
            raise SimulationDiverged(
                f"{int(out.sum())} particle(s) left the domain {dlo.tolist()}..{dhi.tolist()} m "
                f"at t = {state.time:.6g} s (step {state.step_count}); e.g. particle id {pid} "
                f"at {xh[k].tolist()} m with velocity {vk.tolist()} m/s. Check the walls "
                "enclose the particles, and the time step and forces")
        r_max = float(xp.max(state.radius))
        order = nl.build(state.x, r_max, lo, hi)
        resort = nl.resort_every > 0 and nl.rebuilds % nl.resort_every == 0
        if resort:
            state.permute(order)
        nl.finish_build(state.x, state.radius, order, resort)
        nl.disp_bound = 0.0  # x_ref = x now; the speed bound of this step's check stays
        nl.since_check = 0
        self.update_wall_mask(state)

    def update_wall_mask(self, state: ParticleState) -> None:
        """Which walls each particle may touch until the next rebuild."""
        walls = self.model.walls
        always = 0
        for k in walls.translating:
            if k < 63:
                always |= 1 << k
        if len(walls) > 63:
            always = -1  # all bits: more walls than the mask holds are always evaluated
        wall_near_body(self.be, state.n, x=state.x, radius=state.radius, reach=self.reach + self.model.skin,
            wall_type=self.wall_type, wall_params=self.wall_params, always=always,
            wall_near=state.wall_near)

    def compute_forces(self, state: ParticleState, dt: float, time: float | None = None) -> None:
        """Forces and torques at the current positions (at ``time`` [s], default
        state.time: the angle of rotating walls' film cells): owned pairs, walls, meshes
        (pass 1), the partners' shares (pass 2), and with liquid bridges the wall cell
        pass (:func:`.wall_film.wall_cell_exchange_body`) and the film-bridge exchange
        (:func:`.bridges.bridge_exchange_body`)."""
        nl = state.contacts
        liquid, wet = (state.liquid, state.wet_tally) if self.wet else self._no_wet
        wetfrac = getattr(state, "wetted_fraction", self._no_wet[0])
        dem_force_body(self.be, state.n, x=state.x, v=state.v, w=state.w, radius=state.radius,
            mass=state.mass, inertia=state.inertia, mat=state.material, force=state.force,
            torque=state.torque, f_ext=state.f_ext, nbr_start=nl.start, nbr_j=nl.j, hist=nl.hist,
            touch=nl.touch, share=nl.share, coll=state.coll, pp=self.pp, models=self.models, dt=dt,
            gravity=self.gravity, wall_type=self.wall_type, wall_params=self.wall_params,
            wall_kin=self.wall_kin, wall_mat=self.wall_mat, hist_w=state.hist_w,
            slot_wall=state.slot_wall, wall_tally=state.wall_tally, tri=self.tri,
            tri_wall=self.tri_wall, m_lo=self.m_lo, m_inv_cell=self.m_inv_cell, m_dims=self.m_dims,
            m_cell_start=self.m_cell_start, m_tri_index=self.m_tri_index, slot_tri=state.slot_tri,
            hist_m=state.hist_m, wall_near=state.wall_near, reach=self.reach, liquid=liquid,
            wet=wet, wetfrac=wetfrac, wall_film=self.wall_film, cell_area=self.cell_area,
            cell_grid=self.cell_grid, time=float(state.time if time is None else time),
            pid=state.pid, n_counted=self.own_rows(state))
        dem_gather_body(self.be, state.n, x=state.x, v=state.v, w=state.w, radius=state.radius,
            force=state.force, torque=state.torque, nbr_start=nl.start, in_start=nl.in_start,
            in_k=nl.in_k, touch=nl.touch, share=nl.share, coll=state.coll)
        if self.wet and state.n:
            wall_cell_exchange_body(self.be, 1, n=self.own_rows(state), wall_film=self.wall_film,
                req=self._cell_req, wet=state.wet_tally, hist_w=state.hist_w,
                hist_m=state.hist_m, c=nl.lb_col)
        if self.wet:
            bridge_exchange_body(self.be, state.n, liquid=state.liquid,
                bridge_liquid=state.bridge_liquid, wet=state.wet_tally, nbr_start=nl.start,
                in_start=nl.in_start, in_k=nl.in_k, hist=nl.hist, hist_w=state.hist_w,
                hist_m=state.hist_m, c=nl.lb_col)

    def own_rows(self, state: ParticleState) -> int:
        """The particles 0 .. n-1 that are this process's own: all of them (the
        decomposition layer, :mod:`granulab.parallel`: its owned rows, the ghosts after
        them).  The cell pass books their wall bridges on the wall film cells (a ghost's
        are booked by its owner), and a pair with a partner beyond them counts in the
        CT_NOW contact tallies on one side only (:func:`.forces.dem_force_body`)."""
        return state.n

    def needs_rebuild(self, state: ParticleState) -> bool:
        """After the drift: does the contact list need a rebuild (a particle moved more
        than skin/2)?  The decomposition layer (:mod:`granulab.parallel`) overrides this
        to decide for all ranks together.

        With :attr:`check_every` > 1 the host reads the displacements only on the steps
        it cannot prove safe (GPU readiness: no host synchronisation on the others).
        Why no contact is missed -- the decision is the every-step check's at every step:

        * an exact check at step s reads D = max_i |x_i - x_ref_i|, V = max_i |v_i|
          (v at t + dt/2), A = max_i |F_i| / m_i and, with a gas, U = max_i |u_gas,i|,
          and sets the speed bound v_b = 2 max(V + A k dt, U, V_wall), k =
          check_every, V_wall the fastest wall surface point in the domain (a wall or
          a jet can drive a particle at rest up to its speed);
        * each later step may be skipped while D + sum(dt) v_b <= skin/2 and at most
          k - 1 in a row.  If every particle's drift speed stays below v_b (the premise),
          each displacement stays below skin/2 (triangle inequality), so the every-step
          check would not rebuild there either: the same rebuild steps, the same list,
          bit-identical results;
        * the premise is not trusted: on a skipped step the drift kernel evaluates the
          exact criterion disp2 > (skin/2)^2 per particle and sets a device flag
          (:func:`.integrator.kick_drift_body`); the next exact check reads it with D,
          and a set flag (a rebuild the every-step check would have made) stops the run
          with :class:`SimulationDiverged` instead of going on with a list that may miss
          a contact.
        """
        nl = state.contacts
        if self.check_every <= 1:
            return nl.needs_rebuild(state.x, disp2_ready=True)
        if not nl.valid:
            nl.v_bound = None
            return True
        if nl.skip_check:
            return False
        return self._exact_check(state)

    def _plan_rebuild_check(self, state: ParticleState, dt: float) -> int:
        """Before the drift: 1 if this step's skin check is skipped (and the drift kernel
        is to watch the exact criterion instead), else 0 (see :meth:`needs_rebuild`)."""
        nl = state.contacts
        nl.skip_check = False
        if (self.check_every <= 1 or not nl.valid or nl.v_bound is None or dt != nl.check_dt
                or nl.since_check >= self.check_every - 1):
            return 0
        bound = nl.disp_bound + dt * nl.v_bound
        # (1 - 1e-9): the kernel's rounded disp2 may exceed the exact bound by ulps
        if bound > 0.5 * nl.skin * (1.0 - 1e-9):
            return 0
        nl.disp_bound = bound
        nl.since_check += 1
        nl.skip_check = True
        nl.checks_skipped += 1
        return 1

    def _wall_speed(self) -> float:
        """The fastest surface point of any wall inside the domain [m/s] (host):
        |v| + |omega| times the largest distance from its axis point to a domain corner."""
        kin = self.model.walls.kin
        if kin.shape[0] == 0:
            return 0.0
        lo, hi = self.model.domain_lo, self.model.domain_hi
        corners = np.array([[a[0], b[1], c[2]] for a in (lo, hi) for b in (lo, hi) for c in (lo, hi)])
        reach = np.max(np.linalg.norm(corners[None, :, :] - kin[:, None, 6:9], axis=2), axis=1)
        return float(np.max(np.linalg.norm(kin[:, 0:3], axis=1)
                            + np.linalg.norm(kin[:, 3:6], axis=1) * reach))

    def _exact_check(self, state: ParticleState) -> bool:
        """One host read of max disp2, max |v|^2, max (|F|/m)^2 and the stale flag; sets
        the bound of the next steps; True when the list needs a rebuild."""
        xp = self.be.xp
        nl = state.contacts
        n = state.n
        if n == 0:
            return False
        vv = state.v[:n]
        ff = state.force[:n]
        uu = state.u_gas[:n] if self.coupled and state.u_gas.shape[0] >= n else vv[:0]
        red = self.be.to_host(xp.stack([
            xp.max(nl._disp2[:n]), xp.max(xp.sum(vv * vv, axis=1)),
            xp.max(xp.sum(ff * ff, axis=1) / (state.mass[:n] * state.mass[:n])),
            nl.stale[0].astype(np.float64),
            xp.max(xp.sum(uu * uu, axis=1)) if uu.shape[0] else xp.zeros(())]))
        if red[3] != 0.0:
            nl.stale[0] = 0
            raise SimulationDiverged(
                f"neighbour list: a particle moved more than skin/2 = {0.5 * nl.skin:.3g} m "
                f"on a step whose rebuild check was skipped (t = {state.time:.6g} s, step "
                f"{state.step_count}); its contacts may have been missed. A particle "
                "accelerated faster than the bound assumes: set GRANULAB_REBUILD_CHECK_EVERY=1 "
                "(check every step)")
        d2max = float(red[0])
        nl.disp_bound = math.sqrt(max(d2max, 0.0))
        v_own = math.sqrt(float(red[1])) + math.sqrt(float(red[2])) * self.check_every * nl.check_dt
        nl.v_bound = 2.0 * max(v_own, math.sqrt(float(red[4])), self._wall_speed())
        nl.since_check = 0
        nl.exact_checks += 1
        return d2max > (0.5 * nl.skin) ** 2

    def exchange_halo(self, state: ParticleState) -> None:
        """After the drift, before the forces: nothing on one process; the decomposition
        layer (:mod:`granulab.parallel`) refreshes its ghost particles here."""

    def initialize(self, state: ParticleState, dt: float) -> None:
        """Forces at the initial positions (needed by the first half kick).  A valid
        contact list given with the state (``--from DIR --contacts``) is kept, but the
        wall mask (which walls each particle may touch, set at a rebuild) is computed
        here: without it every wall contact would be skipped until the first rebuild."""
        if not state.contacts.valid:
            self.rebuild_neighbors(state)
        else:
            self.update_wall_mask(state)
        self.compute_forces(state, dt)
        self.forces_ready = True

    def step(self, state: ParticleState, dt: float) -> None:
        """Advance ``state`` by one time step ``dt`` [s]."""
        if not self.forces_ready:
            self.initialize(state, dt)
        be = self.be
        nl = state.contacts
        watch = self._plan_rebuild_check(state, dt)
        nl.check_dt = dt
        kick_drift_body(be, state.n, x=state.x, v=state.v, w=state.w, force=state.force,
            torque=state.torque, mass=state.mass, inertia=state.inertia, fixed=state.fixed, dt=dt,
            x_ref=nl.x_ref, disp2=nl._disp2, coupled=self.coupled, drag_beta=state.drag_beta,
            u_gas=state.u_gas, lim2=(0.5 * nl.skin) ** 2, watch=watch, stale=nl.stale)
        walls_moved = self.model.walls.advance(dt)
        mesh_moved = self.model.meshes is not None and self.model.meshes.advance(dt, self.model.walls.kin)
        if walls_moved or mesh_moved:
            self._upload_walls(meshes=mesh_moved)
        self.exchange_halo(state)
        if self.needs_rebuild(state):
            self.rebuild_neighbors(state)
        self.compute_forces(state, dt, state.time + dt)
        kick_body(be, state.n, v=state.v, w=state.w, force=state.force, torque=state.torque,
            mass=state.mass, inertia=state.inertia, fixed=state.fixed, dt=dt, coupled=self.coupled,
            drag_beta=state.drag_beta, u_gas=state.u_gas)
        state.time += dt
        state.step_count += 1
