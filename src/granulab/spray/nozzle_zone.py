"""Nozzle-zone spray model with level-wise shadowing (000 slide "discrete particle model
-- nozzle region"; Fries, Dosta, Antonyuk, Heinrich, Palzer, Chem. Eng. Technol. 34, 2011).

The spray cone below a nozzle (tip at ``p``, axis ``d``, half-angle ``alpha``, height
``L``) is cut along the axis into ``n`` levels of thickness ``dz = L / n``; level 0 is the
one nearest the nozzle.  A particle j belongs to level i when its centre has the axial
distance ``z = (x_j - p) . d`` in ``[i dz, (i+1) dz)`` (``z = L`` counts to the last level)
and lies inside the cone, ``rho_j <= z tan(alpha)`` (centre criterion: a particle
straddling the cone surface is in if its centre is).  With

    A_csp,j = pi r_j^2                                  particle cross-section [m^2]
    A_lev,i = pi ((i + 1/2) dz tan(alpha))^2            cone cross-section at mid-level [m^2]

the suspension stream reaching level i is ``M^i`` [kg/s] (``M^0`` = the nozzle's mass
flow) and

    M_susp,j  = M^i A_csp,j / A_lev,i                   (000 slide "nozzle region")
    M^(i+1)   = M^i (1 - sum_j A_csp,j / A_lev,i)       (000 slide "nozzle region")

so particles shadow the levels below.  Clip: when ``S_i = sum_j A_csp,j / A_lev,i > 1``
the level intercepts the whole stream, ``M^(i+1) = 0``, and its particles share ``M^i``
in proportion to their cross-sections, ``M_susp,j = M^i A_csp,j / sum_j A_csp,j``.  Both
cases read ``M_susp,j = M^i (A_csp,j / A_lev,i) / max(S_i, 1)``.  The stream leaving the
last level, ``M^n``, passes unintercepted (overspray / to the wall).  Several nozzles act
independently; a particle inside two cones receives from both.

Vectorised on the backend's array module (NumPy / CuPy): levels by arithmetic, level
sums by ``bincount``, the level recursion by ``cumprod``; no per-particle Python loops.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..backend import Backend
from .liquid import (
    DEFAULT_FILM_THICKNESS,
    DEFAULT_LIQUID_DENSITY,
    Nozzle,
    SprayError,
    SprayStepLedger,
    book_deposit,
    check_positive,
    check_spray_arrays,
)
from .ranks import OneProcess

log = logging.getLogger(__name__)


def level_areas(nozzle: Nozzle) -> np.ndarray:
    """(n,) cone cross-section at the middle of each level, ``A_lev,i = pi ((i + 1/2)
    dz tan(alpha))^2`` [m^2] (module doc)."""
    dz = nozzle.length / nozzle.levels
    rho = (np.arange(nozzle.levels) + 0.5) * dz * nozzle.tan_half_angle
    return math.pi * rho * rho


def level_streams(xp, m0: float, fill):
    """Level recursion of 000 slide "nozzle region" with the clip of the module doc.

    fill : (n,) ``S_i = sum_j A_csp,j / A_lev,i`` [-].  Returns ``(M, M_out)``: (n,) the
    stream reaching each level ``M^i`` and the stream leaving the last level ``M^n``, in
    the unit of ``m0`` (kg/s, or kg for a step).
    """
    transmitted = 1.0 - xp.minimum(fill, 1.0)
    through = xp.cumprod(transmitted)
    m = xp.empty_like(fill)
    m[0] = m0
    m[1:] = m0 * through[:-1]
    return m, m0 * through[-1]


class NozzleZoneSpray:
    """Nozzle-zone spray model (module doc); registry name ``"nozzle_zone"``.

    Parameters
    ----------
    nozzles : the nozzles (each independent)
    backend : array namespace and kernel target
    liquid_density : [kg/m^3], for the film footprint of the wetted-fraction update
    film_thickness : [m], film footprint ``a = m / (rho_l h_f)`` (see :mod:`.liquid`)
    """

    name = "nozzle_zone"

    def __init__(self, nozzles: list[Nozzle], backend: Backend,
                 liquid_density: float = DEFAULT_LIQUID_DENSITY,
                 film_thickness: float = DEFAULT_FILM_THICKNESS):
        self.nozzles = list(nozzles)
        if not self.nozzles:
            raise SprayError("NozzleZoneSpray needs at least one nozzle")
        self.be = backend
        self.liquid_density = check_positive("liquid_density", liquid_density, "kg/m^3")
        self.film_thickness = check_positive("film_thickness", film_thickness, "m")
        xp = backend.xp
        # per nozzle, padded with one 'outside' bin (index n): area 1, stream 0
        self._area_ext = [xp.asarray(np.append(level_areas(nz), 1.0)) for nz in self.nozzles]
        self._pos = [xp.asarray(nz.position) for nz in self.nozzles]
        self._dir = [xp.asarray(nz.direction) for nz in self.nozzles]
        #: where the particles are (:mod:`.ranks`): the level sums are over all ranks
        self.ranks = OneProcess()

    def levels_of(self, k: int, x):
        """(N,) int64 level of every particle centre in nozzle k's cone; ``levels`` for
        particles outside the cone (module doc)."""
        xp, nz = self.be.xp, self.nozzles[k]
        rel = x - self._pos[k][None, :]
        z = rel @ self._dir[k]
        rho2 = xp.einsum("ij,ij->i", rel, rel) - z * z
        rc = z * nz.tan_half_angle
        inside = (z >= 0.0) & (z <= nz.length) & (rho2 <= rc * rc)
        level = xp.minimum(xp.floor(z * (nz.levels / nz.length)), nz.levels - 1)
        return xp.where(inside, level, nz.levels).astype(np.int64)

    def received_from(self, k: int, x, a_csp, dt: float):
        """Mass [kg] each particle receives from nozzle k in a step dt, and the mass that
        passes its last level.  a_csp: (N,) particle cross-sections [m^2]."""
        xp, nz = self.be.xp, self.nozzles[k]
        n = nz.levels
        level = self.levels_of(k, x)
        area = self._area_ext[k]
        fill = self.ranks.sum(xp.bincount(level, weights=a_csp, minlength=n + 1)[:n]) / area[:n]
        m_level, m_out = level_streams(xp, nz.mass_flow * dt, fill)
        m_ext = xp.concatenate([m_level, xp.zeros(1)])
        fill_ext = xp.concatenate([fill, xp.zeros(1)])
        received = m_ext[level] * (a_csp / area[level]) / xp.maximum(fill_ext[level], 1.0)
        return received, m_out

    def deposit(self, x, radius, dt: float, liquid, spray, pid=None) -> SprayStepLedger:
        """One spray step of length dt [s]: add each particle's mass to ``liquid`` and
        ``spray[:, 0]``, +1 to ``spray[:, 1]`` where it received mass, update ``spray[:, 2]``
        (wetted fraction); returns the step's mass balance (deposited: over all ranks).
        ``pid`` (N,): the particles' ids (unused here; the ray caster's tie-break)."""
        xp = self.be.xp
        n = check_spray_arrays(x, radius, liquid, spray)
        sprayed = sum(nz.mass_flow for nz in self.nozzles) * float(dt)
        received = xp.zeros(n)
        passed = 0.0
        if n or self.ranks.collective:
            a_csp = math.pi * radius * radius
            for k in range(len(self.nozzles)):
                r_k, out_k = self.received_from(k, x, a_csp, dt)
                received += r_k
                passed += out_k
        else:
            passed = sprayed
        hit = (received > 0.0).astype(np.int8)
        hits = book_deposit(self.be, received, hit, radius, liquid, spray,
                            self.liquid_density, self.film_thickness)
        deposited = float(self.ranks.sum(received.sum().reshape(1))[0])
        return SprayStepLedger(sprayed, deposited, float(passed), hits)
