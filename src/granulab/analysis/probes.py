"""Online compartment probe (issue 6 items 4-5; seed 002 §4.1.3 and Fig. 4.9).

Every ``analysis.sample_interval`` the probe copies the particle positions, velocities and
collision counters to the host (the only host copy of the analysis, and not per step),
assigns each particle to the first compartment containing its centre (index K =
"outside all"), and accumulates:

* ``transfers (K+1, K+1)``: particles that were in compartment i at the previous sample
  and are in j now (seed 002 Fig. 4.9: particles transferred between bottom and top);
* per compartment: particle-time [s] (sum over samples of count x interval), the
  collisions of its particles (half the sum of the per-particle counters' increments:
  each collision is counted by both partners) and their impact normal speeds in the
  kernels' log bins (the relative collision-velocity distribution), and the sum of
  particle speeds;
* collision frequency per compartment as seed 002 §4.1.3 defines it,
  f = collisions / (N_c^2 dt), N_c the compartment's mean particle count over the time dt.

The probe is host-side NumPy on purpose: compartments are any geometry regions
(apparatus vessels minus inserts, slabs), which only the host evaluates.
"""
from __future__ import annotations

import math

import numpy as np

from ..dem.bridges import WET_FORM_PP, WET_UIM_PP
from ..dem.forces import (COLL_BINS, COLL_BINS_PER_DECADE, COLL_V_MIN, CT_COUNT, CT_HIST, CT_NOW,
                          CT_SPEED, WT_BRIDGE_UIM, WT_BRIDGES, WT_FORCE, WT_IMPACT_SPEED,
                          WT_IMPACTS, WT_TFORCE)
from ..errors import CaseError


def impact_speed_edges() -> np.ndarray:
    """Edges (COLL_BINS + 1,) [m/s] of the kernels' impact-speed bins (the first bin also
    holds slower impacts, the last faster ones)."""
    return COLL_V_MIN * 10.0 ** (np.arange(COLL_BINS + 1) / COLL_BINS_PER_DECADE)


def resolve_compartments(case) -> list[tuple[str, object]]:
    """(name, region) of the case's compartments: ``[analysis] compartments``, else the
    apparatus's "bottom"/"top" (top-spray), "wurster_tube"/"annulus"/"fountain" (Wurster),
    "spout"/"annulus" (spouted bed) when it has them; [] otherwise."""
    from ..apparatus import resolve_apparatus
    from ..geometry.regions import BoxRegion

    app = resolve_apparatus(case)
    specs = case.analysis.compartments
    out = []
    if specs:
        for k, c in enumerate(specs):
            if c.z_min is not None or c.z_max is not None:
                lo, hi = list(case.domain.lo), list(case.domain.hi)
                lo[2] = c.z_min if c.z_min is not None else lo[2]
                hi[2] = c.z_max if c.z_max is not None else hi[2]
                out.append((c.name, BoxRegion(lo, hi, name=c.name)))
                continue
            name = c.region or c.name
            if app is None or name not in app.regions:
                have = ", ".join(sorted(app.regions)) if app is not None else "(no [apparatus])"
                raise CaseError(f"compartment {c.name!r}: unknown region {name!r}; defined: {have}; "
                                "or give z_min / z_max", key=f"analysis.compartments.{k}",
                                file=case.source)
            out.append((c.name, app.regions[name]))
        return out
    if app is None:
        return []
    for group in (("wurster_tube", "annulus", "fountain", "gap"), ("spout", "annulus"),
                  ("bottom", "top")):
        if all(g in app.regions for g in group):
            return [(g, app.regions[g]) for g in group]
    return []


def build_probes(case, walls, spray, dt: float) -> dict:
    """The run's probes, by name, all sampled every ``analysis.sample_interval``:
    ``compartment`` (when there are compartments), ``spray_zone`` (the zone as a
    one-compartment probe: fraction of particles inside, their speed and spin, collision
    frequency and impact speeds inside, seed 000), ``contact`` (always)."""
    every = round(case.analysis.sample_interval / dt)
    probes: dict = {}
    comps = resolve_compartments(case)
    if comps:
        probes["compartment"] = CompartmentProbe(comps, every, dt, key="probe")
    if spray is not None and spray.tracker is not None:
        probes["spray_zone"] = CompartmentProbe([("spray_zone", spray.zone)], every, dt, key="zoneprobe")
    kin = np.asarray(walls.kin) if len(walls) else np.zeros((0, 9))
    probes["contact"] = ContactProbe(list(walls.names), [bool(np.any(r[0:6] != 0.0)) for r in kin],
                                     every, dt, bridges=case.dem.cohesion == "liquid_bridge")
    return probes


