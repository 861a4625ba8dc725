"""Void fraction and the particle -> gas source, with one kernel (DESIGN.md §3 coupling).

Each particle's volume V_p is split into S weighted pieces, each assigned to one CFD
cell; the gas fraction of a cell is 1 - (sum of the pieces in it) / (open cell volume),
and the particle -> gas momentum source (001 eq (4)) is distributed with the *same*
weights, so the solid volume and the momentum are conserved to round-off.

Models (registry ``VOID_FRACTION_MODELS``; config keyword = name):

* ``centre``: the whole V_p to the cell of the particle centre (S = 1);
* ``divided``: the particle is split into 29 non-overlapping regions of equal volume,
  each represented by one sample point (001 eq (3), the CFDEM "divided" approach of
  Hoomans et al.): a central sphere and two shells of 14 regions each, the sample
  points at the volume centroid radius of each shell along the 6 axis and 8 diagonal
  directions (weights V_p/29).  The regions that fall into one cell are merged into one
  piece (weight n V_p/29): a particle whose sample points span less than a cell along
  each axis (every case of the 003 cell-size rule, d_p <= h / 1.74) touches at most 8
  cells, so S = 8 pieces carry what 29 did, and the interpolation and the scatters read
  a quarter of the pieces (S = :func:`divided_pieces` of the largest particle, at most
  29; the sums are those of the 29 points, grouped per cell: equal to round-off);
* ``smoothed``: trilinear (cloud-in-cell) weights to the 8 nearest cell centres, a
  smooth, conservative kernel of one cell width (S = 8).

Cells are the uniform grid (origin ``lo`` (3,), spacing ``h`` (3,), ``dims`` (3,)),
numbered in C order (z fastest), so a per-cell array reshaped to ``(nx, ny, nz)`` is the
gas solver's interior view; points outside the grid are clamped into the boundary
cells, so no volume is lost.
"""
from __future__ import annotations

import math

import numpy as np

from ..backend import Backend, kernel, physics

VOID_FRACTION_MODELS = {"centre": 1, "divided": 2, "smoothed": 3}
SAMPLES = {1: 1, 2: 29, 3: 8}


class VoidFractionModelError(ValueError):
    pass


def void_fraction_model_id(name: str) -> int:
    if name not in VOID_FRACTION_MODELS:
        raise VoidFractionModelError(
            f"unknown void fraction model {name!r}; allowed: {', '.join(sorted(VOID_FRACTION_MODELS))}")
    return VOID_FRACTION_MODELS[name]


def divided_sample_offsets() -> np.ndarray:
    """(29, 3) sample-point offsets for a unit sphere, one per equal-volume region.

    Central sphere of volume 1/29 (radius (1/29)^(1/3)), then shells holding 14/29 of
    the volume each; a shell's points sit at the radius that halves its volume.
    """
    r0 = (1.0 / 29.0) ** (1.0 / 3.0)
    r1 = (15.0 / 29.0) ** (1.0 / 3.0)
    rm1 = ((r0 ** 3 + r1 ** 3) / 2.0) ** (1.0 / 3.0)
    rm2 = ((r1 ** 3 + 1.0) / 2.0) ** (1.0 / 3.0)
    dirs = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    s = 1.0 / math.sqrt(3.0)
    dirs += [(a * s, b * s, c * s) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]
    d = np.array(dirs, dtype=np.float64)
    return np.concatenate([np.zeros((1, 3)), rm1 * d, rm2 * d])


#: radius of the outer shell's sample points per unit radius, (1/2 + 15/58)^(1/3)
DIVIDED_RHO = float(np.linalg.norm(divided_sample_offsets()[-1]))


def divided_span(r_max: float, h) -> np.ndarray:
    """(3,) int64: cells along each axis that the ``divided`` sample points of a particle
    of radius at most ``r_max`` [m] can fall into on cells of spacing ``h`` (3,) [m].  The
    points lie within rho r of the centre (rho = (1/2 + 15/58)^(1/3) = 0.912, the outer
    shell's), so along axis a they span 2 rho r and meet at most floor(2 rho r / h_a) + 2
    cells (the factor 1 + 1e-9 covers the rounding of the floors)."""
    h = np.asarray(h, dtype=np.float64)
    return (np.floor(2.0 * DIVIDED_RHO * r_max / h * (1.0 + 1e-9)) + 2).astype(np.int64)


