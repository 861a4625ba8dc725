"""Pressure (projection) equation: conjugate gradients preconditioned by geometric
multigrid (DESIGN.md §3, CFD).

The discrete operator is ``(A x)_P = Σ_faces G_f (x_P - x_nb)`` with face conductances
``G_f = K_f A_f / h`` [m] (``K_f`` the variable coefficient, e.g. ε_g at the face); a
Neumann face has ``G_f = 0``, a Dirichlet (outlet) face has the half-cell conductance
``2 K_f A_f / h`` and a ghost value 0.  ``A`` is symmetric positive (semi-)definite.

Multigrid: cell-centred, coarsening by 2 per axis (ceil, so odd sizes work; an axis of
1 cell stays 1; a periodic axis is only coarsened while it stays even), coarse
conductances by summing the fine conductances of each coarse face and dividing by the
coarsening factor along the face normal (rediscretisation with the averaged
coefficient), piecewise-constant prolongation and its transpose (sum) as restriction,
red-black Gauss-Seidel smoothing, symmetric V-cycle (so that it is a valid CG
preconditioner).

Layout (issue 16, benchmarks/README.md "The gas side against the memory floor"): the
stencil kernels take one index per run of cells along z -- a whole z line on the CPU,
one cell on the GPU (``PressureSolver._runs``) -- with the same arithmetic either way;
the CG scalars live on the device (``hist``, :func:`cg_scalars`), the host reads the
residual only where it decides (``first_check``).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from granulab.backend import Backend, kernel, physics
from granulab.backend.launcher import SERIAL_BELOW

from .errors import CFDInputError
from .grid import StaggeredGrid
from .stencil import cell_flat, decode_cell, decode_run, neighbour_offsets

log = logging.getLogger(__name__)

PRECONDITIONERS = ("multigrid", "none")


@dataclass
class PressureSettings:
    """Pressure-solver settings.

    tolerance : relative residual ||b - A x||₂ / ||b||₂ to reach (1e-14 .. 1e-2)
    max_iterations : CG iterations before PressureSolveError (1 .. 10000)
    sweeps : red-black Gauss-Seidel sweeps before and after each coarse correction
    coarsest_sweeps : sweeps (each way) on the coarsest grid
    max_levels : multigrid levels including the finest
    preconditioner : 'multigrid' | 'none'
    """

    # The tolerance is relative to ||b||, the divergence the predictor left (b = -net/Δt,
    # cfd/momentum.py continuity_balance), so the continuity error a solve leaves is a
    # fixed fraction of what the step produced; the scheme is incremental (the predictor
    # holds the previous pressure, the unknown is the increment φ), so that error is not
    # carried on: the next step's predictor divergence contains it and its projection
    # removes it.  Measured (benchmarks/README.md, "Pressure-solve tolerance"): on the
    # borner_top_spray run 5.9 / 7.0 / 8.0 / 9.0 / 10.1 MG-PCG iterations at 1e-6 ... 1e-10,
    # continuity error per step 3.7e-8 / 1.9e-9 / 2.4e-10 / 3.1e-11 / 2.1e-12 of the flux
    # scale; the dense fixed beds of tests/test_bed_ends.py read the same drop to 1e-9
    # relative from 1e-5 to 1e-10, the terminal-velocity and Ergun tests of
    # tests/test_coupling.py pass at 1e-5 and 1e-6, and the transient validations (U_mf
    # sweep, bubbling bed; validation/README.md) at 1e-6 are within their tolerances and
    # as far from the 1e-8 runs as those are from each other's time schemes.  So the case
    # default is 1e-6 (config/gas_schema.py, since session 12; it was 1e-8); 1e-9 here for
    # direct use.  A warm start from the previous increment does not help: φ_{n-1} leaves a
    # residual 1.8 ||b|| (median), worse than zero.
    tolerance: float = 1e-9
    max_iterations: int = 300
    sweeps: int = 2
    coarsest_sweeps: int = 8
    max_levels: int = 16
    preconditioner: str = "multigrid"

    def validate(self) -> None:
        if not (1e-14 <= self.tolerance <= 1e-2):
            raise CFDInputError("pressure.tolerance", self.tolerance, "1e-14 .. 1e-2")
        if not (1 <= int(self.max_iterations) <= 10000):
            raise CFDInputError("pressure.max_iterations", self.max_iterations, "1 .. 10000")
        if not (1 <= int(self.sweeps) <= 10):
            raise CFDInputError("pressure.sweeps", self.sweeps, "1 .. 10")
        if not (1 <= int(self.coarsest_sweeps) <= 200):
            raise CFDInputError("pressure.coarsest_sweeps", self.coarsest_sweeps, "1 .. 200")
        if not (1 <= int(self.max_levels) <= 32):
            raise CFDInputError("pressure.max_levels", self.max_levels, "1 .. 32")
        if self.preconditioner not in PRECONDITIONERS:
            raise CFDInputError("pressure.preconditioner", self.preconditioner,
                                ", ".join(PRECONDITIONERS))


# --------------------------------------------------------------------------- kernels
@kernel
def mg_residual(t, x, b, G, r, nx, ny, nz, px, py, pz, mode, run):
    """mode 0: r = b - A x; mode 1: r = A x (interior cells; ghosts untouched), on the
    ``t``-th run of ``run`` cells along z (:func:`~.stencil.decode_run`)."""
    i, j, k0, k1 = decode_run(t, ny, nz, run)
    N = (nx + 2) * (ny + 2) * (nz + 2)
    sy = nz + 2
    sx = (ny + 2) * sy
    ex, wx = neighbour_offsets(i, nx, sx, px)
    ey, wy = neighbour_offsets(j, ny, sy, py)
    base = cell_flat(i, j, 0, ny, nz)
    for k in range(k0, k1):
        ez, wz = neighbour_offsets(k, nz, 1, pz)
        P = base + k
        xp = x[P]
        ax = 0.0
        # the same sums in the same order as the per-cell form (bit for bit)
        ax += G[P] * (xp - x[P + ex]) + G[P + wx] * (xp - x[P + wx])
        ax += G[N + P] * (xp - x[P + ey]) + G[N + P + wy] * (xp - x[P + wy])
        ax += G[2 * N + P] * (xp - x[P + ez]) + G[2 * N + P + wz] * (xp - x[P + wz])
        if mode == 0:
            r[P] = b[P] - ax
        else:
            r[P] = ax


@physics
def _gs_term(g, xn, offset, diag, acc):
    """One neighbour's share of a Gauss-Seidel update (skipped where the neighbour is the
    cell itself: a periodic axis of one cell)."""
    if offset != 0:
        return diag + g, acc + g * xn
    return diag, acc


@kernel
def mg_smooth(t, x, b, G, nx, ny, nz, px, py, pz, color, run):
    """One red-black Gauss-Seidel half-sweep on the cells with (i+j+k) % 2 == color of
    the ``t``-th run of ``run`` cells along z.  A colour's cells read only the other
    colour's, so the order within a sweep does not change the result."""
    i, j, k0, k1 = decode_run(t, ny, nz, run)
    N = (nx + 2) * (ny + 2) * (nz + 2)
    sy = nz + 2
    sx = (ny + 2) * sy
    ex, wx = neighbour_offsets(i, nx, sx, px)
    ey, wy = neighbour_offsets(j, ny, sy, py)
    base = cell_flat(i, j, 0, ny, nz)
    for k in range(k0 + (i + j + k0 + color) % 2, k1, 2):
        ez, wz = neighbour_offsets(k, nz, 1, pz)
        P = base + k
        diag = 0.0
        acc = b[P]
        diag, acc = _gs_term(G[P], x[P + ex], ex, diag, acc)
        diag, acc = _gs_term(G[P + wx], x[P + wx], wx, diag, acc)
        diag, acc = _gs_term(G[N + P], x[P + ey], ey, diag, acc)
        diag, acc = _gs_term(G[N + P + wy], x[P + wy], wy, diag, acc)
        diag, acc = _gs_term(G[2 * N + P], x[P + ez], ez, diag, acc)
        diag, acc = _gs_term(G[2 * N + P + wz], x[P + wz], wz, diag, acc)
        if diag > 0.0:
            x[P] = acc / diag
        else:
            x[P] = 0.0


