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

from ..dem.forces import COLL_BINS, COLL_BINS_PER_DECADE, COLL_V_MIN, CT_COUNT, CT_HIST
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


class CompartmentProbe:
    """Samples compartment membership every ``every`` DEM steps (see module docstring)."""

    def __init__(self, compartments: list[tuple[str, object]], every: int, dt: float):
        self.names = [n for n, _ in compartments]
        self.regions = [r for _, r in compartments]
        self.every = max(1, int(every))
        self.interval = self.every * dt
        K = len(self.names)
        self.transfers = np.zeros((K + 1, K + 1), dtype=np.int64)
        self.particle_time = np.zeros(K + 1)
        self.collisions = np.zeros(K + 1)
        self.speed_sum = np.zeros(K + 1)
        self.impact_hist = np.zeros((K + 1, COLL_BINS))
        self.samples = 0
        self._prev: dict[str, np.ndarray] | None = None  # pid-sorted: pid, comp, coll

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
        """One sample of the current state (host copies of x, v, coll, pid)."""
        to_host = backend.to_host
        pid = to_host(state.pid)
        if len(pid) == 0:
            return
        x, v, coll = to_host(state.x), to_host(state.v), to_host(state.coll)
        comp = self.assign(x)
        order = np.argsort(pid, kind="stable")
        pid, comp, coll = pid[order], comp[order], coll[order]
        speed = np.linalg.norm(v[order], axis=1)
        K1 = len(self.names) + 1
        self.particle_time += np.bincount(comp, minlength=K1) * self.interval
        self.speed_sum += np.bincount(comp, weights=speed, minlength=K1)
        prev = self._prev
        if prev is not None:
            pos = np.searchsorted(prev["pid"], pid)
            pos = np.minimum(pos, len(prev["pid"]) - 1)
            seen = prev["pid"][pos] == pid
            a, b = prev["comp"][pos[seen]], comp[seen]
            moved = a != b
            np.add.at(self.transfers, (a[moved], b[moved]), 1)
            dcoll = np.maximum(coll[seen] - prev["coll"][pos[seen]], 0.0)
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
                "collisions": float(self.collisions[k]),
                "collision_frequency": float(self.collisions[k] / (mean_n ** 2 * T)) if mean_n > 0 else math.nan,
                "impact_speed_counts": self.impact_hist[k].tolist(),
            }
        return out

    # ------------------------------------------------------------------ restart
    def state_dict(self) -> tuple[dict[str, np.ndarray], dict]:
        arrays = {"probe_transfers": self.transfers, "probe_particle_time": self.particle_time,
                  "probe_collisions": self.collisions, "probe_speed_sum": self.speed_sum,
                  "probe_impact_hist": self.impact_hist}
        if self._prev is not None:
            arrays.update({f"probe_prev_{k}": v for k, v in self._prev.items()})
        return arrays, {"samples": self.samples, "has_prev": self._prev is not None}

    def load_state_dict(self, arrays: dict, meta: dict) -> None:
        self.transfers = np.array(arrays["probe_transfers"], dtype=np.int64)
        self.particle_time = np.array(arrays["probe_particle_time"], dtype=float)
        self.collisions = np.array(arrays["probe_collisions"], dtype=float)
        self.speed_sum = np.array(arrays["probe_speed_sum"], dtype=float)
        self.impact_hist = np.array(arrays["probe_impact_hist"], dtype=float)
        self.samples = int(meta["samples"])
        self._prev = ({k: np.array(arrays[f"probe_prev_{k}"]) for k in ("pid", "comp", "coll")}
                      if meta["has_prev"] else None)
