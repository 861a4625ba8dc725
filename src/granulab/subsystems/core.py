"""Today's subsystems, in run order: ``dem``, ``gas``, ``coupling``, ``spray``,
``particle_flow``, ``probes`` (see :mod:`granulab.subsystems.base` for the protocol).

Each wraps the existing solver objects unchanged (:class:`~granulab.dem.solver.DEMSolver`,
:class:`~granulab.cfd.GasSolver`, :class:`~granulab.coupling.coupler.CFDDEMCoupler`,
:class:`~granulab.spray.process.SprayProcess`, :class:`~granulab.dem.flow.ParticleFlow`,
the probes of :mod:`granulab.analysis.probes`) and calls them at the points where the run
loop called them by hand before, so the results are bit-identical.
"""
from __future__ import annotations

import json
from typing import Any, Mapping

import numpy as np

from ..dem.contact.registry import C_VDW
from ..dem.forces import COLL_WIDTH, CT_COUNT, WALL_TALLY_WIDTH, WT_FORCE, WT_IMPACTS
from ..ledger import INFLOW, OUTFLOW
from .base import FieldSpec, Outputs, RunContext, Subsystem, register_subsystem

P = "per_particle"

__all__ = ["DEMSubsystem", "GasSubsystem", "CouplingSubsystem", "SpraySubsystem",
           "ParticleFlowSubsystem", "ProbesSubsystem"]


