"""The spray during a run: the zone tracker, the deposition model and the liquid ledger.

:func:`build_spray` turns a case's ``[spray]`` into a :class:`SprayProcess` (or None);
the :class:`~granulab.simulation.Simulation` calls :meth:`SprayProcess.after_step` after
every DEM step, collects the completed spray-zone passes with :meth:`drain` into the
``spray_passes`` events of ``results.h5``, and adds :meth:`stats` to every stats row.

Deposition models (registry :data:`DEPOSITION_MODELS`, keyword ``spray.model``):

* ``none``: residence tracking only;
* ``zone``: the liquid mass flow M is shared, every step, by the particles inside the
  zone in proportion to their cross-section, dm_i = M dt pi r_i^2 / sum_zone pi r_j^2
  (the spray-domain idea of Suzzi et al. 2012 / Fries et al. 2011 cited in 004 §1),
  booked like the other models (a spray event per step, wetted fraction from the film
  footprint, :func:`~granulab.spray.liquid.book_deposit`);
  with no particle in the zone the step's liquid is overspray;
* ``nozzle_zone``: level-wise shadowing in the nozzle cone (000, :mod:`.nozzle_zone`);
* ``raycast``: rays from a point nozzle, first particle hit (003 §3.4, :mod:`.raycast`);
* ``droplets``: discrete droplets carried by the gas, deposited at contact (004 §2.3.1,
  :mod:`.droplets`; one-way coupled).

Ledger [kg]: sprayed = on particles + overspray; for droplets overspray = sprayed - on
particles = on walls + airborne + lost (004 §3: the droplets that do not wet a particle).
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..config.spray_schema import SPRAY_MODELS
from ..errors import CaseError
from .liquid import book_deposit
from .ranks import OneProcess
from .tracker import ZoneTracker
from .zone import EXTRUDED, REVOLVED, SprayZone

log = logging.getLogger(__name__)

DEPOSITION_MODELS = SPRAY_MODELS


def zone_from_spec(spec, case, key: str = "spray.zone") -> SprayZone:
    """The :class:`SprayZone` of a ``ZoneSpec`` (a named apparatus region, cone, frustum
    or polygon); errors name the key."""
    file = getattr(case, "source", None)
    d = spec.direction
    try:
        if spec.type == "named":
            from ..dem.build import build_region
            from ..config.schema import RegionSpec

            region = build_region(RegionSpec(type="named", name=spec.name), key, file, case)
            return SprayZone.from_region(region)
        if spec.type == "cone":
            return SprayZone.cone(spec.origin, d, math.radians(spec.half_angle), spec.length)
        if spec.type == "frustum":
            return SprayZone.frustum(spec.origin, d, spec.r0, spec.r1, spec.length)
        mode = REVOLVED if spec.section == "revolved" else EXTRUDED
        kw = {} if mode == REVOLVED else {"e1": spec.e1, "w_lo": spec.w_lo, "w_hi": spec.w_hi}
        return SprayZone(mode, spec.origin, d, spec.points, **kw)
    except CaseError:
        raise
    except (ValueError, TypeError) as err:
        raise CaseError(f"invalid spray zone: {err}", key=key, file=file) from None


class SprayProcess:
    """Zone tracking + liquid deposition for one run (see module docstring)."""

    def __init__(self, case, state, backend, walls=None):
        sp = case.spray
        self.state = state
        self.be = backend
        self.model = sp.model
        self.every = int(sp.deposit_every)
        state.add_array("residence", (4,))  # zone time, exits, first entry, last exit
        state.add_array("spray", (3,))      # liquid received, hits, wetted fraction
        self.zone = zone_from_spec(sp.zone, case)
        self.zone_volume = self.zone.volume()
        self.tracker = ZoneTracker(self.zone, state) if sp.track or sp.model == "zone" else None
        self.mass_flow = float(sp.mass_flow) if sp.model == "zone" else 0.0
        self.liquid_density, self.film_thickness = float(sp.liquid_density), float(sp.film_thickness)
        self.ledger = {"sprayed": 0.0, "on_particles": 0.0, "overspray": 0.0}
        self.continuous = None
        self.droplets: list = []
        if sp.model in ("nozzle_zone", "raycast"):
            self.continuous = self._continuous_model(sp)
            self.mass_flow = sum(n.mass_flow for n in sp.nozzles)
        elif sp.model == "droplets":
            self.droplets = self._droplet_sprays(case, walls)
            self.mass_flow = sum(d.rate * d.m_d for d in self.droplets)
        self._pending_dt = 0.0
        self._t_pending = 0.0
        #: where the particles are (:mod:`.ranks`): all here, or a rank's owned rows
        self.ranks = OneProcess()

    def set_ranks(self, ranks) -> None:
        """Deposit on the rows ``ranks`` owns and reduce the global sums over its ranks
        (the decomposition layer: :mod:`granulab.parallel.spray`)."""
        self.ranks = ranks
        if self.continuous is not None:
            self.continuous.ranks = ranks
        for d in self.droplets:
            d.ranks = ranks

    def _continuous_model(self, sp):
        from .liquid import Nozzle
        from .nozzle_zone import NozzleZoneSpray
        from .raycast import RaycastSpray

        nozzles = [Nozzle.from_spray_angle(n.position, n.direction, n.spray_angle, n.mass_flow,
                                           n.length, levels=n.levels, rays=n.rays)
                   for n in sp.nozzles]
        kw = {"liquid_density": sp.liquid_density, "film_thickness": sp.film_thickness}
        if sp.model == "raycast":
            return RaycastSpray(nozzles, self.be, all_hits=sp.all_hits, **kw)
        return NozzleZoneSpray(nozzles, self.be, **kw)

    def _droplet_sprays(self, case, walls):
        from .droplets import DropletSpray

        d = case.spray.droplets
        gas = case.gas
        out = []
        for k, n in enumerate(case.spray.nozzles):
            axis = np.asarray(n.direction, float) / np.linalg.norm(n.direction)
            centre = np.asarray(n.position, float) + d.release_radius * axis  # ahead of the tip
            out.append(DropletSpray(
                self.be, centre, n.direction, 0.5 * math.radians(n.spray_angle), d.speed,
                d.rate, d.diameter, d.density, d.release_radius, case.domain.lo, case.domain.hi,
                walls, gas_density=gas.density if gas is not None else 1.204,
                gas_viscosity=gas.viscosity if gas is not None else 1.81e-5,
                gravity=case.dem.gravity, seed=case.run.seed + 7919 * (k + 1),
                spread_factor=d.spread_factor))
        return out

    # ------------------------------------------------------------------ stepping
    def after_step(self, t0: float, dt: float, gas_cells=None) -> None:
        """After the DEM step from t0 to t0 + dt [s]: track, then (every ``deposit_every``
        steps, for the whole interval) deposit.  ``gas_cells``: (u (nx,ny,nz,3), lo, h) of
        the gas for the droplets, or None."""
        if self.tracker is not None:
            self.tracker.step(t0, dt)
        if self._pending_dt == 0.0:
            self._t_pending = t0
        self._pending_dt += dt
        if self.every > 1 and not self._pending_dt >= self.every * dt * (1 - 1e-9):
            return
        h, t_start = self._pending_dt, self._t_pending
        self._pending_dt = 0.0
        st = self.state
        if self.model == "zone" and self.mass_flow > 0.0:
            self._deposit_zone(h)
        elif self.continuous is not None:
            k = self.ranks.n_owned(st.n)
            step = self.continuous.deposit(st.x[:k], st.radius[:k], h, st.liquid[:k],
                                           st.spray[:k], pid=st.pid[:k])
            self.ledger["sprayed"] += step.sprayed
            self.ledger["on_particles"] += step.deposited
            self.ledger["overspray"] += step.passed
        elif self.droplets:
            u, lo, hh = gas_cells if gas_cells is not None else (None, None, None)
            for d in self.droplets:
                d.step(t_start, h, st.x, st.radius, st.pid, st.liquid, st.spray,
                       u_cells=u, grid_lo=lo, grid_h=hh)
            self._droplet_ledger()

    def _droplet_ledger(self) -> None:
        tot: dict[str, float] = {}
        for d in self.droplets:
            for k, v in d.ledger().items():
                if k not in ("overspray_ratio", "residual"):
                    tot[k] = tot.get(k, 0.0) + float(v)
        self.ledger = {"sprayed": tot["sprayed"], "on_particles": tot["on_particles"],
                       "on_walls": tot["on_walls"], "on_wall_films": tot.get("on_wall_films", 0.0),
                       "airborne": tot["airborne"],
                       "lost": tot["lost"], "overspray": tot["sprayed"] - tot["on_particles"],
                       "droplets_sprayed": tot["n_sprayed"], "droplets_airborne": tot["n_airborne"]}

    def _deposit_zone(self, dt: float) -> None:
        """The step's liquid M dt shared by the particles inside the zone in proportion to
        pi r^2; the total cross-section is summed over all ranks (:mod:`.ranks`)."""
        st, xp = self.state, self.be.xp
        m = self.mass_flow * dt
        self.ledger["sprayed"] += m
        k = self.ranks.n_owned(st.n)
        if k == 0 and not self.ranks.collective:
            self.ledger["overspray"] += m
            return
        inside = self.tracker.inside()[:k]
        a = xp.where(inside, st.radius[:k] * st.radius[:k], 0.0)
        total = float(self.ranks.sum(xp.sum(a).reshape(1))[0])
        if total <= 0.0:
            self.ledger["overspray"] += m
            return
        # liquid, received mass, spray events and wetted fraction as the other models book them
        book_deposit(self.be, a * (m / total), inside.astype(np.int8), st.radius[:k],
                     st.liquid[:k], st.spray[:k], self.liquid_density, self.film_thickness)
        self.ledger["on_particles"] += m

    # ------------------------------------------------------------------ collection
    def needs_drain(self) -> bool:
        return self.tracker is not None and self.tracker.needs_drain()

    def drain(self) -> dict[str, np.ndarray] | None:
        """Completed passes since the last drain (the pass table rows), or None."""
        if self.tracker is None:
            return None
        return self.tracker.drain()

    def drain_droplet_events(self) -> dict[str, np.ndarray] | None:
        """Removed droplets since the last call (t_born, t_removed, fate, pid, wall, x;
        ``nozzle`` index), or None without droplets."""
        if not self.droplets:
            return None
        parts = []
        for k, d in enumerate(self.droplets):
            ev = d.drain_events()
            ev["nozzle"] = np.full(len(ev["t_born"]), k, dtype=np.int32)
            parts.append(ev)
        return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}

    def stats(self) -> dict[str, float]:
        """Stats-row columns: particles, solid fraction (centres inside: sum V_p / V_zone),
        mean and max speed in the zone; passes so far; the liquid ledger [kg]."""
        st, xp = self.state, self.be.xp
        row: dict[str, float] = {}
        if self.tracker is not None:
            inside = self.tracker.inside() if st.n else None
            k = int(xp.count_nonzero(inside)) if st.n else 0
            row["spray_zone_particles"] = float(k)
            if k:
                r = st.radius[inside]
                speed = xp.sqrt(xp.sum(st.v[inside] ** 2, axis=1))
                row["spray_zone_solid_fraction"] = float(xp.sum(r ** 3)) * 4.0 / 3.0 * math.pi / self.zone_volume
                row["spray_zone_mean_speed"] = float(xp.mean(speed))
                row["spray_zone_max_speed"] = float(xp.max(speed))
            else:
                row.update({"spray_zone_solid_fraction": 0.0, "spray_zone_mean_speed": math.nan,
                            "spray_zone_max_speed": math.nan})
            row["spray_zone_exits"] = float(xp.sum(st.residence[:, 1])) if st.n else 0.0
            row["spray_passes_dropped"] = float(self.tracker.dropped)
        row.update({f"liquid_{k}": v for k, v in self.ledger.items()})
        return row

    def describe(self) -> dict:
        """The zone and model, for results.h5 and the report: mode, origin, axis, the
        section polygon, volume [m^3], axial length [m], model, mass flow [kg/s]."""
        z = self.zone
        return {"mode": "revolved" if z.mode == REVOLVED else "extruded",
                "origin": z.origin.tolist(), "axis": z.axis.tolist(),
                "vertices": z.vertices.tolist(), "e1": None if z.e1 is None else z.e1.tolist(),
                "w_lo": z.w_lo if z.mode == EXTRUDED else None,
                "w_hi": z.w_hi if z.mode == EXTRUDED else None,
                "volume": self.zone_volume, "length": z.length(), "model": self.model,
                "mass_flow": self.mass_flow}

    # ------------------------------------------------------------------ restart
    def state_dict(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, meta) for a checkpoint: ledger, pending interval, droplet phases."""
        arrays: dict[str, np.ndarray] = {}
        for k, d in enumerate(self.droplets):
            for name, a in d.state_dict().items():
                arrays[f"droplets{k}_{name}"] = np.asarray(a)
        meta = {"ledger": dict(self.ledger), "pending": [self._pending_dt, self._t_pending],
                "dropped": self.tracker.dropped if self.tracker is not None else 0}
        return arrays, meta

    def load_state_dict(self, arrays: dict, meta: dict) -> None:
        self.ledger = {k: float(v) for k, v in meta["ledger"].items()}
        self._pending_dt, self._t_pending = (float(v) for v in meta["pending"])
        if self.tracker is not None:
            self.tracker.dropped = int(meta["dropped"])
        for k, d in enumerate(self.droplets):
            pre = f"droplets{k}_"
            d.load_state_dict({name[len(pre):]: a for name, a in arrays.items() if name.startswith(pre)})


def build_spray(case, state, backend, walls=None) -> SprayProcess | None:
    """The run's :class:`SprayProcess`, or None when the case has no ``[spray]``;
    ``walls``: the DEM :class:`~granulab.dem.walls.WallSet` (droplets deposit on them)."""
    if getattr(case, "spray", None) is None:
        return None
    return SprayProcess(case, state, backend, walls)
