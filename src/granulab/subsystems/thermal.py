"""The ``thermal`` subsystem (``[thermal]``, issue 14): particle and film temperatures, film
drying, layering growth, contact conduction, and the heat and vapour they exchange with
the gas; the ``energy``, ``water`` and ``solids`` ledgers.

Every ``interval`` DEM steps (default: one coupling interval) each particle is advanced
over that time by :func:`granulab.thermal.film.thermal_particle_body` (000's film
balances, evaporation, growth) with the gas temperature and humidity interpolated to it
and its conduction heat (:mod:`granulab.thermal.conduction`, from the DEM contact list).
What a particle gives to the gas (sensible energy [J], vapour [kg]) is spread to the
cells with the coupling's own void-fraction shares (:meth:`VoidFraction.distribute`, the
mapping of the drag source) into a per-cell *pending* account; after each gas step the
amount the gas actually took (source x cell volume x gas dt, in fluid cells) is taken
from it and the rest is offered as the next step's source.  So no energy or water is
created or lost between the phases, whatever the step sizes: the pending account is a
ledger stock.

Ledgers (relative to T_ref = 273.15 K; L0 the latent heat at T_ref):

* ``energy`` [J]: stocks particles sum m c_s (T - T_ref), films sum (m_l c_l + m_sf c_s)
  (T_f - T_ref), gas sensible rho c_p sum V phi eps (T - T_ref), vapour latent L0 rho sum
  V phi eps Y, pending; flows inlet/outlet sensible and latent (the scalar kernel's own
  boundary fluxes, :func:`granulab.cfd.scalars.scalar_boundary_flow`), sprayed
  suspension, poured particles, walls (conduction), outlets;
* ``water`` [kg]: vapour in the gas, films, pending; inlet/outlet vapour, sprayed water,
  outlets;
* ``solids`` [kg]: suspension solids in films, deposited layers; sprayed, outlets;
* the spray's ``liquid`` ledger gains the outflows ``evaporated`` and ``suspension_solids``
  (the solids leave the film liquid for ``film_solids``).
"""
from __future__ import annotations

import logging
from typing import Any, Mapping

import numpy as np

from ..errors import check_name, invalid_key
from ..ledger import INFLOW, OUTFLOW
from ..thermal import conduction as cond
from ..thermal import film
from ..thermal.correlations import TRANSFER_MODELS
from ..thermal.saturation import SATURATION_MODELS
from .base import FieldSpec, Outputs, RunContext, Subsystem, register_subsystem

log = logging.getLogger(__name__)

P = "per_particle"
T_REF = film.T_REF

__all__ = ["ThermalSubsystem", "size_quantiles"]


def size_quantiles(diameters: np.ndarray) -> dict[str, float]:
    """Number-based size distribution summary [m] (and total solid volume [m^3])."""
    d = np.sort(np.asarray(diameters, dtype=float))
    if d.size == 0:
        return {}
    q = np.quantile(d, [0.1, 0.5, 0.9])
    return {"d10": float(q[0]), "d50": float(q[1]), "d90": float(q[2]), "d_mean": float(d.mean()),
            "d_std": float(d.std()), "solid_volume": float(np.sum(np.pi / 6.0 * d ** 3))}