@register_subsystem
class DEMSubsystem(Subsystem):
    """Particles, walls, contacts: :func:`~granulab.dem.build.build_dem`, the solver and
    the pour/outlet bookkeeping (:class:`~granulab.dem.flow.ParticleFlow`, stepped by the
    ``particle_flow`` subsystem).  Its per-particle arrays are allocated by
    :class:`~granulab.dem.state.ParticleState` itself (the DEM benchmark builds a state
    without subsystems); they are declared here for output and the docs."""

    name = "dem"
    FIELDS = (
        FieldSpec("x", P, (3,), np.float64, "m", "position", results=True),
        FieldSpec("v", P, (3,), np.float64, "m/s", "velocity", results=True, vtk="velocity"),
        FieldSpec("w", P, (3,), np.float64, "rad/s", "angular velocity", results=True,
                  vtk="angular_velocity"),
        FieldSpec("radius", P, (), np.float64, "m", "radius (the .vtp adds diameter)",
                  results=True, vtk=True),
        FieldSpec("pid", P, (), np.int64, "-", "stable particle id (survives re-sorting and removal)",
                  results=True, vtk="id"),
        FieldSpec("material", P, (), np.int32, "-", "index into case.materials", results=True,
                  vtk=True),
        FieldSpec("force", P, (3,), np.float64, "N", "total force of the last evaluation"),
        FieldSpec("torque", P, (3,), np.float64, "N m", "total torque of the last evaluation"),
        FieldSpec("mass", P, (), np.float64, "kg", "mass (solid sphere)"),
        FieldSpec("inertia", P, (), np.float64, "kg m^2", "moment of inertia, 2/5 m r^2"),
        FieldSpec("fixed", P, (), np.int8, "-", "1 = not integrated"),
        FieldSpec("coll", P, (COLL_WIDTH,), np.float32, "-", "particle-particle collision "
                  "counters: count, sum impact speed [m/s], impact-speed bins, owned contacts now "
                  "(number, sum |F_n|, sum |F_t| [N])"),
        FieldSpec("slot_wall", P, ("KW",), np.int32, "-", "wall of each wall-contact history "
                  "slot (-1 free), KW = min(walls, WALL_SLOTS)", fill=-1),
        FieldSpec("hist_w", P, ("KW", "H"), np.float64, "m", "particle-wall tangential (+ rolling) "
                  "spring per slot"),
        FieldSpec("wall_tally", P, ("n_w", WALL_TALLY_WIDTH), np.float32, "-", "per wall: "
                  "impacts, sum impact speed [m/s], current normal (contact plus bridge) and "
                  "tangential force [N], liquid bridges formed, sum of their impact speeds [m/s]"),
        FieldSpec("slot_tri", P, ("S",), np.int32, "-", "triangle of each mesh-contact history "
                  "slot (-1 free; S = MESH_SLOTS with a mesh, else 0)", fill=-1),
        FieldSpec("hist_m", P, ("S", "H"), np.float64, "m", "mesh-contact springs per slot"),
        FieldSpec("wall_near", P, (), np.int64, "-", "bit k set: wall k may touch"),
        FieldSpec("nl_j", "per_pair", (), np.int32, "-", "partner of each half-list pair "
                  "(CSR with nl_start; nl_x_ref: positions at the last rebuild)"),
        FieldSpec("nl_hist", "per_pair", ("H",), np.float64, "m", "contact history (tangential "
                  "+ rolling springs) of each pair"),
        FieldSpec("nl_touch", "per_pair", (), np.int8, "-", "0 apart, 1 touching, 2 new contact, "
                  "3 within the cohesion range without touching (dem.forces TOUCH_*)"),
    )

    def __init__(self, case, ctx: RunContext):
        from ..dem.build import build_dem
        from ..dem.flow import ParticleFlow
        from ..dem.solver import DEMSolver

        self.ctx = ctx
        self.be = ctx.backend
        self.dt = ctx.dt
        self.model, self.state, self.rng = build_dem(case, ctx.backend)
        self.solver = DEMSolver(self.model, ctx.backend)
        self.flow = ParticleFlow(case, self.rng, self.dt)
        if self.state.n:  # particles from another run keep their ids
            self.flow.next_pid = int(ctx.backend.to_host(self.state.pid).max()) + 1

    @classmethod
    def build(cls, case, ctx):
        return cls(case, ctx)

    def advance(self) -> None:
        """One DEM step of ``dt`` (the loop sets the clock to k dt afterwards)."""
        self.solver.step(self.state, self.dt)

    def at_open(self, out: Outputs) -> None:
        if out.store is not None and not out.resuming:
            out.store.attrs["wall_names"] = json.dumps(list(self.model.walls.names))

    def at_start(self) -> None:
        self.solver.initialize(self.state, self.dt)

    def stats(self) -> dict[str, float]:
        xp, st = self.be.xp, self.state
        row = {"particles": float(st.n)}
        if st.n:
            speed = xp.sqrt(xp.sum(st.v ** 2, axis=1))
            row.update({
                "kinetic_energy": st.kinetic_energy(),
                "mean_speed": float(xp.mean(speed)),
                "max_speed": float(xp.max(speed)),
                "bed_height": float(xp.max(st.x[:, 2] + st.radius)),
                "mean_z": float(xp.mean(st.x[:, 2])),
                # touching pairs (the half list holds each pair once)
                "contacts": float(xp.count_nonzero(st.contacts.touching())) if st.contacts.touch.size else 0.0,
                "collisions": float(xp.sum(st.coll[:, CT_COUNT])),
            })
            row.update({k: float(v) for k, v in self.flow.counters().items()})
            for k, name in enumerate(self.model.walls.names):
                row[f"wall_force[{name}]"] = float(xp.sum(st.wall_tally[:, k, WT_FORCE]))
                row[f"wall_impacts[{name}]"] = float(xp.sum(st.wall_tally[:, k, WT_IMPACTS]))
        return row

    def at_checkpoint(self):
        """Walls, contact-list bookkeeping, RNG, dt, pour/outlet counters (the particle
        arrays and the contact list are saved by the loop from the declared fields)."""
        st = self.state
        arrays = {"wall_params": self.model.walls.params, "wall_kin": self.model.walls.kin}
        meta = {"rebuilds": st.contacts.rebuilds, "contacts_valid": st.contacts.valid,
                "rng": self.rng.bit_generator.state, "dt": self.dt,
                "flow": self.flow.state_dict()}
        return arrays, meta

    def restore(self, arrays, meta) -> None:
        self.state.contacts.rebuilds = int(meta["rebuilds"])
        self.model.walls.params[...] = arrays["wall_params"]
        self.model.walls.kin[...] = arrays["wall_kin"]
        self.solver._upload_walls()
        self.rng.bit_generator.state = meta["rng"]
        self.flow.load_state_dict(meta["flow"])
        self.solver.forces_ready = True  # forces of the last step are in the state


_GAS_CELL = (("velocity", (3,), "m/s", "interstitial gas velocity (cell-centred)"),
             ("pressure", (), "Pa", "pressure"),
             ("eps_g", (), "-", "gas volume fraction"),
             ("temperature", (), "K", "gas temperature"),
             ("humidity", (), "kg/kg", "gas humidity"),
             ("open_fraction", (), "-", "open (not solid-wall) fraction of the cell"),
             ("nu_eff", (), "m^2/s", "effective kinematic viscosity"))


