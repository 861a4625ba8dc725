"""Index helpers, cell flags and face interpolation shared by the CFD kernels.

All functions are ``@physics`` (numba.njit), callable from ``@kernel`` bodies on CPU
and CUDA.  Indices are *padded* (see :mod:`granulab.cfd.grid`): interior cells are
``1 .. n`` along each axis, ghosts are ``0`` and ``n+1``.
"""
from __future__ import annotations

from numba import int64

from granulab.backend import physics

from .errors import CFDInputError

#: cell flags (int8 arrays): interior gas, interior solid, and ghost boundary types
FLUID = 0
SOLID = 1
WALL = 2
INLET = 3
OUTLET = 4

#: advection schemes for momentum and scalars (config keyword -> code used in kernels)
ADVECTION_SCHEMES = {"central": 0, "upwind": 1, "tvd": 2}


def scheme_code(name: str, key: str) -> int:
    """Kernel code of advection scheme ``name``; unknown names list the valid ones."""
    if name not in ADVECTION_SCHEMES:
        raise CFDInputError(key, name, ", ".join(ADVECTION_SCHEMES))
    return ADVECTION_SCHEMES[name]


@physics
def _quotient(a, b):
    """a // b for 0 <= a < 2**40, b >= 1, through one float division (exact: the
    fraction of (a + 1/2)/b is >= 1/(2b) from an integer, far above the rounding
    error), twice as fast as 64-bit integer division on CPUs and GPUs."""
    return int64((a + 0.5) / b)


@physics
def cell_flat(i, j, k, ny, nz):
    """Flat index of padded cell (i, j, k) for an interior shape (., ny, nz)."""
    return (i * (ny + 2) + j) * (nz + 2) + k


@physics
def decode_cell(t, ny, nz):
    """Padded (i, j, k) of the ``t``-th interior cell (C order over the interior)."""
    tt = int64(t)  # prange indices may be unsigned; mixed-sign arithmetic would be float
    nyz = ny * nz
    i = _quotient(tt, nyz)
    r = tt - i * nyz
    j = _quotient(r, nz)
    k = r - j * nz
    return i + 1, j + 1, k + 1


@physics
def decode_run(t, ny, nz, run):
    """Padded (i, j) and the z range ``k0 .. k1 - 1`` of the ``t``-th run of ``run``
    cells along z (the interior lines (i, j) in C order, each cut into
    ceil(nz / run) runs; the last one may be shorter).  ``run = nz``: one index per
    line (the CPU kernels: contiguous loads, the index decoded once per line);
    ``run = 1``: one index per cell, in :func:`decode_cell`'s order (the GPU)."""
    tt = int64(t)
    per_line = (nz + run - 1) // run
    line = _quotient(tt, per_line)
    seg = tt - line * per_line
    i = _quotient(line, ny)
    j = line - i * ny
    k0 = seg * run + 1
    return i + 1, j + 1, k0, min(k0 + run, nz + 1)


@physics
def neighbour_offsets(i, n, stride, periodic):
    """(+ offset, - offset) of the flat index to the neighbours of index ``i`` (1 .. n)
    along an axis of flat ``stride``: +-stride, wrapped on a periodic axis (0 where a
    periodic axis has one cell: the cell is its own neighbour, as in :func:`shift`)."""
    up = stride
    down = -stride
    if periodic != 0:
        if i == n:
            up = -(n - 1) * stride
        if i == 1:
            down = (n - 1) * stride
    return up, down


