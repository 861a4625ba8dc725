"""Two-way CFD-DEM coupling: one gas step every N DEM steps (DESIGN.md §3 coupling).

Scheme of one coupling interval, starting at DEM step k (particles at t_k, gas at t_k):

1. void fraction of the particles at t_k -> eps_g(t_k + T) of the gas step (its change
   is the ∂eps/∂t of the continuity equation); 001 eq (3);
2. interpolate the gas (old velocity, new eps) to the particles, drag coefficients
   beta_i from the closure at the current slip; cell beta_c and source s_c = sum beta_i
   v_i with the same weights (001 eq (4));
3. gas step of length T = n dt_DEM with beta implicit (cfd/momentum.py);
4. interpolate the new gas velocity and pressure gradient to the particles: the DEM
   steps k+1 .. k+n see F = beta_i (u_g - v) (implicit in the kicks, dem/integrator.py)
   and -V_p grad p (in ``f_ext``, buoyancy included).

n is ``coupling.substeps``, reduced when the gas time step (``GasSolver.stable_dt``) is
shorter than n dt_DEM: with the explicit gas schemes that is the CFL bound of the
fastest cell (``numerics.cfl``, the nozzle jets); with ``time_scheme = "semi_implicit"``
it is an accuracy bound, the Courant number ``numerics.implicit_cfl`` (default 2:
tests/test_semi_implicit.py measures the resulting error against the explicit step on
a nozzle jet), so n = min(substeps, floor(C_impl h / (|u|_max dt_DEM))).  Everything the
next interval needs is in the particle state (beta, u_gas, f_ext) and the gas state, so a checkpoint at any step restarts exactly.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .drag.registry import drag_model_id
from .exchange import gas_to_particle_body, momentum_balance
from .gas_fields import CellGasFields
from .voidfraction import VoidFraction

log = logging.getLogger(__name__)


@dataclass
class CouplingSettings:
    """drag: closure name (coupling/drag); void_fraction: 'centre' | 'divided' |
    'smoothed'; substeps: most DEM steps per gas step; eps_min: lower clip of eps_g;
    pressure_force: apply -V_p grad p; mean_diameter: <d> [m] for lb_polydisperse
    (None: number mean of the particles at the first gas step that has particles: the
    start, or the first one after a pour into an empty apparatus)."""

    drag: str = "gidaspow"
    void_fraction: str = "divided"
    substeps: int = 50
    eps_min: float = 0.3
    pressure_force: bool = True
    mean_diameter: float | None = None


def number_mean_diameter(xp, radius, exact: bool = False) -> float | None:
    """<d> = 2 sum(r_i) / N [m], the number mean of the radii ``radius`` (N,) [m] (an
    ``xp`` array; a host one with ``exact``), None for N = 0.

    exact=False: the pairwise mean of the array module (the <d> taken at the start, as
    granulab always took it: the runs that start with particles unchanged to the bit);
    exact=True: 2 (r_min + fsum(r_i - r_min) / N), which does not depend on the order of
    the particles (the same on one process and on any number of ranks, whatever their
    rows) and is exactly 2 r for equal radii (the <d> taken later, after a pour)."""
    n = int(radius.shape[0])
    if not n:
        return None
    if not exact:
        return float(2.0 * xp.mean(radius))
    r = np.asarray(radius, dtype=np.float64)
    r0 = float(r.min())
    return 2.0 * (r0 + math.fsum(r - r0) / n)


class CFDDEMCoupler:
    """Couples a :class:`~granulab.cfd.GasSolver` and a :class:`~granulab.dem.solver.DEMSolver`."""

    def __init__(self, gas, dem, state, settings: CouplingSettings, dt_dem: float):
        self.dem = dem
        self.state = state
        self.settings = settings
        self.dt = float(dt_dem)
        be = gas.backend
        self.be = be
        self.drag_id = drag_model_id(settings.drag)
        self.bind_gas(gas, gas.model.open_fraction)
        self.rho_g = float(gas.model.gas.density)
        self.mu_g = float(gas.model.gas.viscosity)
        self._rho_gravity = tuple(self.rho_g * float(v) for v in gas.model.gravity)
        state.add_gas_arrays()  # f_ext, u_gas, drag_beta, eps_p: per-particle arrays of the state
        self.next_gas_step = 0
        self.last_substeps = 0
        self.gas_steps = 0
        #: <d> [m] of the drag closures: configured, else taken once (None until then)
        self.d_mean = settings.mean_diameter
        #: (exact: bool) -> the particles' number-mean diameter [m], None without
        #: particles (:func:`number_mean_diameter`): of the state; under MPI a collective
        #: over the ranks' owned particles (the same value on every rank)
        self.mean_diameter_now = self._state_mean_diameter
        self._cell_fields = None  # (gas step, cell velocity, cell pressure gradient)
        dem.coupled = 1

    def bind_gas(self, gas, open_fraction) -> None:
        """Couple to ``gas`` (a GasSolver) whose grid's cells have the geometric open
        fraction ``open_fraction`` (its grid's shape; the case's, before ``solid_below``):
        the void-fraction pieces, cell fields and open volumes of its grid (a new gas
        grid of the same run, e.g. the slab of an MPI rank: parallel/slabcoupling.py)."""
        xp, g = self.be.xp, gas.grid
        self.gas = gas
        self.vf = self.make_void_fraction(g)
        self.fields = CellGasFields(g, gas.flags, self.be)
        phi = np.asarray(open_fraction, dtype=float).ravel()
        self.open_volume = xp.asarray(phi * g.cell_volume)            # (ncell,) [m^3]
        self._inv_open = xp.asarray(np.where(phi > 0.0, 1.0 / np.maximum(phi * g.cell_volume, 1e-300), 0.0))
        self._open = xp.asarray(phi > 0.0)
        self._cell_fields = None

    def make_void_fraction(self, g) -> VoidFraction:
        """The :class:`VoidFraction` of grid ``g`` with the coupling's model and clip."""
        s = self.settings
        return VoidFraction(self.be, s.void_fraction, g.origin, g.spacing, g.shape, eps_min=s.eps_min)

    def _state_mean_diameter(self, exact: bool) -> float | None:
        st = self.state
        if exact:
            return number_mean_diameter(np, self.be.to_host(st.radius), exact=True)
        return number_mean_diameter(self.be.xp, st.radius)

    def _ensure_mean_diameter(self, at_start: bool = False) -> None:
        """<d> for lb_polydisperse: the configured value, else the particles' number mean
        at the start, or, when the run starts empty, at the first gas step that has
        particles (a pour: the order-free mean, :func:`number_mean_diameter`), kept from
        then on (and in the checkpoint).  Collective under MPI until it is taken (every
        rank calls it at the same steps)."""
        if self.d_mean is None:
            d = self.mean_diameter_now(not at_start)
            if d is not None:
                self.d_mean = float(d)
                log.info("coupling: <d> = %r m, the number-mean particle diameter at step %d "
                         "(coupling.mean_diameter not set)", self.d_mean, int(self.state.step_count))

    # ------------------------------------------------------------------ pieces
    def _gas_fraction(self):
        """(ncell,) eps_g of the current particle positions, 1 in closed cells."""
        xp = self.be.xp
        solid = self.vf.solid_volume()
        eps = xp.clip(1.0 - solid * self._inv_open, self.settings.eps_min, 1.0)
        return xp.where(self._open, eps, 1.0)

    @property
    def eps_p(self):
        """(N,) gas fraction at the particles of the last interpolation: the state's
        ``eps_p`` (a per-particle array of the state, so that a re-sort, a pour or an
        MPI migration moves it with its particle; held here until issue 17, it stayed in
        the old row order after a re-sort and the thermal subsystem read another
        particle's value)."""
        return self.state.eps_p

    def _interpolate(self, update_beta: bool) -> None:
        st, xp = self.state, self.be.xp
        g = self.gas
        eps = g.grid.interior(g.eps_new if g._eps_pending else g.eps_old).reshape(-1)
        if self._cell_fields is None or self._cell_fields[0] != g.step_count:
            # the gas changes only in its steps: compute once per gas step, reuse until the next
            self._cell_fields = self._step_fields()
        _, u, gp = self._cell_fields
        self._u_cell = u
        gas_to_particle_body(self.be, st.n, cell=self.vf.cell, weight=self.vf.weight,
            eps_cell=xp.ascontiguousarray(eps), u_cell=u, gradp_cell=gp, v=st.v, radius=st.radius,
            drag_id=self.drag_id, rho_g=self.rho_g, mu_g=self.mu_g,
            d_mean=float(self.d_mean) if self.d_mean is not None else 0.0,  # None: no particles yet
            pressure_force=int(self.settings.pressure_force), update_beta=int(update_beta),
            beta_p=st.drag_beta, u_gas=st.u_gas, f_ext=st.f_ext, eps_p=st.eps_p)

    def _step_fields(self):
        """(gas step, cell velocity (ncell, 3) [m/s], cell pressure gradient (ncell, 3)
        [Pa/m]) of the gas's last step, with the gas fraction and beta of that step."""
        g = self.gas
        eps_step = g.grid.interior(g.eps_old)
        return (g.step_count, self.fields.velocity(g.vel, eps_step),
                self.fields.pressure_gradient(g.pressure, eps_step, g.beta, self._rho_gravity))

    def gas_cells(self):
        """(u (nx, ny, nz, 3) cell-centred gas velocity [m/s], grid origin (3,), spacing (3,)
        [m]) of the last gas step (for the spray droplets).  After a restore, before the
        next gas step, they are computed from the restored gas: the fields the run that
        wrote the checkpoint held (the droplets flew through still gas there before)."""
        if self._cell_fields is None:
            self._cell_fields = self._step_fields()
        g = self.gas.grid
        return (self._cell_fields[1].reshape(*g.shape, 3), np.asarray(g.origin, float),
                np.asarray(g.spacing, float))

    def _cell_exchange(self):
        """(beta_c (ncell,) [kg/m^3/s], s_c (ncell, 3) [N/m^3]) from the particles."""
        st, xp = self.state, self.be.xp
        vals = xp.empty((st.n, 4))
        vals[:, 0] = st.drag_beta
        vals[:, 1:] = st.drag_beta[:, None] * st.v
        cell = self.vf.distribute(vals) * self._inv_open[:, None]
        return cell[:, 0], cell[:, 1:]

    def substeps_now(self) -> int:
        """DEM steps of the next gas step: ``substeps``, fewer if the gas CFL needs it."""
        n_cfl = int(math.floor(self.gas.stable_dt() / self.dt * (1.0 + 1e-12)))
        return max(1, min(int(self.settings.substeps), n_cfl))

    # ------------------------------------------------------------------ public
    def start(self) -> None:
        """Initial gas fraction (no time derivative) and gas forces on the particles."""
        st = self.state
        self._ensure_mean_diameter(at_start=True)
        self.vf.update(st.x, st.radius)
        self.gas.initialize_gas_fraction(self._gas_fraction().reshape(self.gas.grid.shape))
        self._interpolate(update_beta=True)

    def due(self, step: int) -> bool:
        return step >= self.next_gas_step

    def exchange(self, step: int) -> None:
        """One coupling interval from DEM step ``step``: gas step, then new particle forces."""
        st, g = self.state, self.gas
        self._ensure_mean_diameter()
        self.vf.update(st.x, st.radius)
        shape = g.grid.shape
        g.set_gas_fraction(self._gas_fraction().reshape(shape))
        f_old = st.f_ext.copy()
        self._interpolate(update_beta=True)
        beta_c, s_c = self._cell_exchange()
        g.beta[...] = beta_c.reshape(shape)
        src = g.momentum_source
        for c in range(3):
            src[c][...] = s_c[:, c].reshape(shape)
        n = self.substeps_now()
        g.step(n * self.dt)
        self._interpolate(update_beta=False)
        # the forces of step k were computed with the old f_ext: swap it in now
        st.force += st.f_ext - f_old
        self.next_gas_step = step + n
        self.last_substeps = n
        self.gas_steps += 1

    def momentum_balance(self):
        """Host ((3,), (3,)): drag on the particles and momentum source on the gas [N]
        for the current state and cell velocities (equal and opposite to round-off)."""
        st, xp = self.state, self.be.xp
        self._ensure_mean_diameter()
        self.vf.update(st.x, st.radius)
        self._interpolate(update_beta=True)
        beta_c, s_c = self._cell_exchange()
        on_p, on_g = momentum_balance(xp, st.drag_beta, st.u_gas, st.v, beta_c, s_c,
                                      self._u_cell, self.open_volume)
        return self.be.to_host(on_p), self.be.to_host(on_g)

    # ------------------------------------------------------------------ restart
    def state_dict(self) -> tuple[dict, dict]:
        """(arrays, meta) for a checkpoint: the gas state and the coupling clock."""
        gs = self.gas.state_dict()
        arrays = {f"gas_{k}": v for k, v in gs.items() if isinstance(v, np.ndarray)}
        meta = {k: v for k, v in gs.items() if not isinstance(v, np.ndarray)}
        meta.update(next_gas_step=self.next_gas_step, gas_steps=self.gas_steps,
                    d_mean=self.d_mean, last_substeps=self.last_substeps)
        return arrays, meta

    def load_state_dict(self, arrays: dict, meta: dict) -> None:
        gs = {k[4:]: v for k, v in arrays.items() if k.startswith("gas_")}
        gs.update({k: meta[k] for k in ("time", "step", "dt_prev", "rate")})
        self.gas.load_state_dict(gs)
        st = self.state
        if "eps_p" not in arrays and "coupling_eps_p" in arrays:
            # a checkpoint of granulab before issue 17 (eps_p held by the coupler, in the
            # rows of the checkpointed state)
            old = np.asarray(arrays["coupling_eps_p"], dtype=np.float64)
            if old.shape == (st.n,):
                st.eps_p[...] = self.be.xp.asarray(old)
        self.next_gas_step = int(meta["next_gas_step"])
        self.gas_steps = int(meta["gas_steps"])
        d = meta.get("d_mean")
        self.d_mean = None if d is None else float(d)  # None: not taken yet (no particles)
        self.last_substeps = int(meta["last_substeps"])
        self._cell_fields = None
        # the void-fraction pieces follow from the restored positions
        self.vf.update(self.state.x, self.state.radius)