@register_subsystem
class ThermalSubsystem(Subsystem):
    """Heat and mass transfer, film drying, layering growth (module docstring)."""

    name = "thermal"
    FIELDS = (
        FieldSpec("temperature", P, (), np.float64, "K", "particle temperature", results=True,
                  vtk=True),
        FieldSpec("film_temperature", P, (), np.float64, "K", "temperature of the liquid film "
                  "(the particle's when dry)", results=True, vtk=True),
        FieldSpec("film_solids", P, (), np.float64, "kg", "suspension solids in the film, not yet "
                  "deposited", results=True),
        FieldSpec("layer_mass", P, (), np.float64, "kg", "solids deposited as a layer (growth)",
                  results=True, vtk=True),
        FieldSpec("spray_seen", P, (), np.float64, "kg", "spray received at the last thermal update "
                  "(spray[:, 0] then)"),
    )

    def __init__(self, case, ctx: RunContext):
        th = case.thermal
        src = case.source
        self.ctx = ctx
        self.be = be = ctx.backend
        self.th = th
        self.dt = ctx.dt
        self.transfer_id = TRANSFER_MODELS[check_name(src, "thermal.transfer", th.transfer, TRANSFER_MODELS,
                                                      "heat/mass transfer correlation")]
        self.saturation_id = SATURATION_MODELS[check_name(src, "thermal.saturation", th.saturation,
                                                          SATURATION_MODELS, "saturation-pressure correlation")]
        dem = ctx.get("dem")
        self.dem = dem
        self.state = st = ctx.state
        gas = ctx.get("gas")
        coupling = ctx.get("coupling")
        if gas is not None and not case.gas.transport_scalars:
            raise invalid_key(src, "gas.transport_scalars", "[thermal] with a gas needs the gas "
                              "temperature and humidity solved: set transport_scalars = true", False)
        self.gas = gas.solver if gas is not None else None
        self.coupler = coupling.coupler if coupling is not None else None
        g = case.gas
        self.t_init = float(th.initial_temperature if th.initial_temperature is not None
                            else (g.initial_temperature if g is not None else 293.15))
        self.interval = int(th.interval or (case.coupling.substeps if g is not None else 50))
        spray = case.spray
        self.x_w = 1.0 - (spray.solids_fraction if spray is not None else 0.0)
        mat = {m.name: m for m in case.materials}
        pmat = case.particles[0].material if case.particles else case.materials[0].name
        self.rho_s = float(spray.solids_density if spray is not None and spray.solids_density
                           else mat[pmat].density)
        self.rho_l = float(spray.liquid_density if spray is not None else 1000.0)
        self.props = dict(
            rho_g=float(g.density) if g else 1.0, mu_g=float(g.viscosity) if g else 1.0,
            k_g=float(g.thermal_conductivity) if g else 1.0,
            pr=float(g.viscosity * g.heat_capacity / g.thermal_conductivity) if g else 1.0,
            sc=float(g.viscosity / (g.density * g.vapour_diffusivity)) if g else 1.0,
            d_v=float(g.vapour_diffusivity) if g else 1.0, pressure=float(th.pressure),
            c_s=float(th.particle_heat_capacity), c_l=float(th.liquid_heat_capacity),
            c_pv=float(th.vapour_heat_capacity), k_l=float(th.liquid_conductivity),
            rho_l=self.rho_l, latent0=float(th.latent_heat), h_crit=float(th.critical_film_thickness),
            t_spray=float(th.spray_temperature), t_init=self.t_init, x_w=float(self.x_w),
            rho_s=self.rho_s, growth=int(th.growth), transfer_id=self.transfer_id,
            saturation_id=self.saturation_id)
        self.c_pg = float(g.heat_capacity) if g else 0.0
        k_s = float(th.particle_conductivity)
        self.k_eff = k_s * k_s / (k_s + k_s)
        k_w = float(th.wall_conductivity)
        self.k_eff_wall = k_s * k_w / (k_s + k_w)
        walls = dem.model.walls
        n_w = max(len(walls.names), 1)
        e_star = np.ones((len(case.materials), n_w))
        wall_mats = [int(m) for m in np.asarray(walls.material).reshape(-1)]
        for a, ma in enumerate(case.materials):
            for w in range(n_w):
                mb = case.materials[wall_mats[w]] if w < len(wall_mats) else ma
                e_star[a, w] = 1.0 / ((1 - ma.poisson_ratio ** 2) / ma.youngs_modulus
                                      + (1 - mb.poisson_ratio ** 2) / mb.youngs_modulus)
        self.e_star_wall = be.asarray(e_star)
        self.walls_on = int(th.conduction and th.wall_temperature is not None and len(walls.names) > 0)
        self.t_wall = float(th.wall_temperature or 0.0)
        self._n = -1
        self._grown = 0.0
        self._rebuilds = -1
        self.evaporated = 0.0
        if not hasattr(st, "spray"):  # no spray: the wetted fraction lives in the same layout
            st.add_array("spray", (3,))
        xp = be.xp
        self.bank = None
        if self.gas is not None:
            grid = self.gas.grid
            self.ncell = int(np.prod(grid.shape))
            self.cell_volume = float(np.prod(grid.spacing))
            from ..cfd.stencil import FLUID
            fluid = be.to_host(self.gas.flags).reshape(grid.padded_shape)[1:-1, 1:-1, 1:-1] == FLUID
            self._fluid = xp.asarray(fluid.ravel().astype(float))
            self.bank = xp.zeros((self.ncell, 2))
            self.gas.track_scalar_flows(T_REF)
        self._ledgers(ctx)
        #: under MPI (:mod:`granulab.parallel.thermal`): the rows updated (the first
        #: ``rows()``, a rank's owned particles; None: all), sums and maxima over the
        #: ranks, a refresh of the ghosts' per-particle arrays, and ``skip_flush``: the
        #: stats row's flush of new spray is done collectively before the gather
        self.rows = None
        self.over_ranks_sum = None
        self.over_ranks_max = None
        self.refresh_ghosts = None
        self.skip_flush = False

    @classmethod
    def build(cls, case, ctx):
        if case.thermal is None:
            return None
        wet = ctx.get("wet")
        if wet is not None and wet.bridges:
            # the liquid held in bridges is in neither the film heat balance nor the water
            # and energy ledgers: refuse rather than let the ledgers drift
            raise invalid_key(case.source, "thermal", "with dem.cohesion = \"liquid_bridge\" "
                              "is not supported yet (bridge liquid neither dries nor is in the film "
                              "heat balance); use one of the two", "section given")
        return cls(case, ctx)

    # ------------------------------------------------------------------ ledgers
    def _gas_sums(self) -> tuple[float, float]:
        """(sum V phi eps (T - T_ref) [K m^3], sum V phi eps Y [m^3]) over the fluid cells."""
        g, xp = self.gas, self.be.xp
        grid = g.grid
        w = (grid.interior(g.open_fraction) * grid.interior(g.eps_old)).reshape(-1) * self._fluid
        t = grid.interior(g.temperature).reshape(-1) - T_REF
        y = grid.interior(g.humidity).reshape(-1)
        return (self.cell_volume * float(xp.sum(w * t)), self.cell_volume * float(xp.sum(w * y)))

    def _ledgers(self, ctx: RunContext) -> None:
        st, xp, p = self.state, self.be.xp, self.props
        c_s, c_l, L0 = p["c_s"], p["c_l"], p["latent0"]
        n = lambda: st.n > 0  # noqa: E731
        en = ctx.ledger("energy", "J")
        wa = ctx.ledger("water", "kg")
        so = ctx.ledger("solids", "kg")
        en.add_stock("particles", lambda: float(xp.sum(st.mass * c_s * (st.temperature - T_REF))) if n() else 0.0)
        en.add_stock("films", lambda: float(xp.sum((st.liquid * c_l + st.film_solids * c_s)
                                                   * (st.film_temperature - T_REF))) if n() else 0.0)
        wa.add_stock("films", lambda: float(xp.sum(st.liquid)) if n() else 0.0)
        so.add_stock("films", lambda: float(xp.sum(st.film_solids)) if n() else 0.0)
        so.add_stock("layers", lambda: float(xp.sum(st.layer_mass)) if n() else 0.0)
        for led, acc in ((en, "sprayed"), (wa, "sprayed"), (so, "sprayed"), (en, "poured")):
            led.add_flow(acc, INFLOW)
        if self.walls_on:
            en.add_flow("walls", INFLOW)
        if self.gas is not None:
            rho, cp = self.props["rho_g"], self.c_pg
            fl = self.gas.scalar_flows
            en.add_stock("gas_sensible", lambda: rho * cp * self._gas_sums()[0])
            en.add_stock("gas_latent", lambda: L0 * rho * self._gas_sums()[1])
            en.add_stock("pending", lambda: float(xp.sum(self.bank[:, 0])) + L0 * float(xp.sum(self.bank[:, 1])))
            wa.add_stock("vapour", lambda: rho * self._gas_sums()[1])
            wa.add_stock("pending", lambda: float(xp.sum(self.bank[:, 1])))
            en.add_flow("inlet_sensible", INFLOW, lambda: rho * cp * fl["temperature"][0])
            en.add_flow("outlet_sensible", OUTFLOW, lambda: rho * cp * fl["temperature"][1])
            en.add_flow("inlet_latent", INFLOW, lambda: L0 * rho * fl["humidity"][0])
            en.add_flow("outlet_latent", OUTFLOW, lambda: L0 * rho * fl["humidity"][1])
            wa.add_flow("inlet", INFLOW, lambda: rho * fl["humidity"][0])
            wa.add_flow("outlet", OUTFLOW, lambda: rho * fl["humidity"][1])
        flow = self.dem.flow
        if flow.outlets:
            be = self.be

            def host(a, mask):
                return be.to_host(a)[mask]

            flow.tallies["thermal_energy"] = lambda s, m: np.sum(
                host(s.mass, m) * c_s * (host(s.temperature, m) - T_REF)
                + (host(s.liquid, m) * c_l + host(s.film_solids, m) * c_s) * (host(s.film_temperature, m) - T_REF))
            flow.tallies["film_solids"] = lambda s, m: np.sum(host(s.film_solids, m))
            flow.tallies["layer_mass"] = lambda s, m: np.sum(host(s.layer_mass, m))
            flow.removed.setdefault("thermal_energy", 0.0)
            flow.removed.setdefault("film_solids", 0.0)
            flow.removed.setdefault("layer_mass", 0.0)
            en.add_flow("outlets", OUTFLOW, lambda: flow.removed["thermal_energy"])
            wa.add_flow("outlets", OUTFLOW, lambda: flow.removed["liquid"])
            so.add_flow("outlets", OUTFLOW, lambda: flow.removed["film_solids"] + flow.removed["layer_mass"])
        self.energy, self.water, self.solids = en, wa, so
        self.liquid = ctx.ledgers.get("liquid")
        if self.liquid is not None:
            self.liquid.add_flow("evaporated", OUTFLOW)
            self.liquid.add_flow("suspension_solids", OUTFLOW)

    # ------------------------------------------------------------------ hooks
    def at_start(self) -> None:
        """Particles without a temperature yet start at ``initial_temperature``; the spray
        received so far counts as seen (nothing is booked twice)."""
        st, xp = self.state, self.be.xp
        if st.n:
            cold = st.temperature <= 0.0
            st.temperature[...] = xp.where(cold, self.t_init, st.temperature)
            st.film_temperature[...] = xp.where(st.film_temperature <= 0.0, st.temperature,
                                                st.film_temperature)
            st.spray_seen[...] = st.spray[:, 0]

    def _ensure(self, n: int) -> None:
        if n == self._n:
            return
        xp = self.be.xp
        self._n = n
        self.t_gas = xp.full(n, self.t_init)
        self.y_gas = xp.zeros(n)
        self.q_cond = xp.zeros(n)
        self.q_wall = xp.zeros(n)
        self.out = xp.zeros((n, film.OUT_WIDTH))
        self._zeros3 = xp.zeros((n, 3))

    def _gas_at_particles(self):
        """Gas temperature and humidity at the particles with the coupling's void-fraction
        shares (:class:`~granulab.coupling.voidfraction.VoidFraction`, updated to the
        current positions; the same pieces then spread the particles' sources)."""
        st, xp, g = self.state, self.be.xp, self.gas
        vf = self.coupler.vf
        # the pieces of the particles' positions now (the coupler recomputes its own at every
        # exchange, so this does not touch the momentum coupling, and a restart, which
        # rebuilds them from the restored positions, continues bit-identically)
        vf.update(st.x, st.radius)
        n = self._n
        w, cell = (vf.weight, vf.cell) if n == st.n else (vf.weight[:n], vf.cell[:n])
        share = w / xp.sum(w, axis=1, keepdims=True)
        t_cell = g.grid.interior(g.temperature).reshape(-1)
        y_cell = g.grid.interior(g.humidity).reshape(-1)
        self.t_gas[...] = xp.sum(share * t_cell[cell], axis=1)
        self.y_gas[...] = xp.sum(share * y_cell[cell], axis=1)
        # eps_p and u_gas of the last gas step: per-particle arrays of the state (row i is
        # particle i's after a re-sort or a migration too)
        eps_p = st.eps_p[:n] if st.eps_p.shape[0] == st.n else xp.ones(n)
        u_gas = st.u_gas[:n] if st.u_gas.shape[0] == st.n else self._zeros3
        return eps_p, u_gas

    def _conduction(self) -> None:
        st, be = self.state, self.be
        nl = st.contacts
        self.q_cond[...] = 0.0
        self.q_wall[...] = 0.0
        if not self.th.conduction:
            return
        if self.refresh_ghosts is not None:  # the partners' temperatures now (on every rank)
            self.refresh_ghosts(("temperature",))
        if nl.start.shape[0] != st.n + 1:
            return
        m = int(nl.j.shape[0])
        if getattr(self, "_q_pair", None) is None or self._q_pair.shape[0] != m:
            self._q_pair = be.xp.zeros(m)
        # the first _n rows (all, or a rank's owned ones): their pairs (an owned row's
        # partners in the half list are owned rows or its ghosts) and incoming shares
        cond.pair_heat_body(be, self._n, start=nl.start, nbr_j=nl.j, touch=nl.touch, x=st.x,
                            radius=st.radius, temperature=st.temperature, k_eff=self.k_eff,
                            q_pair=self._q_pair)
        cond.gather_heat_body(be, self._n, start=nl.start, in_start=nl.in_start, in_k=nl.in_k,
                              q_pair=self._q_pair, wall_tally=st.wall_tally, material=st.material,
                              radius=st.radius, temperature=st.temperature,
                              e_star_wall=self.e_star_wall, k_eff_wall=self.k_eff_wall,
                              t_wall=self.t_wall, walls_on=self.walls_on, q_cond=self.q_cond,
                              q_wall=self.q_wall)

    def update(self, interval: float) -> None:
        """Advance every particle by ``interval`` [s] (0: book new spray and pour only);
        under MPI a rank's owned particles, collectively (every rank calls it)."""
        st, be, xp = self.state, self.be, self.be.xp
        n = st.n if self.rows is None else self.rows()
        if n == 0 and self.over_ranks_sum is None:
            return
        self._ensure(n)
        gas_on = 0
        eps_p, u_gas = xp.ones(n), self._zeros3
        if interval > 0.0:
            if self.gas is not None:
                eps_p, u_gas = self._gas_at_particles()
                gas_on = 1
            self._conduction()
        p = self.props
        film.thermal_particle_body(be, n, temperature=st.temperature,
            film_temperature=st.film_temperature, liquid=st.liquid, film_solids=st.film_solids,
            layer=st.layer_mass, spray=st.spray, seen=st.spray_seen, radius=st.radius, mass=st.mass,
            inertia=st.inertia, v=st.v, u_gas=u_gas, eps_p=eps_p, t_gas=self.t_gas, y_gas=self.y_gas,
            q_cond=self.q_cond, out=self.out, interval=float(interval), gas_on=gas_on, **p)
        if interval > 0.0 and self.walls_on:
            self.out[:, film.OUT_E_WALL] = self.q_wall * interval
        tot = be.to_host(xp.sum(self.out, axis=0))
        if self.over_ranks_sum is not None:
            tot = self.over_ranks_sum(tot)
        if gas_on:
            src = self.out[:, :2]
            if n != st.n:  # the ghosts' rows give nothing (their owners' do)
                src = xp.concatenate([src, xp.zeros((st.n - n, 2))])
            self.bank += self.coupler.vf.distribute(src)
        self.energy.book("sprayed", tot[film.OUT_E_SPRAY])
        self.water.book("sprayed", tot[film.OUT_W_SPRAY])
        self.solids.book("sprayed", tot[film.OUT_S_SPRAY])
        self.energy.book("poured", tot[film.OUT_E_POUR])
        if self.walls_on:
            self.energy.book("walls", tot[film.OUT_E_WALL])
        self.evaporated += float(tot[film.OUT_W_GAS])
        if self.liquid is not None:
            self.liquid.book("evaporated", tot[film.OUT_W_GAS])
            self.liquid.book("suspension_solids", tot[film.OUT_S_SPRAY])
        if tot[film.OUT_GROWTH] > 0.0:
            grown = float(xp.max(self.out[:, film.OUT_GROWTH])) if n else 0.0
            self._watch_skin(grown if self.over_ranks_max is None else self.over_ranks_max(grown))
            if self.refresh_ghosts is not None:  # the grown partners' sizes for the contacts
                self.refresh_ghosts(("radius", "mass", "inertia"))

    def _watch_skin(self, grown: float) -> None:
        """Invalidate the neighbour list once the radii grew by more than ``skin_fraction``
        of the skin since its last build (the cutoff r_i + r_j + skin would miss contacts)."""
        nl = self.state.contacts
        if nl.rebuilds != self._rebuilds:
            self._rebuilds = nl.rebuilds
            self._grown = 0.0
        self._grown += grown
        if 2.0 * self._grown > self.th.skin_fraction * nl.skin:
            nl.valid = False
            self._grown = 0.0

    def after_dem_step(self, step: int, time: float) -> None:
        if step % self.interval == 0:
            self.update(self.interval * self.dt)

    def after_gas_step(self, step: int) -> None:
        """Take what the last gas step applied from the pending account; offer the rest as
        the next step's heat [W/m^3] and vapour [kg/m^3/s] sources."""
        if self.gas is None:
            return
        g = self.gas
        grid = g.grid
        d = g.last
        heat = grid.interior(g.heat_source_array).reshape(-1)
        vap = grid.interior(g.vapour_source_array).reshape(-1)
        if d is not None:
            k = self.cell_volume * d.dt * self._fluid
            self.bank[:, 0] -= heat * k
            self.bank[:, 1] -= vap * k
        t_next = max(self.coupler.last_substeps, 1) * self.dt
        scale = 1.0 / (self.cell_volume * t_next)
        g.heat_source[...] = (self.bank[:, 0] * scale).reshape(grid.shape)
        g.vapour_source[...] = (self.bank[:, 1] * scale).reshape(grid.shape)

    def at_end(self) -> None:
        """Book the suspension sprayed since the last update, so that the ledgers' end
        check (the ``ledgers`` subsystem runs after this one) sees a run that stops
        between updates and outputs balanced: without it the default case warned of a
        water residual of 5e-4 (the spray of its last < ``interval`` steps)."""
        self.update(0.0)

    def stats(self) -> dict[str, float]:
        if not self.skip_flush:
            self.update(0.0)  # book the suspension sprayed since the last update
        st, xp = self.state, self.be.xp
        if not st.n:
            return {}
        wet = st.liquid > 0.0
        n_wet = int(xp.count_nonzero(wet))
        row = {"particle_temperature_mean": float(xp.mean(st.temperature)),
               "particle_temperature_min": float(xp.min(st.temperature)),
               "particle_temperature_max": float(xp.max(st.temperature)),
               "wet_particles": float(n_wet),
               "film_temperature_wet_mean": float(xp.sum(xp.where(wet, st.film_temperature, 0.0))) / n_wet
               if n_wet else 0.0,
               "evaporated": self.evaporated,
               "layer_mass": float(xp.sum(st.layer_mass)),
               "diameter_mean": float(2.0 * xp.mean(st.radius))}
        if self.gas is not None:
            g = self.gas
            row["gas_temperature_mean"] = float(xp.mean(g.grid.interior(g.temperature)))
            row["gas_humidity_mean"] = float(xp.mean(g.grid.interior(g.humidity)))
        return row

    def at_output(self, out: Outputs, time: float, index: int) -> None:
        if out.store is None or not self.state.n:
            return
        q = size_quantiles(2.0 * self.be.to_host(self.state.radius))
        out.store.append_series("size_distribution", time, q)

    def at_checkpoint(self):
        arrays = {}
        if self.bank is not None:
            arrays["thermal_bank"] = self.be.to_host(self.bank)
        meta = {"grown": self._grown, "rebuilds": self._rebuilds, "evaporated": self.evaporated,
                "scalar_flows": self.gas.scalar_flows if self.gas is not None else None}
        return arrays, {"thermal": meta}

    def restore(self, arrays: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
        m = meta.get("thermal", {})
        self._grown = float(m.get("grown", 0.0))
        self._rebuilds = int(m.get("rebuilds", -1))
        self.evaporated = float(m.get("evaporated", 0.0))
        if self.bank is not None and "thermal_bank" in arrays:
            self.bank[...] = self.be.asarray(np.asarray(arrays["thermal_bank"]))
        if self.gas is not None and m.get("scalar_flows"):
            for k, v in m["scalar_flows"].items():
                self.gas.scalar_flows[k][:] = [float(x) for x in v]