def divided_pieces(r_max: float, h) -> int:
    """Pieces S per particle of the merged ``divided`` model: one per cell of the block
    of :func:`divided_span` cells (8 while 2 rho r < h), or the 29 points unmerged when
    that block has more than 29 cells."""
    return int(min(29, int(np.prod(divided_span(r_max, h)))))


@physics
def cell_of(px, py, pz, lo, h, dims):
    """Flat index of the cell holding point p (clamped into the grid)."""
    ix = min(max(int(math.floor((px - lo[0]) / h[0])), 0), dims[0] - 1)
    iy = min(max(int(math.floor((py - lo[1]) / h[1])), 0), dims[1] - 1)
    iz = min(max(int(math.floor((pz - lo[2]) / h[2])), 0), dims[2] - 1)
    return (ix * dims[1] + iy) * dims[2] + iz


@kernel
def particle_cell_weights_body(i, x, radius, lo, h, dims, model, offsets, span, cell, weight):
    """Cell index and volume weight [m^3] of each of particle i's S pieces.

    x (N, 3), radius (N,) [m]; offsets (29, 3) unit-sphere sample points; span (3,) int64
    (``divided``: :func:`divided_span`; its product is S, or S = 29 points unmerged);
    outputs cell (N, S) int64, weight (N, S) [m^3] (sum over S = V_p).
    """
    r = radius[i]
    vp = 4.0 / 3.0 * math.pi * r * r * r
    px = x[i, 0]
    py = x[i, 1]
    pz = x[i, 2]
    if model == 1:
        cell[i, 0] = cell_of(px, py, pz, lo, h, dims)
        weight[i, 0] = vp
    elif model == 2:
        # the points in cell units: (p + r o_s - lo) / h = f + (r / h) o_s, one division
        # per axis and particle (the cell of a point exactly on a face may differ from
        # cell_of's by the rounding of the two forms: the same volume, one cell over)
        fx = (px - lo[0]) / h[0]
        fy = (py - lo[1]) / h[1]
        fz = (pz - lo[2]) / h[2]
        sx = r / h[0]
        sy = r / h[1]
        sz = r / h[2]
        w29 = vp / 29.0
        if cell.shape[1] < span[0] * span[1] * span[2]:  # more cells than points: unmerged
            for s in range(29):
                ix = min(max(int(math.floor(fx + sx * offsets[s, 0])), 0), dims[0] - 1)
                iy = min(max(int(math.floor(fy + sy * offsets[s, 1])), 0), dims[1] - 1)
                iz = min(max(int(math.floor(fz + sz * offsets[s, 2])), 0), dims[2] - 1)
                cell[i, s] = (ix * dims[1] + iy) * dims[2] + iz
                weight[i, s] = w29
        else:
            # the 29 equal-volume regions merged per cell: piece q is cell (b + d) of the
            # span[0] x span[1] x span[2] block from the cell b of the lowest points
            # (offsets 16, 18, 20 = -rho along x, y, z; the same floating-point operations
            # as their points, so that every point's d >= 0)
            bx = min(max(int(math.floor(fx + sx * offsets[16, 0])), 0), dims[0] - 1)
            by = min(max(int(math.floor(fy + sy * offsets[18, 1])), 0), dims[1] - 1)
            bz = min(max(int(math.floor(fz + sz * offsets[20, 2])), 0), dims[2] - 1)
            q = 0
            for a in range(span[0]):
                kx = min(bx + a, dims[0] - 1)
                for b in range(span[1]):
                    ky = min(by + b, dims[1] - 1)
                    for c in range(span[2]):
                        cell[i, q] = (kx * dims[1] + ky) * dims[2] + min(bz + c, dims[2] - 1)
                        weight[i, q] = 0.0
                        q += 1
            if span[0] == 2 and span[1] == 2 and span[2] == 2:
                # d in {0, 1} per axis: floor(v) - b = 1 exactly when v >= b + 1 (an
                # integer, compared exactly) and b + 1 is inside the grid (clamping)
                ux = bx + 1.0 if bx + 1 < dims[0] else math.inf
                uy = by + 1.0 if by + 1 < dims[1] else math.inf
                uz = bz + 1.0 if bz + 1 < dims[2] else math.inf
                for s in range(29):
                    q = 0
                    if fx + sx * offsets[s, 0] >= ux:
                        q += 4
                    if fy + sy * offsets[s, 1] >= uy:
                        q += 2
                    if fz + sz * offsets[s, 2] >= uz:
                        q += 1
                    weight[i, q] += w29
            else:
                for s in range(29):
                    a = min(max(int(math.floor(fx + sx * offsets[s, 0])), 0), dims[0] - 1) - bx
                    b = min(max(int(math.floor(fy + sy * offsets[s, 1])), 0), dims[1] - 1) - by
                    c = min(max(int(math.floor(fz + sz * offsets[s, 2])), 0), dims[2] - 1) - bz
                    weight[i, (a * span[1] + b) * span[2] + c] += w29
    else:
        # trilinear weights to the 8 surrounding cell centres (clamped at the borders)
        fx = (px - lo[0]) / h[0] - 0.5
        fy = (py - lo[1]) / h[1] - 0.5
        fz = (pz - lo[2]) / h[2] - 0.5
        ix = int(math.floor(fx))
        iy = int(math.floor(fy))
        iz = int(math.floor(fz))
        tx = fx - ix
        ty = fy - iy
        tz = fz - iz
        s = 0
        for c in range(2):
            wz = tz if c == 1 else 1.0 - tz
            kz = min(max(iz + c, 0), dims[2] - 1)
            for b in range(2):
                wy = ty if b == 1 else 1.0 - ty
                ky = min(max(iy + b, 0), dims[1] - 1)
                for a in range(2):
                    wx = tx if a == 1 else 1.0 - tx
                    kx = min(max(ix + a, 0), dims[0] - 1)
                    cell[i, s] = (kx * dims[1] + ky) * dims[2] + kz
                    weight[i, s] = vp * wx * wy * wz
                    s += 1