@register_subsystem
class AgglomerateSubsystem(Subsystem):
    """Agglomerates of cohesive contacts (003 eq (32), :mod:`granulab.analysis.agglomerates`):
    their count, the particles in them, the largest and the size classes in every stats row
    (so in stats.csv and the results.h5 series), computed on the host at output time.
    Active when ``[dem] cohesion = "van_der_waals"``."""

    name = "agglomerates"

    def __init__(self, dem: DEMSubsystem):
        self.dem = dem

    @classmethod
    def build(cls, case, ctx):
        dem = ctx.get("dem")
        # van der Waals only: the bonded-pair criterion needs the attraction as a potential
        # of the gap (cohesion_potential); liquid bridges have none (their force lives in
        # the bridge history) and are reported by the wet subsystem instead
        return cls(dem) if dem is not None and dem.model.cohesion == C_VDW else None

    def stats(self) -> dict[str, float]:
        from ..analysis.agglomerates import agglomerate_row

        st, m, h = self.dem.state, self.dem.model, self.dem.be.to_host
        if not st.n:
            return {}
        return agglomerate_row(h(st.x), h(st.v), h(st.radius), h(st.mass), h(st.material), m.pp,
                               m.models[0], m.cohesion)


@register_subsystem
class GasSubsystem(Subsystem):
    """The gas phase (``[gas]``): :class:`~granulab.cfd.GasSolver`; its cell fields go to
    ``fluid/*.vtr`` and the ``fluid`` snapshots of results.h5
    (:class:`~granulab.cfd.output.FluidWriter`, ``gas.write_fields`` and ``output.vtk``).
    It is stepped by the ``coupling`` subsystem."""

    name = "gas"
    FIELDS = tuple(FieldSpec(n, "per_cell", s, np.float64, u, d, results=True, vtk=True)
                   for n, s, u, d in _GAS_CELL)

    def __init__(self, case, ctx: RunContext, gas_model):
        from ..cfd import GasSolver

        self.ctx = ctx
        self.case = case
        self.solver = GasSolver(gas_model, ctx.backend)
        self.writer = None

    @classmethod
    def build(cls, case, ctx):
        from ..cfd.build import build_gas_model

        gas_model = build_gas_model(case)
        return None if gas_model is None else cls(case, ctx, gas_model)

    def at_open(self, out: Outputs) -> None:
        if out.vtk and self.case.gas.write_fields:
            from ..cfd.output import FluidWriter

            self.writer = FluidWriter(out.out_dir, out.store, restart_time=out.restart_time)

    def at_output(self, out: Outputs, time: float, index: int) -> None:
        if self.writer is not None:
            self.writer.write(self.solver, time, index)

    def stats(self) -> dict[str, float]:
        """Pressure drop across the domain along gravity, from the lowest to the highest
        boundary face (cell-layer means extrapolated linearly half a cell), with and
        without the gas's own hydrostatic part [Pa]; the mean gas fraction, the last gas
        step's CFL, pressure iterations and number of DEM steps per gas step."""
        g, xp = self.solver, self.ctx.backend.xp
        dp, hydro = g.pressure_drop()
        d = g.last
        coupling = self.ctx.get("coupling")
        return {"gas_pressure_drop": dp, "bed_pressure_drop": dp - hydro,
                "gas_fraction_mean": float(xp.mean(g.eps_g)),
                "gas_cfl": d.max_cfl if d else 0.0,
                "gas_pressure_iterations": float(d.pressure_iterations) if d else 0.0,
                "dem_steps_per_gas_step": float(coupling.coupler.last_substeps) if coupling else 0.0}


@register_subsystem
class CouplingSubsystem(Subsystem):
    """Gas-particle coupling (``[coupling]``, active with a gas):
    :class:`~granulab.coupling.coupler.CFDDEMCoupler`.  Before a DEM step at which a
    coupling interval starts it advances the gas (one gas step over ``substeps`` DEM
    steps) and sets the particles' gas forces; its checkpoint holds the gas state."""

    name = "coupling"
    FIELDS = (
        FieldSpec("f_ext", P, (3,), np.float64, "N", "external force -V_p grad p (held between gas steps)"),
        FieldSpec("u_gas", P, (3,), np.float64, "m/s", "gas velocity at the particle"),
        FieldSpec("drag_beta", P, (), np.float64, "kg/s", "drag coefficient beta_p: "
                  "F_drag = beta_p (u_gas - v), implicit in the kicks"),
        FieldSpec("eps_p", P, (), np.float64, "-", "gas fraction at the particle (of the last "
                  "gas step; the thermal transfer correlations read it)", fill=1.0),
    )

    def __init__(self, case, ctx: RunContext, gas):
        from ..coupling.build import coupling_settings
        from ..coupling.coupler import CFDDEMCoupler

        dem = ctx.get("dem")
        self.coupler = CFDDEMCoupler(gas.solver, dem.solver, dem.state, coupling_settings(case), ctx.dt)

    @classmethod
    def build(cls, case, ctx):
        gas = ctx.get("gas")
        return None if gas is None else cls(case, ctx, gas)

    def at_start(self) -> None:
        self.coupler.start()

    def before_dem_step(self, step: int) -> bool:
        if self.coupler.due(step):
            self.coupler.exchange(step)
            return True
        return False

    def at_checkpoint(self):
        arrays, meta = self.coupler.state_dict()
        return arrays, {"coupling": meta}

    def restore(self, arrays, meta) -> None:
        self.coupler.load_state_dict(arrays, meta["coupling"])