@physics
def decode_face(t, nx, ny, nz):
    """Component c and padded (i, j, k) of the ``t``-th face.

    Faces of component c run over ``0 .. n_c`` along c and over the interior ``1 .. n``
    across; entry (c, i, j, k) is the +c face of padded cell (i, j, k).
    """
    tt = int64(t)  # prange indices may be unsigned; mixed-sign arithmetic would be float
    n0 = (nx + 1) * ny * nz
    n1 = nx * (ny + 1) * nz
    if tt < n0:
        c = 0
        sy = ny
        sz = nz
        b0 = 0
        b1 = 1
        b2 = 1
        l = tt
    elif tt < n0 + n1:
        c = 1
        sy = ny + 1
        sz = nz
        b0 = 1
        b1 = 0
        b2 = 1
        l = tt - n0
    else:
        c = 2
        sy = ny
        sz = nz + 1
        b0 = 1
        b1 = 1
        b2 = 0
        l = tt - n0 - n1
    a = _quotient(l, sy * sz)
    r = l - a * (sy * sz)
    b = _quotient(r, sz)
    e = r - b * sz
    return c, a + b0, b + b1, e + b2


@physics
def wrap(i, n, periodic):
    """Wrap index ``i`` into 1 .. n along a periodic axis; unchanged otherwise."""
    if periodic != 0:
        while i < 1:
            i += n
        while i > n:
            i -= n
    return i


@physics
def shift(i, j, k, d, s, nx, ny, nz, px, py, pz):
    """(i, j, k) moved by ``s`` cells along axis ``d``, wrapped on periodic axes."""
    if d == 0:
        return wrap(i + s, nx, px), j, k
    if d == 1:
        return i, wrap(j + s, ny, py), k
    return i, j, wrap(k + s, nz, pz)


@physics
def clamp(i, n, periodic):
    """Wrap on periodic axes, else clamp into the interior 1 .. n (mirror of ghosts)."""
    if periodic != 0:
        return wrap(i, n, periodic)
    if i < 1:
        return 1
    if i > n:
        return n
    return i


@physics
def component(i, j, k, d):
    """The index of (i, j, k) along axis ``d``."""
    if d == 0:
        return i
    if d == 1:
        return j
    return k


@physics
def axis_size(d, nx, ny, nz):
    if d == 0:
        return nx
    if d == 1:
        return ny
    return nz


@physics
def axis_flag(d, px, py, pz):
    if d == 0:
        return px
    if d == 1:
        return py
    return pz


@physics
def van_leer(r):
    """van Leer limiter ψ(r) = (r + |r|) / (1 + |r|) (van Leer 1974), 0 <= ψ < 2."""
    a = abs(r)
    return (r + a) / (1.0 + a)


@physics
def face_value(q_far, q_up, q_down, scheme):
    """Value at a face from the upwind-upwind, upwind and downwind values.

    scheme 0: central (q_up + q_down)/2; 1: first-order upwind; 2: TVD (van Leer),
    q_f = q_up + ψ(r)(q_down - q_up)/2 with r = (q_up - q_far)/(q_down - q_up).
    Pass ``q_far = q_up`` where no far value exists (TVD falls back to upwind).
    """
    if scheme == 0:
        return 0.5 * (q_up + q_down)
    if scheme == 1:
        return q_up
    dq = q_down - q_up
    if dq == 0.0:
        return q_up
    return q_up + 0.5 * van_leer((q_up - q_far) / dq) * dq


@physics
def face_context(t, dims):
    """Everything a face kernel needs about face t: grid sizes, periodic flags, the
    padded cell count N, the face (c, i, j, k), the axis length n_c, periodic flag of
    axis c, the face's component index ic along c, its cell P and flat face index f.

    ``dims`` = (nx, ny, nz, px, py, pz).  A periodic axis's face ic == 0 duplicates
    the last one and is skipped by the kernels.
    """
    nx = dims[0]
    ny = dims[1]
    nz = dims[2]
    px = dims[3]
    py = dims[4]
    pz = dims[5]
    N = (nx + 2) * (ny + 2) * (nz + 2)
    c, i, j, k = decode_face(t, nx, ny, nz)
    n_c = axis_size(c, nx, ny, nz)
    per_c = axis_flag(c, px, py, pz)
    ic = component(i, j, k, c)
    P = cell_flat(i, j, k, ny, nz)
    return nx, ny, nz, px, py, pz, N, c, i, j, k, n_c, per_c, ic, P, c * N + P
