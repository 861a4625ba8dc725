"""The spray during a run: the zone tracker, the deposition model and the liquid ledger.

:func:`build_spray` turns a case's ``[spray]`` into a :class:`SprayProcess` (or None);
the :class:`~granulab.simulation.Simulation` calls :meth:`SprayProcess.after_step` after
every DEM step, collects the completed spray-zone passes with :meth:`drain` into the
``spray_passes`` events of ``results.h5``, and adds :meth:`stats` to every stats row.

Deposition models (registry :data:`DEPOSITION_MODELS`, keyword ``spray.model``):

* ``none``: residence tracking only;
* ``zone``: the liquid mass flow M is shared, every step, by the particles inside the
  zone in proportion to their cross-section, dm_i = M dt pi r_i^2 / sum_zone pi r_j^2
  (the spray-domain idea of Suzzi et al. 2012 / Fries et al. 2011 cited in 004 §1);
  with no particle in the zone the step's liquid is overspray;
* ``nozzle_zone``, ``raycast``, ``droplets``: the models of seed 000, 003 §3.4, 004 §2.3.1.

Ledger [kg]: sprayed = on particles + overspray (+ on walls + airborne for droplets).
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..errors import CaseError
from .tracker import ZoneTracker
from .zone import EXTRUDED, REVOLVED, SprayZone

log = logging.getLogger(__name__)

DEPOSITION_MODELS = ("none", "zone", "nozzle_zone", "raycast", "droplets")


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

    def __init__(self, case, state, backend):
        sp = case.spray
        self.case = case
        self.spec = sp
        self.state = state
        self.be = backend
        self.model = sp.model
        self.zone = zone_from_spec(sp.zone, case)
        self.zone_volume = self.zone.volume()
        self.tracker = ZoneTracker(self.zone, state) if sp.track or sp.model == "zone" else None
        self.mass_flow = float(sp.mass_flow) if sp.model == "zone" else 0.0
        self.ledger = {"sprayed": 0.0, "on_particles": 0.0, "overspray": 0.0}
        if sp.model in ("nozzle_zone", "raycast", "droplets"):
            raise CaseError(f"spray model {sp.model!r} is not available in this build yet; "
                            "available: none, zone", key="spray.model", file=case.source)

    # ------------------------------------------------------------------ stepping
    def after_step(self, t0: float, dt: float) -> None:
        """After the DEM step from t0 to t0 + dt [s]: track, then deposit."""
        if self.tracker is not None:
            self.tracker.step(t0, dt)
        if self.mass_flow > 0.0:
            self._deposit_zone(dt)

    def _deposit_zone(self, dt: float) -> None:
        st, xp = self.state, self.be.xp
        m = self.mass_flow * dt
        self.ledger["sprayed"] += m
        if st.n == 0:
            self.ledger["overspray"] += m
            return
        a = xp.where(self.tracker.inside(), st.radius * st.radius, 0.0)
        total = float(xp.sum(a))
        if total <= 0.0:
            self.ledger["overspray"] += m
            return
        dm = a * (m / total)
        st.liquid += dm
        st.spray[:, 0] += dm
        self.ledger["on_particles"] += m

    # ------------------------------------------------------------------ collection
    def needs_drain(self) -> bool:
        return self.tracker is not None and self.tracker.needs_drain()

    def drain(self) -> dict[str, np.ndarray] | None:
        """Completed passes since the last drain (the pass table rows), or None."""
        if self.tracker is None:
            return None
        return self.tracker.drain()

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
    def state_dict(self) -> dict:
        return {"ledger": dict(self.ledger),
                "dropped": self.tracker.dropped if self.tracker is not None else 0}

    def load_state_dict(self, d: dict) -> None:
        self.ledger = {k: float(v) for k, v in d["ledger"].items()}
        if self.tracker is not None:
            self.tracker.dropped = int(d["dropped"])


def build_spray(case, state, backend) -> SprayProcess | None:
    """The run's :class:`SprayProcess`, or None when the case has no ``[spray]``."""
    if getattr(case, "spray", None) is None:
        return None
    return SprayProcess(case, state, backend)