@register_subsystem
class SpraySubsystem(Subsystem):
    """The spray (``[spray]``): zone tracking and liquid deposition after every DEM step
    (:class:`~granulab.spray.process.SprayProcess`); the completed zone passes and removed
    droplets go to the ``spray_passes`` / ``droplets`` events of results.h5."""

    name = "spray"
    FIELDS = (
        FieldSpec("liquid", P, (), np.float64, "kg", "liquid mass on the particle", results=True,
                  vtk=True),
        FieldSpec("residence", P, (4,), np.float64, "s", "spray zone: time inside [s], exits [-], "
                  "first entry [s], last exit [s]", results=True,
                  vtk={"spray_zone_time": 0, "spray_zone_exits": 1}),
        FieldSpec("spray", P, (3,), np.float64, "kg", "liquid received [kg] (cumulative), spray "
                  "hits [-], wetted surface fraction [-]", results=True, vtk={"liquid_received": 0}),
    )
    TRACKER_FIELDS = (
        FieldSpec("zone_flag", P, (), np.int8, "-", "0 not yet seen, 1 outside, 2 inside the zone"),
        FieldSpec("zone_prev", P, (3,), np.float64, "m", "position at the last zone check"),
        FieldSpec("zone_entry", P, (4,), np.float64, "s, m", "time and point of the open pass's entry"),
        FieldSpec("zone_slots", P, ("K", 8), np.float64, "s, m", "completed passes not yet drained "
                  "(t_in, t_out, x_in, x_out)"),
        FieldSpec("zone_count", P, (), np.int32, "-", "completed passes in zone_slots"),
    )

    def __init__(self, case, ctx: RunContext, spray):
        self.ctx = ctx
        self.spray = spray
        self.dt = ctx.dt
        self.coupling = ctx.get("coupling")
        self._liquid_ledger(ctx)

    def _liquid_ledger(self, ctx: RunContext) -> None:
        """The ``liquid`` ledger [kg]: sprayed in; on the particles and (droplet model) in
        flight held; overspray (continuous models), droplets on the walls or lost
        (droplet model), and liquid on particles taken out by outlets leave."""
        led, sp, state = ctx.ledger("liquid", "kg"), self.spray, ctx.state
        be = ctx.backend
        led.add_flow("sprayed", INFLOW, lambda: sp.ledger["sprayed"])
        led.add_stock("on_particles", lambda: float(be.xp.sum(state.liquid)) if state.n else 0.0)
        if sp.droplets:
            led.add_stock("airborne", lambda: sp.ledger.get("airborne", 0.0))
            # droplets on walls with film cells (liquid bridges) stay inside: the wet
            # subsystem's stock on_wall_films holds them; the rest leave
            led.add_flow("on_walls", OUTFLOW,
                         lambda: sp.ledger.get("on_walls", 0.0) - sp.ledger.get("on_wall_films", 0.0))
            self._droplets_to_wall_cells(ctx)
            led.add_flow("lost", OUTFLOW, lambda: sp.ledger.get("lost", 0.0))
        else:
            led.add_flow("overspray", OUTFLOW, lambda: sp.ledger["overspray"])
        flow = ctx.get("dem").flow
        if flow.outlets:
            led.add_flow("outlets", OUTFLOW, lambda: flow.removed["liquid"])

    def _droplets_to_wall_cells(self, ctx: RunContext) -> None:
        """With wall film cells (liquid bridges), the droplets that reach a wall wet its
        cell there (:func:`granulab.dem.wall_film.deposit_on_cells`)."""
        solver = ctx.get("dem").solver
        if solver.cells is None:
            return
        from ..dem.wall_film import deposit_on_cells

        walls, xp = solver.model.walls, ctx.backend.xp

        def sink(wall, x, m_d):
            return deposit_on_cells(solver.cells, walls, solver.wall_film, xp, wall, x, m_d,
                                    ctx.state.time)
        for d in self.spray.droplets:
            d.wall_sink = sink

    @classmethod
    def build(cls, case, ctx):
        from ..spray import build_spray

        dem = ctx.get("dem")
        spray = build_spray(case, dem.state, ctx.backend, dem.model.walls)
        return None if spray is None else cls(case, ctx, spray)

    @classmethod
    def declared_fields(cls):
        return cls.FIELDS + cls.TRACKER_FIELDS

    def fields(self):
        return list(self.FIELDS) + (list(self.TRACKER_FIELDS) if self.spray.tracker is not None else [])

    def after_dem_step(self, step: int, time: float) -> None:
        spray, cp = self.spray, self.coupling
        spray.after_step((step - 1) * self.dt, self.dt,
                         cp.coupler.gas_cells() if cp is not None and spray.droplets else None)
        if spray.needs_drain():
            self.drain()

    def drain(self) -> None:
        """Move the completed spray-zone passes into results.h5 (events ``spray_passes``,
        ``time`` = exit time) and the removed droplets (``droplets``)."""
        out = self.ctx.outputs
        store = out.store if out is not None else None
        table = self.spray.drain()
        if table is not None and len(table["pid"]) and store is not None:
            store.append_events("spray_passes", {"time": table["t_out"], **table})
        drops = self.spray.drain_droplet_events()
        if drops is not None and len(drops["t_born"]) and store is not None:
            store.append_events("droplets", {"time": drops["t_removed"], **drops})

    def stats(self) -> dict[str, float]:
        return self.spray.stats()

    def at_output(self, out: Outputs, time: float, index: int) -> None:
        self.drain()
        if out.store is not None:
            out.store.attrs["spray_zone"] = json.dumps(self.spray.describe())

    def at_checkpoint(self):
        self.drain()  # the slots in the checkpoint are then empty: no pass twice
        arrays, meta = self.spray.state_dict()
        return arrays, {"spray": meta}

    def restore(self, arrays, meta) -> None:
        self.spray.load_state_dict(arrays, meta["spray"])


