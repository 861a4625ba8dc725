"""Gas-phase solver: owns the device state and advances it one fractional step.

``GasSolver(model, backend).step(dt)`` never does I/O and, after construction,
neither allocates nor copies between host and device inside the step (reductions
return scalars).  The coupling code writes ε_g (``set_gas_fraction``), β, the
momentum source and the scalar sources into the device arrays exposed as interior
views (``beta``, ``momentum_source``, ``heat_source``, ``vapour_source``) or directly
in the padded layout described in grid.py.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from granulab.backend import Backend, get_backend

from .boundary import InletZone
from .grid import cell_centred_velocity
from .krylov import gmres
from .errors import CFDDivergenceError, CFDInputError, PressureSolveError
from .model import GasModel
from .momentum import (continuity_balance, momentum_predictor, upwind_product,
                       velocity_correction)
from .pressure import PressureSolver
from .scalars import scalar_boundary_flow, scalar_transport
from .stencil import FLUID, OUTLET, scheme_code
from .turbulence import make_turbulence_model

log = logging.getLogger(__name__)


@dataclass
class Diagnostics:
    """Per-step numbers for the run loop.

    continuity_residual : max over cells of |Σ face mass fluxes + storage - source|
        divided by the largest per-cell sum of |fluxes| + |storage| + |source| [-]
    pressure_iterations : CG iterations of the pressure solve
    pressure_residual : its final relative residual ||b - A x||₂ / ||b||₂
    max_cfl : max over cells of Σ_d max|u_d| Δt / h_d of the new velocity
    """

    step: int
    time: float
    dt: float
    pressure_iterations: int
    pressure_residual: float
    continuity_residual: float
    max_cfl: float


@dataclass
class FluidState:
    """Gas state on the device.  Cell arrays are padded (N,), face arrays (3N,).

    velocity : face velocity [m/s]; pressure [Pa]; eps_g : gas fraction [-];
    temperature [K]; humidity : vapour mass fraction [-]; beta : interphase coefficient
    [kg/m³/s]; momentum_source [N/m³] (3 cell blocks); heat_source [W/m³];
    vapour_source [kg/m³/s]; nu_eff : ν + ν_t [m²/s].
    """

    velocity: object
    pressure: object
    eps_g: object
    temperature: object
    humidity: object
    beta: object
    momentum_source: object
    heat_source: object
    vapour_source: object
    nu_eff: object


def inner_cells(grid, flags: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Padded index of the gas cell next to each boundary face (flat face indices) of
    ``grid`` with the cell ``flags`` (host, padded)."""
    N = grid.n_padded
    cell = faces % N
    p = grid.padded_shape
    stride = np.array([p[1] * p[2], p[2], 1])[faces // N]
    return np.where(flags[cell] == FLUID, cell, cell + stride)


class GasSolver:
    """Volume-averaged incompressible gas (model A) on a staggered grid."""

    def __init__(self, model: GasModel, backend: Backend | None = None):
        self.model = model
        self.backend = backend or get_backend("auto")
        be = self.backend
        xp = be.xp
        grid = model.grid
        self.grid = grid
        arr = model.arrays
        N = grid.n_padded
        gas = model.gas
        self.rho = float(gas.density)
        self.nu = float(gas.kinematic_viscosity)
        self.dims = be.asarray(grid.dims)
        self.h = be.asarray(grid.spacing_array)
        self.flags = be.asarray(arr.flags)
        self.open_fraction = be.asarray(arr.open_fraction)
        # inlet velocities sit on boundary faces, wall velocities on ghost cells of the
        # other components, jet scalars in interior cells: disjoint, so one array each
        overlap = (arr.inlet_flux != 0.0) & (arr.wall_velocity != 0.0)
        assert not np.any(overlap), "inlet and wall velocities overlap"
        self.face_bc = be.asarray(arr.inlet_flux + arr.wall_velocity)
        # inlet zones with a schedule: their faces, and their flux at the peak value
        self._scheduled = self._scheduled_zones(arr.zones)
        self._inlet_factor: dict[str, float] = {}
        self.mass_source = be.asarray(arr.mass_source)
        self.jet_momentum = be.asarray(arr.jet_momentum)
        jets = arr.mass_source > 0.0
        self.temperature_bc = be.asarray(np.where(jets, arr.jet_temperature, arr.temperature_bc))
        self.humidity_bc = be.asarray(np.where(jets, arr.jet_humidity, arr.humidity_bc))
        # state
        vel = np.zeros(3 * N)
        for c in range(3):
            grid.face_values(vel, c)[...] = model.initial_velocity[c]
        self.vel = be.asarray(vel)
        self.vel_star = xp.zeros(3 * N)
        # the semi-implicit momentum system in coefficient form (momentum.py mode 3):
        # C (7, 3N) and const (3N,), and the product's output; (7, 1) / (1,) stand-ins
        # for the explicit step, which never touches them
        if model.semi_implicit:
            self._coef = xp.zeros((7, 3 * N))
            self._const = xp.zeros(3 * N)
            self._product = xp.zeros(3 * N)
        else:
            self._coef = xp.zeros((7, 1))
            self._const = xp.zeros(1)
            self._product = None
        self.momentum_sweeps = 0
        self.history = xp.zeros(3 * N)
        self.conductance = xp.zeros(3 * N)
        self.pressure = be.asarray(arr.pressure_bc.copy())
        self.correction = xp.zeros(N)
        self.rhs = xp.zeros(N)
        self.eps_old = xp.ones(N)
        self.eps_new = xp.ones(N)
        self.beta_array = xp.zeros(N)
        self.source = xp.zeros(3 * N)
        self.nu_eff = xp.full(N, self.nu)
        self.temperature = xp.full(N, float(model.initial_temperature))
        self.humidity = xp.full(N, float(model.initial_humidity))
        self._temperature_new = xp.full(N, float(model.initial_temperature))
        self._humidity_new = xp.full(N, float(model.initial_humidity))
        self.heat_source_array = xp.zeros(N)
        self.vapour_source_array = xp.zeros(N)
        self.pressure_solver = self._make_pressure_solver()
        #: work arrays of the continuity balance (the pressure solver's, free then)
        ps = self.pressure_solver
        self._scratch = (ps.z, ps.p, ps.q)
        self.turbulence = make_turbulence_model(model.turbulence, **model.turbulence_params)
        self.momentum_scheme = scheme_code(model.momentum_scheme, "numerics.momentum_scheme")
        self.scalar_scheme = scheme_code(model.scalar_scheme, "numerics.scalar_scheme")
        self.time = 0.0
        self.step_count = 0
        self._dt_prev = 0.0
        self._eps_pending = False
        self._inlet_rate = self._boundary_rate()
        self._source_accel = float(np.linalg.norm(model.gravity)) + self._maxima(
            np.abs(arr.jet_momentum))[0] / self.rho
        self._rate = self._inlet_rate
        self.last: Diagnostics | None = None
        #: cumulative boundary flows of the scalars (the thermal ledgers): None = not
        #: tracked; else {"temperature"|"humidity": [in, out]} [q m^3] relative to
        #: scalar_flow_ref, accumulated by _transport_scalars (cfd/scalars.scalar_boundary_flow)
        self.scalar_flows: dict[str, list[float]] | None = None
        self.scalar_flow_ref = {"temperature": 0.0, "humidity": 0.0}

    # ------------------------------------------------------------ hooks
    # (one process: the whole grid; parallel/slabgas.py overrides them for a rank's slab)
    def _make_pressure_solver(self) -> PressureSolver:
        """The pressure solver of the projection step, reading :attr:`conductance`."""
        flags = self.model.arrays.flags
        return PressureSolver(self.grid, flags == FLUID, self.backend, self.model.pressure,
                              self.conductance, singular=not bool(np.any(flags == OUTLET)))

    def _scheduled_zones(self, zones: dict) -> list:
        """[(zone, its faces, their flux at the zone's peak value)] of the scheduled inlet
        zones; ``zones``: {name: (flat face indices, weights)} of this solver's grid."""
        be, out = self.backend, []
        for b in self.model.boundaries:
            if isinstance(b, InletZone) and b.schedule:
                faces = np.asarray(zones[b.name][0], dtype=np.int64)
                out.append((b, be.asarray(faces), be.asarray(self.model.arrays.inlet_flux[faces])))
        return out

    def _refresh(self, *arrays) -> None:
        """Make the given state arrays consistent after a stage wrote them (no-op here)."""

    def _maxima(self, *arrays) -> list[float]:
        """[max of each array] over the whole padded layout (non-empty arrays)."""
        return [float(a.max()) for a in arrays]

    def _sums(self, *arrays) -> list[float]:
        """[sum of each array] over the whole padded layout."""
        return [float(self.backend.xp.sum(a)) for a in arrays]

    def _dots(self, basis, w):
        """basis @ w (the Gram-Schmidt products of :func:`.krylov.gmres`)."""
        return basis @ w

    def _norm(self, v) -> float:
        """|v|_2 (:func:`.krylov.gmres`)."""
        return float(self.backend.xp.linalg.norm(v))

    def _pressure_coefficients(self) -> None:
        """The pressure solver's coefficients from the predictor's conductances."""
        self.pressure_solver.update_coefficients()

    def _solve_pressure(self) -> tuple[int, float]:
        """(iterations, residual) of the pressure correction φ (:attr:`correction`) of
        the right-hand side :attr:`rhs`."""
        return self.pressure_solver.solve(self.rhs, self.correction)

    def _global(self, *names: str) -> tuple:
        """(grid, model, [arrays]) of the whole domain for the output methods: the named
        state arrays (device) on the whole grid."""
        return self.grid, self.model, [getattr(self, n) for n in names]

    # ------------------------------------------------------------ coupling access
    @property
    def beta(self):
        """(nx, ny, nz) view of the interphase coefficient β [kg/m³/s] (writable)."""
        return self.grid.interior(self.beta_array)

    @property
    def momentum_source(self):
        """(3, nx, ny, nz) explicit momentum source s [N/m³] (writable views)."""
        return [self.grid.interior(self.source[c * self.grid.n_padded:(c + 1) * self.grid.n_padded])
                for c in range(3)]

    @property
    def heat_source(self):
        """(nx, ny, nz) view of the gas heat source [W/m³] (writable)."""
        return self.grid.interior(self.heat_source_array)

    @property
    def vapour_source(self):
        """(nx, ny, nz) view of the vapour mass source [kg/m³/s] (writable)."""
        return self.grid.interior(self.vapour_source_array)

    @property
    def eps_g(self):
        """(nx, ny, nz) view of the current gas fraction."""
        return self.grid.interior(self.eps_old)

    def initialize_gas_fraction(self, eps_g) -> None:
        """Set ε_g (nx, ny, nz) now, without a time derivative (initial condition)."""
        self.grid.interior(self.eps_old)[...] = eps_g
        self.grid.interior(self.eps_new)[...] = eps_g
        self._eps_pending = False

    def set_face_velocity(self, c: int, values) -> None:
        """Set velocity component ``c`` on its faces (shape of grid.face_values) [m/s]
        (initial condition; boundary faces are overwritten by the boundary conditions)."""
        block = self.grid.face_values(self.vel, c)
        values = np.asarray(values, dtype=float)
        block[...] = self.backend.asarray(values)
        self._rate += float(np.max(np.abs(values), initial=0.0)) / self.grid.spacing[c]
        self._dt_prev = 0.0

    def face_velocity(self, c: int) -> np.ndarray:
        """Host copy of velocity component ``c`` on its faces (shape of face_values)."""
        return np.array(self.grid.face_values(self.backend.to_host(self.vel), c))

    def set_gas_fraction(self, eps_g) -> None:
        """Gas fraction ε_g (nx, ny, nz, device array) at the *end* of the next step;
        its change over the step is the ∂ε_g/∂t of the continuity equation."""
        self.grid.interior(self.eps_new)[...] = eps_g
        self._eps_pending = True

    def apply_inlet_schedules(self, time: float) -> None:
        """Scale each scheduled inlet zone to its value at ``time`` [s]."""
        for zone, faces, peak_flux in self._scheduled:
            peak = zone.peak_value
            factor = zone.value_at(time) / peak if peak > 0.0 else 0.0
            if self._inlet_factor.get(zone.name) != factor:
                self.face_bc[faces] = peak_flux * factor
                self._inlet_factor[zone.name] = factor

    # ------------------------------------------------------------ time step
    def _boundary_rate(self) -> float:
        """CFL rate [1/s] the inlets impose (used before any velocity exists)."""
        arr = self.model.arrays
        h = min(self.grid.spacing)
        # the gas enters an inlet face through the open part of its inner cell: u = q / phi
        faces = np.flatnonzero(arr.inlet_flux)
        u_in = 0.0
        if faces.size:
            phi = np.maximum(arr.open_fraction[self._inner_cells(faces)], 1e-3)
            u_in = float(np.max(np.abs(arr.inlet_flux[faces]) / phi))
        # a jet cell settles where its momentum source S balances the momentum flux
        # ρ u² A leaving it: u ≈ sqrt(S h / ρ)
        s_jet = float(np.max(np.abs(arr.jet_momentum), initial=0.0))
        u_jet = math.sqrt(s_jet * h / self.rho)
        return max(u_in, u_jet) / h

    def _inner_cells(self, faces: np.ndarray) -> np.ndarray:
        """Padded index of the gas cell next to each boundary face (flat face indices)."""
        return inner_cells(self.grid, self.model.arrays.flags, faces)

    def stable_dt(self) -> float:
        """Largest dt allowed by the CFL target, explicit diffusion and dt_max [s]."""
        m = self.model
        h = np.asarray(self.grid.spacing)
        dt = m.dt_max
        rate = max(self._rate, self._inlet_rate)
        cfl = m.target_cfl
        if rate > 0.0:
            dt = min(dt, cfl / rate)
        nu_max = self._maxima(self.nu_eff)[0]
        if m.semi_implicit:
            kappa = 0.0  # momentum diffusion implicit; the scalars sub-cycle (_scalar_substeps)
        else:
            kappa = max(nu_max, m.gas.thermal_diffusivity, m.gas.vapour_diffusivity)
        if kappa > 0.0:
            dt = min(dt, 0.9 / (4.0 * kappa * float(np.sum(1.0 / h**2))))
        # body forces and jet sources must not accelerate the gas past the CFL target
        g = self._source_accel
        if g > 0.0:
            dt = min(dt, math.sqrt(2.0 * cfl * float(h.min()) / g))
        return dt

    def step(self, dt: float | None = None) -> Diagnostics:
        """Advance the gas by one fractional step of ``dt`` [s] (None: stable_dt())."""
        if dt is None:
            dt = self.stable_dt()
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise CFDInputError("dt", dt, "a finite time step > 0 s")
        be = self.backend
        xp = be.xp
        grid = self.grid
        m = self.model
        self.apply_inlet_schedules(self.time)
        if not self._eps_pending:
            xp.copyto(self.eps_new, self.eps_old)
        self._refresh(self.eps_new, self.beta_array, self.source, self.heat_source_array,
                      self.vapour_source_array)
        if self.turbulence.update(be, grid, self.nu_eff, self.vel, self.flags, self.dims,
                                  self.h, self.nu):
            self._refresh(self.nu_eff)
        inv_rho = 1.0 / self.rho
        kw = self.predictor_arguments(dt)
        if m.semi_implicit:
            self._semi_implicit_predictor(kw)
        else:
            momentum_predictor(be, grid.n_face_threads, w=self.vel, vel_star=self.vel_star,
                               mode=0, **kw)
        self._refresh(self.vel_star, self.conductance, self.history)
        self._pressure_coefficients()
        res, scale, rate = self._scratch
        continuity_balance(be, grid.n_cells, vel=self.vel_star, eps_old=self.eps_old,
            eps_new=self.eps_new, open_frac=self.open_fraction, mass_source=self.mass_source,
            flags=self.flags, dims=self.dims, h=self.h, dt=dt, inv_rho=inv_rho, mode=0,
            out_a=self.rhs, out_b=scale, out_c=rate)
        iterations, residual = self._solve_pressure()
        if not math.isfinite(residual):
            raise CFDDivergenceError(
                "NaN or Inf in the pressure equation (check ε_g > 0, β and the sources)",
                step=self.step_count + 1, time=self.time + dt, max_cfl=self._rate * dt)
        if not (residual <= m.pressure.tolerance):
            raise PressureSolveError(iterations=iterations, residual=residual,
                                     tolerance=m.pressure.tolerance, step=self.step_count + 1)
        velocity_correction(be, grid.n_face_threads, vel=self.vel, vel_star=self.vel_star,
            G=self.conductance, phi=self.correction, pressure=self.pressure, eps_new=self.eps_new,
            open_frac=self.open_fraction, flags=self.flags, dims=self.dims, h=self.h, dt=dt,
            rho=self.rho)
        self._refresh(self.vel, self.pressure)
        # diagnostics (work arrays of the pressure solver are free now)
        continuity_balance(be, grid.n_cells, vel=self.vel, eps_old=self.eps_old,
            eps_new=self.eps_new, open_frac=self.open_fraction, mass_source=self.mass_source,
            flags=self.flags, dims=self.dims, h=self.h, dt=dt, inv_rho=inv_rho, mode=1, out_a=res,
            out_b=scale, out_c=rate)
        max_res, max_scale, max_rate = self._maxima(res, scale, rate)
        if m.transport_scalars:
            n_sub = self._scalar_substeps(dt, max_rate) if m.semi_implicit else 1
            for _ in range(n_sub):
                self._transport_scalars(dt / n_sub)
        cont = max_res / max_scale if max_scale > 0.0 else 0.0
        cfl = max_rate * dt
        self.step_count += 1
        self.time += dt
        self._dt_prev = dt
        self._rate = max_rate
        self.eps_old, self.eps_new = self.eps_new, self.eps_old
        self._eps_pending = False
        diag = Diagnostics(self.step_count, self.time, dt, iterations, residual, cont, cfl)
        self.last = diag
        if not (math.isfinite(cfl) and math.isfinite(cont)):
            raise CFDDivergenceError("NaN or Inf in the gas velocity", step=self.step_count,
                                     time=self.time, max_cfl=cfl)
        if cfl > m.abort_cfl:
            raise CFDDivergenceError(
                f"Courant number above {m.abort_cfl:g} (numerics.cfl_abort); reduce dt "
                f"(stable_dt() = {self.stable_dt():.3g} s)", step=self.step_count,
                time=self.time, max_cfl=cfl)
        return diag

    def predictor_arguments(self, dt: float) -> dict:
        """The keyword arguments of :func:`~.momentum.momentum_predictor` (but ``w``,
        ``vel_star`` and ``mode``) for a step of ``dt`` [s] from the current state: the
        device arrays themselves, the AB2 weights from the previous step's dt."""
        m = self.model
        if m.time_scheme == "ab2" and self._dt_prev > 0.0:
            r = dt / self._dt_prev
            c_new, c_old = 1.0 + 0.5 * r, 0.5 * r
        else:
            c_new, c_old = 1.0, 0.0
        gx, gy, gz = (float(v) for v in m.gravity)
        return dict(vel=self.vel, hist=self.history, G=self.conductance, pressure=self.pressure,
                    eps_old=self.eps_old, eps_new=self.eps_new, open_frac=self.open_fraction,
                    beta=self.beta_array, source=self.source, jet_momentum=self.jet_momentum,
                    mass_source=self.mass_source, nu_eff=self.nu_eff, flags=self.flags,
                    face_bc=self.face_bc, coef=self._coef, const=self._const, dims=self.dims,
                    h=self.h, dt=dt, inv_rho=1.0 / self.rho, gx=gx, gy=gy, gz=gz,
                    c_new=c_new, c_old=c_old, scheme=self.momentum_scheme)

    def _semi_implicit_predictor(self, kw: dict) -> None:
        """u* of the semi-implicit momentum system (cfd/momentum.py).

        The momentum kernel's Jacobi sweep is the affine map J(w) = C w + const; u*
        solves the Jacobi-preconditioned system (I - C) u* = const.  The first sweep
        (mode 3) gives u1 = J(u) and C, const in coefficient form (a 7-point stencil
        per face, :func:`~.momentum.upwind_product`); with u* = u1 + δ, δ solves
        (I - C) δ = const - (I - C) u1 from δ = 0.  Solved by restarted GMRES
        (:mod:`.krylov`, NumPy or CuPy) with the stencil product, to a residual of
        ``implicit_tolerance`` times |u1| (2-norms) or ``implicit_sweeps`` products.
        (Plain Jacobi contracts by only C/(1 + C) per sweep at a Courant number C.)
        ``momentum_sweeps`` counts the sweep and the products."""
        be, xp, n = self.backend, self.backend.xp, self.grid.n_face_threads
        mode = 3 if self.model.implicit_sweeps > 1 else 1
        momentum_predictor(be, n, w=self.vel, vel_star=self.vel_star, mode=mode, **kw)
        self.momentum_sweeps = 1
        if mode == 1:
            return
        out, coef, dims = self._product, self._coef, self.dims
        u1 = self.vel_star  # the products do not touch it
        self._refresh(u1)
        upwind_product(be, n, coef=coef, x=u1, y=out, dims=dims)
        self.momentum_sweeps += 1
        rhs = self._const - out
        scale = self._norm(u1)

        def product(x):
            self._refresh(x)
            upwind_product(be, n, coef=coef, x=x, y=out, dims=dims)
            self.momentum_sweeps += 1
            return out

        atol = self.model.implicit_tolerance * scale
        left = max(1, self.model.implicit_sweeps - 1)
        x, _, _ = gmres(product, rhs, xp, atol=atol, restart=min(20, left), max_products=left,
                        dot=self._dots, norm=self._norm)
        u1 += x

    def _scalar_substeps(self, dt: float, rate: float) -> int:
        """Explicit scalar sub-steps in a semi-implicit gas step of ``dt`` [s]: Courant
        number (``rate`` = max Σ_d |u_d|/h_d [1/s]) <= ``cfl`` and the explicit
        diffusion bound of the effective diffusivity κ + ν_t/Pr_t in each."""
        m, g = self.model, self.model.gas
        h = np.asarray(self.grid.spacing)
        nu_t = max(self._maxima(self.nu_eff)[0] - self.nu, 0.0)
        kappa = max(g.thermal_diffusivity + nu_t / g.turbulent_prandtl,
                    g.vapour_diffusivity + nu_t / g.turbulent_schmidt)
        n = math.ceil(rate * dt / m.cfl * (1.0 - 1e-12))
        if kappa > 0.0:
            n = max(n, math.ceil(dt * 4.0 * kappa * float(np.sum(1.0 / h**2)) / 0.9))
        return max(1, n)

    def _transport_scalars(self, dt: float) -> None:
        be = self.backend
        g = self.model.gas
        inv_rho = 1.0 / self.rho
        for name, kappa, inv_pr, scale, bc, src in (
                ("temperature", g.thermal_diffusivity, 1.0 / g.turbulent_prandtl,
                 1.0 / (g.density * g.heat_capacity), self.temperature_bc,
                 self.heat_source_array),
                ("humidity", g.vapour_diffusivity, 1.0 / g.turbulent_schmidt, inv_rho,
                 self.humidity_bc, self.vapour_source_array)):
            old = getattr(self, name)
            new = getattr(self, f"_{name}_new")
            if self.scalar_flows is not None:
                self._book_scalar_flows(name, old, bc, kappa, inv_pr, inv_rho, dt)
            scalar_transport(be, self.grid.n_cells, q_new=new, q=old, vel=self.vel,
                eps_new=self.eps_new, open_frac=self.open_fraction, flags=self.flags, q_bc=bc,
                source=src, src_scale=float(scale), mass_source=self.mass_source, nu_eff=self.nu_eff,
                dims=self.dims, h=self.h, dt=dt, inv_rho=inv_rho, kappa=float(kappa), nu_mol=self.nu,
                inv_prt=float(inv_pr), scheme=self.scalar_scheme)
            setattr(self, name, new)
            setattr(self, f"_{name}_new", old)
        self._refresh(self.temperature, self.humidity)

    def track_scalar_flows(self, temperature_ref: float = 0.0) -> None:
        """Start accumulating the scalars' boundary flows (:attr:`scalar_flows`)."""
        if self.scalar_flows is None:
            self.scalar_flows = {"temperature": [0.0, 0.0], "humidity": [0.0, 0.0]}
            self.scalar_flow_ref = {"temperature": float(temperature_ref), "humidity": 0.0}
            self._flow_work = (self.backend.xp.zeros(self.grid.n_padded),
                               self.backend.xp.zeros(self.grid.n_padded))

    def _book_scalar_flows(self, name, q, bc, kappa, inv_pr, inv_rho, dt) -> None:
        f_in, f_out = self._flow_work
        scalar_boundary_flow(self.backend, self.grid.n_cells, flow_in=f_in, flow_out=f_out, q=q,
            vel=self.vel, eps_new=self.eps_new, open_frac=self.open_fraction, flags=self.flags,
            q_bc=bc, mass_source=self.mass_source, nu_eff=self.nu_eff, dims=self.dims, h=self.h,
            inv_rho=inv_rho, kappa=float(kappa), nu_mol=self.nu, inv_prt=float(inv_pr),
            q_ref=float(self.scalar_flow_ref[name]))
        tot = self.scalar_flows[name]
        s_in, s_out = self._sums(f_in, f_out)
        tot[0] += dt * s_in
        tot[1] += dt * s_out

    # ------------------------------------------------------------ state / restart
    _STATE_ARRAYS = ("vel", "history", "pressure", "eps_old", "temperature", "humidity",
                     "nu_eff", "beta_array", "source", "heat_source_array",
                     "vapour_source_array")

    @property
    def state(self) -> FluidState:
        """The device arrays of the gas state (padded layouts, see grid.py)."""
        return FluidState(self.vel, self.pressure, self.eps_old, self.temperature,
                          self.humidity, self.beta_array, self.source,
                          self.heat_source_array, self.vapour_source_array, self.nu_eff)

    def state_dict(self) -> dict:
        """Host copy of everything a restart needs (arrays plus clock and AB2 memory)."""
        be = self.backend
        out = {name: np.array(be.to_host(getattr(self, name))) for name in self._STATE_ARRAYS}
        out.update(time=self.time, step=self.step_count, dt_prev=self._dt_prev,
                   rate=self._rate)
        return out

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output; the run then continues bit-identically."""
        be = self.backend
        for name in self._STATE_ARRAYS:
            a = np.asarray(state[name])
            if a.shape != getattr(self, name).shape:
                raise CFDInputError(f"restart.{name}", a.shape,
                                    f"shape {getattr(self, name).shape} of this grid")
            getattr(self, name)[...] = be.asarray(a)
        self.time = float(state["time"])
        self.step_count = int(state["step"])
        self._dt_prev = float(state["dt_prev"])
        self._rate = float(state["rate"])
        self._eps_pending = False
        self._inlet_factor = {}

    # ------------------------------------------------------------ output
    def pressure_drop(self) -> tuple[float, float]:
        """(Δp, Δp_hydro) [Pa] across the domain along gravity (z without gravity): Δp
        from the lowest to the highest boundary face (cell-layer mean pressures
        extrapolated linearly half a cell to the faces), Δp_hydro the gas column's own
        weight between them; ``bed_pressure_drop`` = Δp - Δp_hydro."""
        xp = self.backend.xp
        grid, _, (pressure,) = self._global("pressure")
        grav = np.asarray(self.model.gravity, dtype=float)
        axis = int(np.argmax(np.abs(grav))) if np.any(grav) else 2
        p = grid.interior(pressure)
        n = grid.shape[axis]

        def layer(k):
            sl = [slice(None)] * 3
            sl[axis] = k
            return float(xp.mean(p[tuple(sl)]))

        p_lo, p_hi = layer(0), layer(n - 1)
        height = (n - 1) * grid.spacing[axis]
        if n >= 2:  # the cell centres sit half a cell inside the boundary faces
            p_lo += 0.5 * (p_lo - layer(1))
            p_hi += 0.5 * (p_hi - layer(n - 2))
            height = n * grid.spacing[axis]
        # the gas column's own weight between the two faces (p is higher downstream of g)
        sign = 1.0 if grav[axis] <= 0 else -1.0
        return p_lo - p_hi, sign * self.rho * float(np.linalg.norm(grav)) * height

    def cell_velocity(self) -> np.ndarray:
        """(nx, ny, nz, 3) cell-centred gas velocity (host copy) [m/s]."""
        grid, _, (vel,) = self._global("vel")
        return cell_centred_velocity(grid, self.backend.to_host(vel))

    def fields(self) -> dict[str, np.ndarray]:
        """Cell-centred host arrays for the writers: velocity (nx, ny, nz, 3) [m/s],
        pressure [Pa], eps_g [-], temperature [K], humidity [-], open_fraction [-],
        nu_eff [m²/s] (each (nx, ny, nz))."""
        be = self.backend
        names = ("vel", "pressure", "eps_old", "temperature", "humidity", "open_fraction",
                 "nu_eff")
        g, _, arrays = self._global(*names)
        a = {n: be.to_host(v) for n, v in zip(names, arrays)}
        host = lambda n: np.ascontiguousarray(g.interior(a[n]))  # noqa: E731
        return {
            "velocity": cell_centred_velocity(g, a["vel"]),
            "pressure": host("pressure"),
            "eps_g": host("eps_old"),
            "temperature": host("temperature"),
            "humidity": host("humidity"),
            "open_fraction": host("open_fraction"),
            "nu_eff": host("nu_eff"),
        }

    def boundary_mass_flows(self) -> dict[str, float]:
        """Measured gas mass flow [kg/s] into each inlet zone and out of each outlet,
        from the current face velocities (host computation)."""
        be = self.backend
        g, model, arrays = self._global("vel", "eps_old", "open_fraction")
        vel, eps, phi = (be.to_host(a) for a in arrays)
        arr = model.arrays
        N = g.n_padded
        out = {}
        for table, sign_in in ((arr.zones, True), (arr.outlets, False)):
            for name, (faces, weight) in table.items():
                inner = inner_cells(g, arr.flags, faces)
                area = np.array([g.face_area(a) for a in range(3)])[faces // N]
                flux = vel[faces] * phi[inner] * eps[inner] * area * self.rho
                if sign_in:
                    sgn = np.sign(arr.inlet_flux[faces])
                    out[name] = float(np.sum(sgn * flux * weight))
                else:
                    out[name] = float(np.sum(weight * flux))
        return out

    def nbytes(self) -> int:
        """Device memory held by the solver state [bytes]."""
        total = 0
        for v in vars(self).values():
            if hasattr(v, "nbytes") and hasattr(v, "dtype") and getattr(v, "size", 0) > 16:
                total += int(v.nbytes)
        return total + self.pressure_solver.nbytes()
