"""Where the spray's particles are: all on this process (:class:`OneProcess`, the
default), or the owned rows of one MPI rank (:class:`granulab.parallel.spray.RankSums`).

The continuous spray models apply liquid particle by particle, but three quantities are
global: the zone model's total cross-section of the particles inside the zone (the
spray rate is shared over them), the nozzle-zone model's per-level cross-section sums
(the shadowing recursion) and, for the ray caster, which particle a ray meets first.
The models ask this object for them, so the one-process code path is unchanged (the
local value is the global one) and a decomposed run reduces them over the ranks.  The
droplet model (:mod:`.droplets`) asks for the particle count and largest radius over all
particles (its cell size bounds the sub-steps, so every rank flies the droplets alike)
and, on ranks only (``collective``), for each droplet's first event over the ranks.
"""
from __future__ import annotations


class OneProcess:
    """The spray acts on all ``n`` rows of the state it is given (one process)."""

    #: False: no rank waits for this one, so a step without particles may skip the work
    collective = False

    def n_owned(self, n: int) -> int:
        """Rows of the state the spray deposits on: all ``n``."""
        return n

    def sum(self, values):
        """Elementwise sum over the ranks of ``values`` (k,) (an array of the backend):
        on one process, ``values`` itself."""
        return values

    def first_hits(self, hit, t_hit, pid):
        """(hit, missed): the rays' first particles (R,) local index, -1 none; missed:
        the number of rays that hit nothing anywhere, or None (count the -1 entries).
        One process: the caster's own first hits."""
        return hit, None

    def extent(self, n: int, r_max: float) -> tuple[int, float]:
        """(particle count, largest radius [m]) over the ranks, given this process's
        ``n`` rows and their largest radius: on one process, the same."""
        return n, r_max