@register_subsystem
class ParticleFlowSubsystem(Subsystem):
    """Pour inserters and outlets (``[[pour]]``, ``[[outlets]]``) after the spray of the
    step; the :class:`~granulab.dem.flow.ParticleFlow` itself (counters, checkpoint)
    belongs to the ``dem`` subsystem."""

    name = "particle_flow"

    def __init__(self, ctx: RunContext, flow):
        self.flow = flow
        self.state = ctx.state
        self.dt = ctx.dt

    @classmethod
    def build(cls, case, ctx):
        flow = ctx.get("dem").flow
        return cls(ctx, flow) if flow else None

    def after_dem_step(self, step: int, time: float) -> None:
        self.flow.apply(self.state, step, time, self.dt)


@register_subsystem
class ProbesSubsystem(Subsystem):
    """Online probes (``[analysis]``, :func:`~granulab.analysis.probes.build_probes`):
    sampled every ``analysis.sample_interval``; summaries in results.h5 attributes
    ``<name>_summary``; the compartment counts in the stats row."""

    name = "probes"

    def __init__(self, ctx: RunContext, probes: dict):
        self.ctx = ctx
        self.state = ctx.state
        self.be = ctx.backend
        self.probes = probes
        self.probe = probes.get("compartment")
        self._list = list(probes.values())
        self.every = self._list[0].every if self._list else 0

    @classmethod
    def build(cls, case, ctx):
        from ..analysis.probes import build_probes

        spray = ctx.get("spray")
        return cls(ctx, build_probes(case, ctx.get("dem").model.walls,
                                     spray.spray if spray is not None else None, ctx.dt))

    def after_dem_step(self, step: int, time: float) -> None:
        if self.every and step % self.every == 0:
            for probe in self._list:
                probe.sample(self.state, self.be)

    def stats(self) -> dict[str, float]:
        return self.probe.counts(self.state, self.be) if self.probe else {}

    def at_output(self, out: Outputs, time: float, index: int) -> None:
        if out.store is not None:
            for name, probe in self.probes.items():
                out.store.attrs[f"{name}_summary"] = json.dumps(probe.summary())

    def at_checkpoint(self):
        arrays: dict[str, np.ndarray] = {}
        meta: dict[str, Any] = {}
        for name, probe in self.probes.items():
            a, meta[f"probe_{name}"] = probe.state_dict()
            arrays.update(a)
        return arrays, meta

    def restore(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
        for name, probe in self.probes.items():
            probe.load_state_dict(arrays, meta[f"probe_{name}"])