class CompartmentProbe:
    """Samples compartment membership every ``every`` DEM steps (see module docstring)."""

    def __init__(self, compartments: list[tuple[str, object]], every: int, dt: float,
                 key: str = "probe"):
        self.key = key
        self.names = [n for n, _ in compartments]
        self.regions = [r for _, r in compartments]
        self.every = max(1, int(every))
        self.interval = self.every * dt
        K = len(self.names)
        self.transfers = np.zeros((K + 1, K + 1), dtype=np.int64)
        self.particle_time = np.zeros(K + 1)
        self.collisions = np.zeros(K + 1)
        self.speed_sum = np.zeros(K + 1)
        self.omega_sum = np.zeros(K + 1)
        self.impact_hist = np.zeros((K + 1, COLL_BINS))
        self.samples = 0
        # pid, comp, coll of the last sample in its row order (older checkpoints: by pid)
        self._prev: dict[str, np.ndarray] | None = None

    def __bool__(self) -> bool:
        return bool(self.names)

    def assign(self, x: np.ndarray) -> np.ndarray:
        """Compartment index (n,) int of positions x (n, 3): first match, K = outside."""
        K = len(self.names)
        comp = np.full(len(x), K, dtype=np.int64)
        free = np.ones(len(x), dtype=bool)
        for k, reg in enumerate(self.regions):
            hit = free & np.asarray(reg.contains(x), dtype=bool) if len(x) else free
            comp[hit] = k
            free &= ~hit
        return comp

    def sample(self, state, backend) -> None:
        """One sample of the current state (host copies of x, v, coll, pid).

        The sums run in the state's row order.  The previous sample's membership and
        counters are matched to this one's rows by particle id: directly when the rows
        hold the same ids in the same order (between two re-sorts of the state), else
        through a sort by id.  The matched quantities are counts (transfers, collision
        and impact-bin increments, integers in float64), so either way gives the same
        sums to the last bit."""
        to_host = backend.to_host
        pid = np.array(to_host(state.pid))
        if len(pid) == 0:
            return
        xp = backend.xp
        # to the host: positions (the regions are host-side), speeds and the counters used
        x = to_host(state.x)
        speed = to_host(xp.sqrt(xp.sum(state.v * state.v, axis=1)))
        coll = np.array(to_host(state.coll[:, :CT_HIST + COLL_BINS]))
        comp = self.assign(x)
        K1 = len(self.names) + 1
        self.particle_time += np.bincount(comp, minlength=K1) * self.interval
        self.speed_sum += np.bincount(comp, weights=speed, minlength=K1)
        if hasattr(state, "w"):
            omega = to_host(xp.sqrt(xp.sum(state.w * state.w, axis=1)))
            self.omega_sum += np.bincount(comp, weights=omega, minlength=K1)
        prev = self._prev
        if prev is not None:
            if np.array_equal(prev["pid"], pid):
                a, b, dcoll = prev["comp"], comp, coll - prev["coll"]
            else:
                order = np.argsort(prev["pid"], kind="stable")
                p_pid = prev["pid"][order]
                pos = np.minimum(np.searchsorted(p_pid, pid), len(p_pid) - 1)
                seen = p_pid[pos] == pid
                at = order[pos[seen]]
                a, b, dcoll = prev["comp"][at], comp[seen], coll[seen] - prev["coll"][at]
            moved = a != b
            np.add.at(self.transfers, (a[moved], b[moved]), 1)
            np.maximum(dcoll, 0.0, out=dcoll)
            self.collisions += 0.5 * np.bincount(b, weights=dcoll[:, CT_COUNT], minlength=K1)
            for q in range(COLL_BINS):
                self.impact_hist[:, q] += 0.5 * np.bincount(b, weights=dcoll[:, CT_HIST + q],
                                                            minlength=K1)
        self._prev = {"pid": pid, "comp": comp, "coll": coll}
        self.samples += 1

    def counts(self, state, backend) -> dict[str, float]:
        """Stats-row columns: current particle count per compartment."""
        if not self.names or state.n == 0:
            return {}
        c = np.bincount(self.assign(backend.to_host(state.x)), minlength=len(self.names) + 1)
        return {f"compartment_particles[{n}]": float(c[k]) for k, n in enumerate(self.names)}

    def summary(self) -> dict:
        """Per compartment: mean particle count, mean speed [m/s], collisions, collision
        frequency (seed 002 §4.1.3) [1/s], transfers to every other compartment per second
        (``transfers_per_s[i][j]``: from i to j)."""
        names = [*self.names, "outside"]
        t_samples = self.samples * self.interval       # what particle_time covers
        T = max(self.samples - 1, 1) * self.interval   # what transfers and collisions cover
        out = {"names": names, "sample_interval": self.interval, "samples": self.samples,
               "transfers_per_s": (self.transfers / T).tolist(),
               "impact_speed_edges": impact_speed_edges().tolist(), "compartments": {}}
        for k, n in enumerate(names):
            pt = float(self.particle_time[k])
            mean_n = pt / t_samples if t_samples > 0 else 0.0
            out["compartments"][n] = {
                "mean_particles": mean_n,
                "mean_speed": float(self.speed_sum[k] * self.interval / pt) if pt > 0 else math.nan,
                "mean_angular_speed": float(self.omega_sum[k] * self.interval / pt) if pt > 0 else math.nan,
                "fraction_of_particles": float(pt / self.particle_time.sum()) if self.particle_time.sum() > 0 else math.nan,
                "collisions": float(self.collisions[k]),
                "collision_frequency": float(self.collisions[k] / (mean_n ** 2 * T)) if mean_n > 0 else math.nan,
                "impact_speed_counts": self.impact_hist[k].tolist(),
            }
        return out

    # ------------------------------------------------------------------ restart
    def state_dict(self) -> tuple[dict[str, np.ndarray], dict]:
        a = {"transfers": self.transfers, "particle_time": self.particle_time,
             "collisions": self.collisions, "speed_sum": self.speed_sum,
             "impact_hist": self.impact_hist, "omega_sum": self.omega_sum}
        if self._prev is not None:
            a.update({f"prev_{k}": v for k, v in self._prev.items()})
        return ({f"{self.key}_{k}": v for k, v in a.items()},
                {"samples": self.samples, "has_prev": self._prev is not None})

    def load_state_dict(self, arrays: dict, meta: dict) -> None:
        g = lambda k: np.array(arrays[f"{self.key}_{k}"])  # noqa: E731
        self.transfers = g("transfers").astype(np.int64)
        self.particle_time = g("particle_time").astype(float)
        self.collisions = g("collisions").astype(float)
        self.speed_sum = g("speed_sum").astype(float)
        self.impact_hist = g("impact_hist").astype(float)
        self.omega_sum = g("omega_sum").astype(float)
        self.samples = int(meta["samples"])
        self._prev = ({k: g(f"prev_{k}") for k in ("pid", "comp", "coll")}
                      if meta["has_prev"] else None)


