"""The ``wet`` subsystem: liquid on the particles and in their bridges (seed 001 section
2.2.2; seed 000 wet restitution).

Active with ``[dem] cohesion = "liquid_bridge"`` (the bridges live in the DEM kernels,
:mod:`granulab.dem.bridges`) or with a pair that uses the wet restitution
(``restitution_wet`` > 0).  It

* wets the particles present at the start with ``[wet] initial_liquid`` (a volume
  fraction of each particle, 001 table 3), a fresh run only;
* declares ``bridge_liquid`` (the liquid a particle holds in its bridges) and
  ``wet_tally`` (bridge formations, ruptures, lifetimes, impact speeds, forces:
  :data:`granulab.dem.bridges.WET_WIDTH` columns), and ``wetted_fraction`` for the wet
  restitution (the spray's wetted fraction when a spray runs, else ``[wet]
  wetted_fraction`` or 1 on wetted particles);
* keeps the **wall film cells** (:mod:`granulab.dem.wall_film`) with liquid bridges: the
  liquid on every wall cell ``wall_film (K,)`` [kg] (the DEM solver's device array,
  checkpointed here), initially the pair key ``wall_film_thickness`` (0: dry walls, 001's
  start) times the cell's area and the liquid density; a snapshot ``wall_film`` (the
  cells' liquid with their centres, areas and walls) at every output; per wall the film
  mass ``wall_film[<wall>]`` [kg] and wetted area ``wetted_area[<wall>]`` [m^2] in every
  stats row;
* keeps the ``liquid`` ledger: stocks ``bridges`` (liquid held in bridges; the films are
  the stock ``on_particles``, declared here when no spray declares it) and
  ``on_wall_films`` (the cells); film -> bridge -> wall cell moves change stocks and are
  not booked.  An outlet first ruptures the bridges of the particles it removes (the
  partners and cells get their shares back; :func:`granulab.dem.wall_film.release_removed_bridges`)
  and books what they carry.  The droplet spray's droplets that reach a wall go into
  the cell under their landing point (:func:`granulab.dem.wall_film.deposit_on_cells`,
  attached by the spray subsystem), so they stay in this stock; the continuous spray
  models' overspray leaves as their outflow ``overspray``;
* writes the bridge statistics to every stats row (``bridges_pp``, ``bridges_pw``,
  cumulative ``bridges_formed_pp`` ... of :func:`wet_stats`).
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..dem.bridges import (WET_CAP_PP, WET_CAP_PW, WET_FN_PP, WET_FN_PW, WET_FORM_PP,
                           WET_FORM_PW, WET_FT_PP, WET_FT_PW, WET_LIFE_PP, WET_LIFE_PW,
                           WET_NOW_PP, WET_NOW_PW, WET_RUPT_PP, WET_RUPT_PW, WET_UIM_PP,
                           WET_UIM_PW, WET_WIDTH)
from ..dem.contact.registry import C_LB
from ..dem.materials import P_E_WET, P_LB_RHO
from ..errors import invalid_key
from ..ledger import OUTFLOW
from ..dem.wall_film import release_removed_bridges
from .base import FieldSpec, RunContext, Subsystem, register_subsystem

log = logging.getLogger(__name__)
P = "per_particle"

# stats columns: name -> wet_tally column (cumulative sums over the particles)
_CUMULATIVE = {"bridges_formed_pp": WET_FORM_PP, "bridges_ruptured_pp": WET_RUPT_PP,
               "bridge_lifetime_sum_pp": WET_LIFE_PP, "bridge_impact_speed_sum_pp": WET_UIM_PP,
               "bridges_capped_pp": WET_CAP_PP, "bridges_formed_pw": WET_FORM_PW,
               "bridges_ruptured_pw": WET_RUPT_PW, "bridge_lifetime_sum_pw": WET_LIFE_PW,
               "bridge_impact_speed_sum_pw": WET_UIM_PW, "bridges_capped_pw": WET_CAP_PW}
_NOW = {"bridges_pp": WET_NOW_PP, "bridge_fn_sum_pp": WET_FN_PP, "bridge_ft_sum_pp": WET_FT_PP,
        "bridges_pw": WET_NOW_PW, "bridge_fn_sum_pw": WET_FN_PW, "bridge_ft_sum_pw": WET_FT_PW}


def wet_stats(tally: np.ndarray, bridge_liquid: np.ndarray) -> dict[str, float]:
    """One stats row from the host wet tallies (N, WET_WIDTH) and bridge liquid (N,) [kg]:
    cumulative counts and sums (``_CUMULATIVE``), the bridges intact at the last force
    evaluation with the sums of their normal and tangential force magnitudes [N]
    (``_NOW``), and the liquid held in bridges [kg]."""
    tot = tally.sum(axis=0) if tally.size else np.zeros(WET_WIDTH)
    row = {k: float(tot[c]) for k, c in _CUMULATIVE.items()}
    row.update({k: float(tot[c]) for k, c in _NOW.items()})
    row["bridge_liquid"] = float(bridge_liquid.sum()) if bridge_liquid.size else 0.0
    return row


def contact_class_stats(state, wall_moving: np.ndarray, xp) -> dict[str, float]:
    """001 tables 5-6 by partner type, one stats row: for ``pp`` (particle-particle),
    ``wall`` (stationary walls) and ``rotor`` (moving walls, ``wall_moving`` (n_w,) bool) the
    wet contacts engaged now (touching or bridged; pairs once), the sums of their normal
    and tangential force magnitudes [N] (contact plus bridge), and for the walls the
    cumulative bridge formations and their impact-speed sum [m/s] (the pairs' are in
    :func:`wet_stats`); and the simultaneous contact partners per particle: their sum over
    all particles and the number of particles with at least one (001 table 5, Fig. 8)."""
    from ..dem.forces import CT_NOW_COUNT, CT_NOW_FN, CT_NOW_FT, WT_BRIDGE_UIM, WT_BRIDGES, WT_FORCE, WT_TFORCE

    h = lambda a: float(a)  # noqa: E731
    row = {"wet_engaged_pp": h(xp.sum(state.coll[:, CT_NOW_COUNT])),
           "wet_fn_sum_pp": h(xp.sum(state.coll[:, CT_NOW_FN].astype(np.float64))),
           "wet_ft_sum_pp": h(xp.sum(state.coll[:, CT_NOW_FT].astype(np.float64)))}
    nw = int(wall_moving.shape[0])
    partners = xp.zeros(state.n, dtype=np.int64)
    if nw:
        tally = state.wall_tally[:, :nw].astype(np.float64)
        engaged = tally[:, :, WT_FORCE] != 0.0
        partners += xp.sum(engaged, axis=1)
        for name, sel in (("wall", np.nonzero(~wall_moving)[0]), ("rotor", np.nonzero(wall_moving)[0])):
            sub = tally[:, sel]
            row[f"wet_engaged_{name}"] = h(xp.count_nonzero(engaged[:, sel])) if sel.size else 0.0
            row[f"wet_fn_sum_{name}"] = h(xp.sum(xp.abs(sub[:, :, WT_FORCE]))) if sel.size else 0.0
            row[f"wet_ft_sum_{name}"] = h(xp.sum(sub[:, :, WT_TFORCE])) if sel.size else 0.0
            row[f"bridges_formed_{name}"] = h(xp.sum(sub[:, :, WT_BRIDGES])) if sel.size else 0.0
            row[f"bridge_impact_speed_sum_{name}"] = h(xp.sum(sub[:, :, WT_BRIDGE_UIM])) if sel.size else 0.0
    partners += state.contacts.partners(state.contacts.engaged())
    row["partners_sum"] = h(xp.sum(partners))
    row["particles_in_contact"] = h(xp.count_nonzero(partners))
    return row


@register_subsystem(before="probes")
class WetSubsystem(Subsystem):
    """Liquid on the particles and in their bridges (module docstring)."""

    name = "wet"
    FIELDS = (
        FieldSpec("bridge_liquid", P, (), np.float64, "kg", "liquid held in the particle's "
                  "liquid bridges (its own shares; both shares of its wall bridges)", results=True,
                  vtk=True),
        FieldSpec("wet_tally", P, (WET_WIDTH,), np.float64, "-", "bridge tallies "
                  "(granulab.dem.bridges.WET_*): formed, ruptured, lifetime sum [s], impact speed "
                  "sum [m/s], capped; the same at walls; intact now with force sums [N]; liquid "
                  "taken from / given to the wall film cells [kg] (cumulative); wall-bridge events "
                  "of the step", results=True),
        FieldSpec("wetted_fraction", P, (), np.float64, "-", "wetted surface fraction phi for "
                  "the wet restitution e(phi) (000)", results=True, vtk=True),
    )

    def __init__(self, case, ctx: RunContext, dem):
        self.ctx = ctx
        self.dem = dem
        self.be = ctx.backend
        self.section = case.wet
        self.bridges = dem.model.cohesion == C_LB
        self.spray = ctx.get("spray")
        pp = dem.model.pp
        self.cells = dem.solver.cells if self.bridges else None
        self.restitution = bool(np.any(pp[..., P_E_WET] > 0))
        st = ctx.state
        if self.section is not None and self.section.initial_liquid > 0 and st.n:
            self._wet_initial(st, pp)
        if self.cells is not None:  # the solver filled the cells with their initial film
            dem.flow.release = lambda state, mask: release_removed_bridges(
                state, mask, dem.solver.wall_film)
        self._ledger(ctx)

    @classmethod
    def build(cls, case, ctx):
        dem = ctx.get("dem")
        if dem is None:
            return None
        uses = dem.model.cohesion == C_LB or bool(np.any(dem.model.pp[..., P_E_WET] > 0))
        if not uses:
            if case.wet is not None:
                raise invalid_key(case.source, "wet", "[wet] needs wet contacts: [dem] cohesion = "
                                  "\"liquid_bridge\" or an interaction with restitution_wet > 0",
                                  "section given")
            return None
        return cls(case, ctx, dem)

    def fields(self):
        out = list(self.FIELDS)
        if not self.bridges:
            out = [f for f in out if f.name == "wetted_fraction"]
        if not self.restitution:
            out = [f for f in out if f.name != "wetted_fraction"]
        if self.spray is None:  # the films' field is the spray's; without one it is ours
            from .core import SpraySubsystem

            out += [f for f in SpraySubsystem.FIELDS if f.name == "liquid"]
        return out

    def _wet_initial(self, st, pp) -> None:
        """Film liquid = initial_liquid x particle volume x the material's liquid density."""
        be = self.be
        mat = be.to_host(st.material)
        r = be.to_host(st.radius)
        rho_l = pp[mat, mat, P_LB_RHO]
        vol = 4.0 / 3.0 * math.pi * r ** 3
        st.liquid[...] = be.xp.asarray(self.section.initial_liquid * vol * rho_l)

    def _ledger(self, ctx: RunContext) -> None:
        # the stocks read the run's particle state (under MPI the gathered one, not a
        # rank's slab: granulab.parallel.wet), as the spray's stock does
        led, xp, st = ctx.ledger("liquid", "kg"), self.be.xp, ctx.state
        if "on_particles" not in led.stocks():
            led.add_stock("on_particles", lambda: float(xp.sum(st.liquid)) if st.n else 0.0)
            flow = self.dem.flow
            if flow.outlets:
                led.add_flow("outlets", OUTFLOW, lambda: flow.removed["liquid"])
        if self.bridges:
            led.add_stock("bridges", lambda: float(xp.sum(st.bridge_liquid)) if st.n else 0.0)
            solver = self.dem.solver
            led.add_stock("on_wall_films", lambda: float(xp.sum(solver.wall_film)))
        self.led = led

    def _update_wetted_fraction(self) -> None:
        st, xp = self.ctx.state, self.be.xp
        if not st.n:
            return
        if self.spray is not None and hasattr(st, "spray"):
            st.wetted_fraction[...] = st.spray[:, 2]
        elif self.section is not None and self.section.wetted_fraction is not None:
            st.wetted_fraction[...] = xp.where(st.liquid > 0, self.section.wetted_fraction, 0.0)
        else:
            st.wetted_fraction[...] = xp.where(st.liquid > 0, 1.0, 0.0)

    def at_start(self) -> None:
        if self.restitution:
            self._update_wetted_fraction()

    def after_dem_step(self, step: int, time: float) -> None:
        if self.restitution:
            self._update_wetted_fraction()

    def wall_film_by_wall(self) -> dict[str, tuple[float, float]]:
        """Per wall (by name; a box's faces as its planes): (film mass [kg], wetted area
        [m^2], the cells with film > 0)."""
        walls = self.dem.model.walls
        m, a = self.cells.wall_totals(self.be.to_host(self.dem.solver.wall_film), len(walls))
        return {name: (float(m[k]), float(a[k])) for k, name in enumerate(walls.names)}

    def at_output(self, out, time: float, index: int) -> None:
        if self.cells is None or out.store is None:
            return
        c = self.cells
        out.store.write_snapshot("wall_film", time, {
            "film": self.be.to_host(self.dem.solver.wall_film), "area": c.area,
            "centre": c.centre, "wall": c.wall},
            attrs={"walls": list(self.dem.model.walls.names), "cell_size": c.cell_size})

    def at_checkpoint(self):
        if self.cells is None:
            return {}, {}
        return {"wet_wall_film": self.be.to_host(self.dem.solver.wall_film)}, {}

    def restore(self, arrays, meta) -> None:
        if self.cells is None or "wet_wall_film" not in arrays:
            return
        film = np.asarray(arrays["wet_wall_film"], dtype=np.float64)
        if film.shape != (self.cells.n,):
            raise ValueError(f"checkpoint wall film has {film.shape} cells, the case {self.cells.n} "
                             "([wet] wall_cell_size or the walls changed)")
        self.dem.solver.wall_film[...] = self.be.xp.asarray(film)

    def stats(self) -> dict[str, float]:
        if not self.bridges:
            return {}
        h, st = self.be.to_host, self.ctx.state
        if not st.n:
            row = wet_stats(np.zeros((0, WET_WIDTH)), np.zeros(0))
        else:
            row = wet_stats(h(st.wet_tally), h(st.bridge_liquid))
            walls = self.dem.model.walls
            moving = np.array([bool(np.any(np.asarray(walls.kin)[k, 0:6] != 0.0)) for k in range(len(walls))],
                              dtype=bool)
            row.update(contact_class_stats(st, moving, self.be.xp))
        for name, (m, a) in self.wall_film_by_wall().items():
            row[f"wall_film[{name}]"] = m
            row[f"wetted_area[{name}]"] = a
        return row