@kernel
def scatter_column_body(g, cell, share, values, out_t, per):
    """out_t[col, c] += values[i, col] share[i, s] for every piece (i, s) in cell c and
    the columns col = g per .. g per + per - 1, added in particle order (i, then s): the
    sums of ``np.bincount`` over the raveled pieces, bit for bit.  cell, share (N, S);
    values (N, k); out_t (k, ncell), zeroed by the caller (a row per column, so that two
    threads never write one cache line).  One index per group of columns: the groups run
    in parallel, and the columns of a group are independent chains of additions that
    overlap in one pass over the pieces (a single chain waits on each add: 2 ns a piece)."""
    c1 = min(g * per + per, values.shape[1])
    for i in range(cell.shape[0]):
        for s in range(cell.shape[1]):
            c = cell[i, s]
            a = share[i, s]
            for col in range(g * per, c1):
                out_t[col, c] += values[i, col] * a


@kernel
def scatter_volume_body(t, cell, weight, out):
    """out[c] += weight[i, s] for every piece in cell c, in particle order (one index:
    the bincount of :meth:`VoidFraction.solid_volume`, bit for bit, in one pass)."""
    for i in range(cell.shape[0]):
        for s in range(cell.shape[1]):
            out[cell[i, s]] += weight[i, s]