class ContactProbe:
    """Contact statistics by partner type, sampled with the compartment probe (seed 001
    tables 5-6, Fig. 8): at every sample the contacts of that instant -- particle-particle
    pairs (each once, from the owner's tally), particle-wall and particle-rotor (a moving
    wall) contacts -- with their normal and tangential force magnitudes, and each
    particle's number of simultaneous contact partners.  Mean impact (contact) velocities
    and contact rates come from the run's cumulative impact counters.

    With liquid bridges (``bridges``) a contact is 001's wet contact, from the touch of
    the liquid layers to the bridge's rupture (its section 2.2.2): a pair or wall counts
    while it touches *or* is bridged (the force kernel adds the bridge-only pairs to the
    instant tallies; a wall's normal force, contact plus bridge, is nonzero while
    engaged), its force is the contact's plus the bridge's, and the contact velocity and
    the contact rate count the bridge formations with their impact speeds
    (``wet_contacts`` per partner type), besides the solid touches (``impacts``)."""

    MAX_PARTNERS = 16

    def __init__(self, wall_names: list[str], wall_moving: list[bool], every: int, dt: float,
                 bridges: bool = False):
        self.wall_type = np.array([2 if m else 1 for m in wall_moving], dtype=np.int64)  # 1 wall, 2 rotor
        self.every = max(1, int(every))
        self.bridges = bool(bridges)
        self.sums = np.zeros((3, 3))  # partner type x (contacts, sum |F_n|, sum |F_t|)
        self.partners = np.zeros(self.MAX_PARTNERS + 1)
        self.samples = 0
        self.last = None  # cumulative impact counters at the latest sample

    def sample(self, state, backend) -> None:
        """One sample: reductions on the device, a few numbers to the host."""
        if state.n == 0:
            return
        xp, h = backend.xp, backend.to_host
        coll = state.coll
        self.sums[0] += h(xp.sum(coll[:, CT_NOW:CT_NOW + 3], axis=0, dtype=np.float64))
        nw = len(self.wall_type)
        per_particle = xp.zeros(state.n, dtype=np.int64)
        impacts = {"pp": tuple(float(a) for a in h(xp.sum(coll[:, CT_COUNT:CT_SPEED + 1], axis=0,
                                                           dtype=np.float64)))}
        wet = {}
        if self.bridges and hasattr(state, "wet_tally"):
            f, u = h(xp.sum(state.wet_tally[:, [WET_FORM_PP, WET_UIM_PP]], axis=0))
            wet["pp"] = (float(f), float(u))
        if nw:
            tally = state.wall_tally[:, :nw]
            engaged = tally[:, :, WT_FORCE] != 0.0  # touching (dry: F_n > 0) or bridged
            per_particle += xp.sum(engaged, axis=1)
            for t, name in ((1, "wall"), (2, "rotor")):
                sel = np.nonzero(self.wall_type == t)[0]
                if sel.size:
                    # the float32 tallies summed in float64, without a float64 copy (all
                    # walls of one type, the usual case: no copy at all)
                    whole = sel.size == nw
                    sub = tally if whole else tally[:, sel]
                    n_on = float(xp.count_nonzero(engaged if whole else engaged[:, sel]))
                    fn = float(h(xp.sum(xp.abs(sub[:, :, WT_FORCE]), dtype=np.float64)))
                    col = h(xp.sum(sub, axis=(0, 1), dtype=np.float64))
                    ft, cnt, vsum, nb, ub = (col[c] for c in (WT_TFORCE, WT_IMPACTS, WT_IMPACT_SPEED,
                                                              WT_BRIDGES, WT_BRIDGE_UIM))
                    self.sums[t] += [n_on, fn, ft]
                    impacts[name] = (float(cnt), float(vsum))
                    if self.bridges:
                        wet[name] = (float(nb), float(ub))
        per_particle += state.contacts.partners(state.contacts.engaged())
        self.partners += h(xp.bincount(xp.minimum(per_particle, self.MAX_PARTNERS),
                                       minlength=self.MAX_PARTNERS + 1))
        self.last = {"impacts": impacts, "particles": int(state.n), "time": float(state.time)}
        if wet:
            self.last["wet"] = wet
        self.samples += 1

    def summary(self) -> dict:
        """Per partner type (P-P, P-W, P-R): mean contacts at an instant, mean |F_n| and
        |F_t| per contact [N], their ratio, mean impact velocity [m/s] and impacts per
        particle per second (with bridges also ``wet_contacts``, ``mean_contact_velocity``
        and ``wet_contacts_per_particle_per_s`` from the bridge formations); the
        distribution of simultaneous contact partners, its mean over all particles and
        over the particles with at least one partner."""
        out = {"samples": self.samples, "partner_types": {}, "bridges": self.bridges}
        names = ("particle-particle", "particle-wall", "particle-rotor")
        keys = ("pp", "wall", "rotor")
        for t in range(3):
            n, fn, ft = self.sums[t]
            d = {"mean_contacts": n / self.samples if self.samples else math.nan,
                 "mean_normal_force": fn / n if n else math.nan,
                 "mean_tangential_force": ft / n if n else math.nan}
            d["normal_to_tangential"] = d["mean_normal_force"] / d["mean_tangential_force"] \
                if n and ft > 0 else math.nan
            last = self.last
            T = last["time"] if last is not None else 0.0
            if last is not None and keys[t] in last["impacts"]:
                cnt, vsum = last["impacts"][keys[t]]
                if t == 0:
                    cnt, vsum = cnt / 2.0, vsum / 2.0  # both partners count a collision
                d["impacts"] = cnt
                d["mean_impact_velocity"] = vsum / cnt if cnt else math.nan
                d["impacts_per_particle_per_s"] = cnt / (last["particles"] * T) if T > 0 else math.nan
            if last is not None and keys[t] in last.get("wet", {}):
                cnt, vsum = last["wet"][keys[t]]  # pairs: formed once, by the owner
                d["wet_contacts"] = cnt
                d["mean_contact_velocity"] = vsum / cnt if cnt else math.nan
                d["wet_contacts_per_particle_per_s"] = cnt / (last["particles"] * T) if T > 0 else math.nan
            out["partner_types"][names[t]] = d
        tot = self.partners.sum()
        k = np.arange(self.MAX_PARTNERS + 1)
        out["partners_distribution"] = (self.partners / tot).tolist() if tot else []
        out["mean_partners"] = float(np.dot(k, self.partners) / tot) if tot else math.nan
        some = self.partners[1:].sum()
        out["mean_partners_in_contact"] = float(np.dot(k[1:], self.partners[1:]) / some) if some else math.nan
        return out

    def state_dict(self) -> tuple[dict[str, np.ndarray], dict]:
        return ({"contact_sums": self.sums, "contact_partners": self.partners},
                {"samples": self.samples, "last": self.last})

    def load_state_dict(self, arrays: dict, meta: dict) -> None:
        self.sums = np.array(arrays["contact_sums"], dtype=float)
        self.partners = np.array(arrays["contact_partners"], dtype=float)
        self.samples = int(meta["samples"])
        self.last = meta["last"]