@kernel
def mg_restrict(t, r_f, b_c, x_c, nfx, nfy, nfz, ncy, ncz, cx, cy, cz, run):
    """b_c = sum of the fine residuals of the children; x_c = 0, for the coarse cells of
    the ``t``-th run of ``run`` coarse cells along z (children summed in x, y, z order)."""
    I, J, k0, k1 = decode_run(t, ncy, ncz, run)
    cbase = cell_flat(I, J, 0, ncy, ncz)
    for K in range(k0, k1):
        s = 0.0
        for ox in range(cx):
            fi = cx * (I - 1) + 1 + ox
            if fi > nfx:
                continue
            for oy in range(cy):
                fj = cy * (J - 1) + 1 + oy
                if fj > nfy:
                    continue
                fbase = cell_flat(fi, fj, 0, nfy, nfz)
                for oz in range(cz):
                    fk = cz * (K - 1) + 1 + oz
                    if fk > nfz:
                        continue
                    s += r_f[fbase + fk]
        b_c[cbase + K] = s
        x_c[cbase + K] = 0.0


@kernel
def mg_prolong(t, x_f, x_c, active_f, nfy, nfz, ncy, ncz, cx, cy, cz, run):
    """x_f += x_c(parent) on the active fine cells of the ``t``-th run of ``run`` fine
    cells along z (piecewise-constant prolongation)."""
    i, j, k0, k1 = decode_run(t, nfy, nfz, run)
    base = cell_flat(i, j, 0, nfy, nfz)
    cbase = cell_flat((i - 1) // cx + 1, (j - 1) // cy + 1, 0, ncy, ncz)
    for k in range(k0, k1):
        P = base + k
        if active_f[P] != 0:
            x_f[P] += x_c[cbase + (k - 1) // cz + 1]


@physics
def _child(d, along, I, J, K, a, b, cx, cy, cz):
    """Fine cell with index ``along`` on axis ``d`` and transverse child offsets (a, b)
    inside coarse cell (I, J, K) (coarsening factors cx, cy, cz)."""
    if d == 0:
        return along, cy * (J - 1) + 1 + a, cz * (K - 1) + 1 + b
    if d == 1:
        return cx * (I - 1) + 1 + a, along, cz * (K - 1) + 1 + b
    return cx * (I - 1) + 1 + a, cy * (J - 1) + 1 + b, along


@kernel
def mg_coarsen(t, G_f, G_c, nfx, nfy, nfz, ncx, ncy, ncz, cx, cy, cz, px, py, pz):
    """Coarse conductances of coarse cell t's +faces (and of the domain's -faces): the
    sum of the fine conductances on the coarse face over the coarsening factor."""
    I, J, K = decode_cell(t, ncy, ncz)
    Nf = (nfx + 2) * (nfy + 2) * (nfz + 2)
    Nc = (ncx + 2) * (ncy + 2) * (ncz + 2)
    for d in range(3):
        if d == 0:
            c_d, ca, cb, last, first = cx, cy, cz, min(cx * I, nfx), I == 1 and px == 0
        elif d == 1:
            c_d, ca, cb, last, first = cy, cx, cz, min(cy * J, nfy), J == 1 and py == 0
        else:
            c_d, ca, cb, last, first = cz, cx, cy, min(cz * K, nfz), K == 1 and pz == 0
        s_plus = 0.0
        s_minus = 0.0
        for a in range(ca):
            for b in range(cb):
                fi, fj, fk = _child(d, last, I, J, K, a, b, cx, cy, cz)
                if fi > nfx or fj > nfy or fk > nfz:
                    continue
                s_plus += G_f[d * Nf + cell_flat(fi, fj, fk, nfy, nfz)]
                if first:
                    fi, fj, fk = _child(d, 0, I, J, K, a, b, cx, cy, cz)
                    s_minus += G_f[d * Nf + cell_flat(fi, fj, fk, nfy, nfz)]
        G_c[d * Nc + cell_flat(I, J, K, ncy, ncz)] = s_plus / c_d
        if first:
            gi, gj, gk = _child(d, 0, I, J, K, 0, 0, 1, 1, 1)
            G_c[d * Nc + cell_flat(gi, gj, gk, ncy, ncz)] = s_minus / c_d


@kernel
def cg_scalars(t, hist, it, stage, norm_b, tol):
    """The CG scalars of iteration ``it`` on the device (one index), from ``hist``
    (rows r·z, p·q, r·r by iteration; row 3: [0] the stop flag, [1] α, [2] β), so that
    the host need not read them.

    stage 0 (after p·q): α = (r·z)_{it-1} / (p·q)_it, or 0 once the solve has stopped --
    the flag set, iteration it-1 converged (||r|| <= tol ||b||, or not finite: flag
    it - 1) or a breakdown now (p·q <= 0 or not finite: flag -it) -- so that iterations
    the host launched before it looked (:meth:`PressureSolver.solve`) leave x and r as
    they are.  stage 1 (after r·z): β = (r·z)_it / (r·z)_{it-1}."""
    if stage == 0:
        alpha = 0.0
        if hist[3, 0] == 0.0:
            res = math.sqrt(hist[2, it - 1]) / norm_b if it > 1 else 1.0
            pq = hist[1, it]
            if it > 1 and (res <= tol or not math.isfinite(res)):
                hist[3, 0] = it - 1
            elif pq <= 0.0 or not math.isfinite(pq):
                hist[3, 0] = -it
            else:
                alpha = hist[0, it - 1] / pq
        hist[3, 1] = alpha
    else:
        hist[3, 2] = hist[0, it] / hist[0, it - 1]


@kernel
def cg_update(t, x, r, p, q, hist):
    """x += α p; r -= α q, α = hist[3, 1] (:func:`cg_scalars`; 0 once stopped)."""
    alpha = hist[3, 1]
    x[t] += alpha * p[t]
    r[t] -= alpha * q[t]


@kernel
def cg_direction(t, p, z, mask, hist):
    """p = z + β p, β = hist[3, 2] (:func:`cg_scalars`; the arithmetic of
    ``axpby_mask(y=p, a=1, x=z, b=β, mask, c=0)``)."""
    beta = hist[3, 2]
    p[t] = 1.0 * z[t] + beta * p[t] + 0.0 * mask[t]


@kernel
def axpby_mask(t, y, a, x, b, mask, c):
    """y = a x + b y + c mask (y must not be passed again as x: the CUDA simulator
    copies each argument back separately)."""
    y[t] = a * x[t] + b * y[t] + c * mask[t]


@kernel
def remove_mean(t, v, mask, total, n_active):
    """v -= (total[0] / n_active) mask: the mean over the active cells removed, the sum
    ``total[0]`` = v·mask read on the device (the arithmetic of
    ``axpby_mask(y=v, a=0, x=mask, b=1, mask, c=-mean)``)."""
    c = -(total[0] / n_active)
    v[t] = 0.0 * mask[t] + 1.0 * v[t] + c * mask[t]


# --------------------------------------------------------------------------- solver
def dot(xp, a, b) -> float:
    """a·b as a Python float.  On NumPy through einsum: a multithreaded BLAS ddot can
    stall for milliseconds when its threads compete with numba's (seen on 2-core CI).
    On the GPU this is a host round trip; the solve uses :func:`dot_into`."""
    if xp is np:
        return float(np.einsum("i,i->", a, b))
    return float(xp.dot(a, b))


def dot_into(xp, a, b, out, index) -> None:
    """out[index] = a·b without leaving the device (CuPy: a 0-d device result copied
    on the device; NumPy: the einsum of :func:`dot`, the same bits)."""
    if xp is np:
        out[index] = np.einsum("i,i->", a, b)
    else:
        out[index] = xp.dot(a, b)


@dataclass
class _Level:
    shape: tuple[int, int, int]
    periodic: tuple[int, int, int]
    factors: tuple[int, int, int]   # coarsening factors from the finer level to this one
    G: object
    x: object
    b: object
    r: object
    active: object                  # int8 device array

    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def n_padded(self) -> int:
        return (self.shape[0] + 2) * (self.shape[1] + 2) * (self.shape[2] + 2)


def check_periodic_shape(grid: StaggeredGrid) -> None:
    """Periodic axes need an even number of cells (red-black colouring) or one cell."""
    for a, (n, p) in enumerate(zip(grid.shape, grid.periodic)):
        if p and n > 1 and n % 2:
            raise CFDInputError(f"grid.shape.{'xyz'[a]}", n,
                                "an even number of cells (or 1) on a periodic axis")


def coarser_level(shape, periodic) -> tuple[tuple[int, int, int], tuple[int, int, int]] | None:
    """(coarsening factors, interior shape) of the multigrid level below one of interior
    ``shape`` with ``periodic`` axes (module docstring: 2 per axis, ceil; an axis of 1
    stays; a periodic axis only while it stays even), or None where ``shape`` is the
    coarsest (at most 8 cells, or no axis to coarsen)."""
    if shape[0] * shape[1] * shape[2] <= 8:
        return None
    f = tuple(1 if n == 1 else (2 if (not p or n % 4 == 0 or n == 2) else 1)
              for n, p in zip(shape, periodic))
    if f == (1, 1, 1):
        return None
    return f, tuple(-(-n // c) for n, c in zip(shape, f))


class PressureSolver:
    """PCG with a geometric-multigrid preconditioner on the padded cell layout.

    ``conductance`` is the level-0 face array G (3N, device) that the caller fills;
    call :meth:`update_coefficients` after each change, then :meth:`solve`.
    ``active`` (host, padded int8/bool) marks the unknowns.  ``singular`` says the
    system has no Dirichlet face: right-hand sides and preconditioned residuals are
    then projected onto zero mean over the active cells.
    """

    def __init__(self, grid: StaggeredGrid, active: np.ndarray, backend: Backend,
                 settings: PressureSettings, conductance, singular: bool):
        settings.validate()
        check_periodic_shape(grid)
        self.grid = grid
        self.backend = backend
        self.settings = settings
        self.singular = bool(singular)
        xp = backend.xp
        N = grid.n_padded
        act = np.asarray(active).astype(np.int8).reshape(-1)
        self.n_active = int(act.sum())
        self.mask = backend.asarray(act.astype(np.float64))
        self.r = xp.zeros(N)
        self.z = xp.zeros(N)
        self.p = xp.zeros(N)
        self.q = xp.zeros(N)
        # CG scalars by iteration on the device (rows r·z, p·q, r·r; [3, 0] the stop
        # flag) and the sum of the singular projection
        self.hist = xp.zeros((4, settings.max_iterations + 1))
        self._total = xp.zeros(1)
        #: the host reads the CG residual from this iteration on (1: every iteration);
        #: on a GPU target one before the last solve's count (solve())
        self.first_check = 1
        self._last_iterations = 0
        per = tuple(int(p) for p in grid.periodic)
        self.levels = [_Level(grid.shape, per, (1, 1, 1), conductance, self.z, self.r,
                              xp.zeros(N), backend.asarray(act))]
        act3 = act.reshape(grid.padded_shape)
        while len(self.levels) < settings.max_levels:
            shape = self.levels[-1].shape
            step = coarser_level(shape, per)
            if step is None:
                break
            f, cshape = step
            inner = act3[1:-1, 1:-1, 1:-1]
            pad = [(0, c * m - n) for n, c, m in zip(shape, f, cshape)]
            inner = np.pad(inner, pad)
            coarse = inner.reshape(cshape[0], f[0], cshape[1], f[1], cshape[2], f[2])
            coarse = coarse.max(axis=(1, 3, 5)).astype(np.int8)
            act3 = np.zeros(tuple(n + 2 for n in cshape), np.int8)
            act3[1:-1, 1:-1, 1:-1] = coarse
            Nc = act3.size
            self.levels.append(_Level(cshape, per, f, xp.zeros(3 * Nc), xp.zeros(Nc),
                                      xp.zeros(Nc), xp.zeros(Nc), backend.asarray(act3.ravel())))
        log.debug("pressure multigrid levels: %s", [lv.shape for lv in self.levels])

    @property
    def level_shapes(self) -> list[tuple[int, int, int]]:
        return [lv.shape for lv in self.levels]

    def nbytes(self) -> int:
        total = sum(a.nbytes for a in (self.mask, self.r, self.z, self.p, self.q, self.hist))
        total += self.levels[0].r.nbytes + self.levels[0].active.nbytes
        for lv in self.levels[1:]:
            total += sum(a.nbytes for a in (lv.G, lv.x, lv.b, lv.r, lv.active))
        return total

    # -- launch shapes ----------------------------------------------------------
    def _runs(self, shape) -> tuple[int, int, bool | None]:
        """(cells per kernel index along z, indices, serial) for a stencil kernel on a
        level of interior ``shape``: whole z lines on the CPU (serial below the
        launcher's SERIAL_BELOW cells, not lines), one cell per GPU thread."""
        nx, ny, nz = shape
        if self.backend.name != "cpu":
            return 1, nx * ny * nz, None
        serial = nx * ny * nz < SERIAL_BELOW or self.backend.threads == 1
        return nz, nx * ny, serial

    # -- coefficients ---------------------------------------------------------
    def update_coefficients(self) -> None:
        """Rebuild the coarse conductances from the level-0 conductance array."""
        if self.settings.preconditioner != "multigrid":
            return
        be = self.backend
        for fine, coarse in zip(self.levels[:-1], self.levels[1:]):
            nf, nc, f, p = fine.shape, coarse.shape, coarse.factors, coarse.periodic
            mg_coarsen(be, coarse.n_cells, G_f=fine.G, G_c=coarse.G, nfx=nf[0], nfy=nf[1], nfz=nf[2],
                ncx=nc[0], ncy=nc[1], ncz=nc[2], cx=f[0], cy=f[1], cz=f[2], px=p[0], py=p[1],
                pz=p[2])

    # -- operator pieces ----------------------------------------------------------
    def apply_operator(self, x, out) -> None:
        """out = A x on the finest level."""
        lv = self.levels[0]
        n, p = lv.shape, lv.periodic
        run, count, serial = self._runs(n)
        mg_residual(self.backend, count, serial=serial, x=x, b=x, G=lv.G, r=out, nx=n[0],
            ny=n[1], nz=n[2], px=p[0], py=p[1], pz=p[2], mode=1, run=run)

    def _smooth(self, lv: _Level, order) -> None:
        n, p = lv.shape, lv.periodic
        run, count, serial = self._runs(n)
        for color in order:
            mg_smooth(self.backend, count, serial=serial, x=lv.x, b=lv.b, G=lv.G, nx=n[0],
                ny=n[1], nz=n[2], px=p[0], py=p[1], pz=p[2], color=color, run=run)

    def _vcycle(self, level: int) -> None:
        lv = self.levels[level]
        s = self.settings
        if level == len(self.levels) - 1:
            for _ in range(s.coarsest_sweeps):
                self._smooth(lv, (0, 1))
            for _ in range(s.coarsest_sweeps):
                self._smooth(lv, (1, 0))
            return
        for _ in range(s.sweeps):
            self._smooth(lv, (0, 1))
        n, p = lv.shape, lv.periodic
        be = self.backend
        run, count, serial = self._runs(n)
        mg_residual(be, count, serial=serial, x=lv.x, b=lv.b, G=lv.G, r=lv.r, nx=n[0], ny=n[1],
            nz=n[2], px=p[0], py=p[1], pz=p[2], mode=0, run=run)
        co = self.levels[level + 1]
        nc, f = co.shape, co.factors
        crun, ccount, cserial = self._runs(nc)
        mg_restrict(be, ccount, serial=cserial, r_f=lv.r, b_c=co.b, x_c=co.x, nfx=n[0], nfy=n[1],
            nfz=n[2], ncy=nc[1], ncz=nc[2], cx=f[0], cy=f[1], cz=f[2], run=crun)
        self._vcycle(level + 1)
        mg_prolong(be, count, serial=serial, x_f=lv.x, x_c=co.x, active_f=lv.active, nfy=n[1],
            nfz=n[2], ncy=nc[1], ncz=nc[2], cx=f[0], cy=f[1], cz=f[2], run=run)
        for _ in range(s.sweeps):
            self._smooth(lv, (1, 0))

    def _precondition(self) -> None:
        """z = M⁻¹ r."""
        xp = self.backend.xp
        if self.settings.preconditioner == "none":
            xp.copyto(self.z, self.r)
            return
        self.z.fill(0.0)
        self._vcycle(0)

    def _dot(self, a, b) -> float:
        """a·b as a Python float (:func:`dot`; parallel/pressure.py: over the ranks)."""
        return dot(self.backend.xp, a, b)

    def _dot_into(self, a, b, out, index) -> None:
        """out[index] = a·b (:func:`dot_into`; parallel/pressure.py: over the ranks)."""
        dot_into(self.backend.xp, a, b, out, index)

    def _project(self, v) -> None:
        if self.singular and self.n_active:
            self._dot_into(v, self.mask, self._total, 0)
            remove_mean(self.backend, v.size, v=v, mask=self.mask, total=self._total,
                        n_active=self.n_active)

    # -- solve ------------------------------------------------------------------
    def solve(self, b, x) -> tuple[int, float]:
        """Solve A x = b (x is overwritten; initial guess 0). Returns (iterations,
        relative residual).  ``b`` must be zero outside active cells.

        The CG scalars stay on the device (``hist``; :func:`cg_scalars`); the host reads
        ||b|| once and the residuals from iteration :attr:`first_check` on, each
        iteration after that.  On a GPU target that is one iteration before the last
        solve's count: the host syncs about twice a solve instead of three times an
        iteration, and iterations it launched past convergence are no-ops, so the
        iterate, the count and the residual are those of checking every iteration."""
        xp = self.backend.xp
        be = self.backend
        s = self.settings
        x.fill(0.0)
        self._project(b)
        norm_b = math.sqrt(self._dot(b, b))
        if norm_b == 0.0:
            return 0, 0.0
        hist = self.hist
        hist.fill(0.0)
        xp.copyto(self.r, b)
        self._precondition()
        self._project(self.z)
        xp.copyto(self.p, self.z)
        self._dot_into(self.r, self.z, hist, (0, 0))
        n = x.size
        first = self.first_check
        if be.is_gpu_target and self._last_iterations > 1:
            first = max(first, self._last_iterations - 1)
        checked = 0
        res = 1.0
        for it in range(1, s.max_iterations + 1):
            self.apply_operator(self.p, self.q)
            self._dot_into(self.p, self.q, hist, (1, it))
            cg_scalars(be, 1, hist=hist, it=it, stage=0, norm_b=norm_b, tol=s.tolerance)
            cg_update(be, n, x=x, r=self.r, p=self.p, q=self.q, hist=hist)
            self._dot_into(self.r, self.r, hist, (2, it))
            if it >= first or it == s.max_iterations:
                stop, res = self._stopped(checked, it, norm_b, res)
                checked = it
                if stop:
                    return stop
            self._precondition()
            self._project(self.z)
            self._dot_into(self.r, self.z, hist, (0, it))
            cg_scalars(be, 1, hist=hist, it=it, stage=1, norm_b=norm_b, tol=s.tolerance)
            cg_direction(be, n, p=self.p, z=self.z, mask=self.mask, hist=hist)
        self._last_iterations = s.max_iterations
        return s.max_iterations, res

    def _stopped(self, checked: int, it: int, norm_b: float, res: float):
        """((iterations, residual) or None, residual of iteration ``it``): the first of
        iterations checked+1 .. it at which CG stopped (converged, not finite, or broke
        down with p·q <= 0: then the previous residual), read from the device once."""
        h = self.backend.to_host(self.hist[:3, checked + 1:it + 1])
        tol = self.settings.tolerance
        for col, j in enumerate(range(checked + 1, it + 1)):
            pq = float(h[1, col])
            if pq <= 0.0 or not math.isfinite(pq):
                self._last_iterations = j
                return (j, float("nan") if not math.isfinite(pq) else res), res
            res = math.sqrt(float(h[2, col])) / norm_b
            if res <= tol or not math.isfinite(res):
                self._last_iterations = j
                return (j, res), res
        return None, res