class VoidFraction:
    """Per-particle piece weights on a grid, gas fraction and source distribution."""

    def __init__(self, backend: Backend, model: str, lo, h, dims, eps_min: float = 0.2):
        if not 0.0 < eps_min < 1.0:
            raise VoidFractionModelError(f"eps_min must be in (0, 1), got {eps_min}")
        xp = backend.xp
        self.be = backend
        self.model_id = void_fraction_model_id(model)
        self.S = SAMPLES[self.model_id]
        self.lo = xp.asarray(np.asarray(lo, dtype=np.float64))
        self.h = xp.asarray(np.asarray(h, dtype=np.float64))
        self._h_host = np.asarray(h, dtype=np.float64)
        self._span_h = None
        self._span = xp.asarray(np.ones(3, dtype=np.int64))
        self.dims_h = np.asarray(dims, dtype=np.int64)
        self.dims = xp.asarray(self.dims_h)
        self.ncell = int(self.dims_h.prod())
        self.cell_volume = float(np.prod(np.asarray(h, dtype=np.float64)))
        self.offsets = xp.asarray(divided_sample_offsets())
        self.eps_min = eps_min
        self.cell = xp.zeros((0, self.S), dtype=np.int64)
        self.weight = xp.zeros((0, self.S))
        self._share = None  # weight rows normalised to 1, cached until the next update()

    def update(self, x, radius) -> None:
        """Recompute the pieces for particle positions x (N,3) and radii (N,)."""
        xp, n = self.be.xp, int(radius.shape[0])
        if self.model_id == 2 and n:  # the merged pieces of the largest particle (one reduction)
            r_max = float(self.be.to_host(xp.max(radius)))
            span = divided_span(r_max, self._h_host)
            self.S = divided_pieces(r_max, self._h_host)
            if self._span_h is None or not np.array_equal(span, self._span_h):
                self._span_h, self._span = span, xp.asarray(span)
        if self.cell.shape != (n, self.S):
            self.cell = xp.zeros((n, self.S), dtype=np.int64)
            self.weight = xp.zeros((n, self.S))
        particle_cell_weights_body(self.be, n, x=x, radius=radius, lo=self.lo, h=self.h,
            dims=self.dims, model=self.model_id, offsets=self.offsets, span=self._span, cell=self.cell,
            weight=self.weight)
        self._share = None

    def solid_volume(self):
        """(ncell,) particle volume per cell [m^3] (C order, z fastest)."""
        xp = self.be.xp
        if self.be.name == "cpu":
            out = np.zeros(self.ncell)
            scatter_volume_body(self.be, 1, cell=self.cell, weight=self.weight, out=out)
            return out
        return xp.bincount(self.cell.ravel(), weights=self.weight.ravel(), minlength=self.ncell)

    def shares(self):
        """(N, S) the pieces' weights over their particle's sum (rows sum to 1)."""
        if self._share is None or self._share.shape != self.weight.shape:
            xp = self.be.xp
            self._share = self.weight / xp.sum(self.weight, axis=1, keepdims=True)
        return self._share

    def gas_fraction(self, open_fraction=None):
        """(ncell,) eps_g = 1 - V_solid / (open_fraction V_cell), clipped to [eps_min, 1]."""
        xp = self.be.xp
        open_v = self.cell_volume * (1.0 if open_fraction is None else open_fraction)
        eps = 1.0 - self.solid_volume() / open_v
        return xp.clip(eps, self.eps_min, 1.0)

    def distribute(self, values):
        """Spread per-particle vectors values (N, k) to cells with the same weights:
        returns (ncell, k), whose sum over cells equals the sum over particles."""
        xp = self.be.xp
        share = self.shares()
        k = values.shape[1]
        if self.be.name == "cpu":
            # one pass over the pieces per thread, the columns split over the threads
            # (was: k bincounts over k (N, S) temporaries, 4x the traffic, one thread)
            out_t = np.zeros((k, self.ncell))
            # one group of columns per thread, one group per chunk
            per = -(-k // max(1, self.be.threads))
            scatter_column_body(self.be, -(-k // per), serial=self.be.threads == 1, chunk=1,
                                cell=self.cell, share=share,
                                values=np.ascontiguousarray(values, dtype=np.float64),
                                out_t=out_t, per=per)
            return np.ascontiguousarray(out_t.T)
        # one bincount over (cell, column) bins: each bin adds its pieces in the same
        # (particle) order as a bincount per column
        idx = (self.cell[:, :, None] * k + xp.arange(k)[None, None, :]).ravel()
        w = (share[:, :, None] * values[:, None, :]).ravel()
        return xp.bincount(idx, weights=w, minlength=self.ncell * k).reshape(self.ncell, k)
