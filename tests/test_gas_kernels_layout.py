"""The pressure solve's and the coupling's faster kernels against their definitions
(issue 16, Build item 2; benchmarks/bench_gas_bandwidth.py measures them).

* the stencil kernels over runs of cells along z (whole lines on the CPU, one cell per
  GPU thread, or any run length between) give the same bits for every run length, and
  the operator equals Σ_faces G_f (x_P - x_nb) evaluated independently with NumPy
  (periodic, Dirichlet, Neumann and cut faces) to round-off;
* the CG scalars on the device: a solve whose host reads the residual late (the GPU
  policy: from one iteration before the last solve's count) gives bit for bit the
  iterate, iterations and residual of one that reads it every iteration -- also when it
  stops at max_iterations and on a singular (periodic) system;
* the void fraction's scatter kernels give ``np.bincount``'s sums bit for bit and
  conserve the distributed totals.
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from granulab.backend import Backend, get_backend
from granulab.cfd import PressureSettings, PressureSolver, StaggeredGrid
from granulab.cfd import pressure as P
from granulab.coupling.voidfraction import VoidFraction
from test_cfd_pressure import conductances

BE = Backend("cpu", np, 1)


def _system(shape, periodic, seed=1, singular=False):
    grid = StaggeredGrid(shape, 0.1, periodic=periodic)
    rng = np.random.default_rng(seed)
    K = rng.uniform(0.4, 1.0, shape)
    solid = rng.uniform(size=shape) < 0.1  # cut cells (G = 0 on their faces)
    G = conductances(grid, K, dirichlet_top=not singular, solid=solid)
    act = np.zeros(grid.n_padded)
    grid.interior(act)[...] = ~solid
    b = np.zeros(grid.n_padded)
    grid.interior(b)[...] = rng.normal(size=shape) * ~solid
    return grid, G, act, b


def _numpy_operator(grid, G, x):
    """(A x) interior: Σ_d G_+(x_P - x_E) + G_-(x_P - x_W) with NumPy rolls (ghost
    neighbours, value 0, on non-periodic axes; wrapped neighbours on periodic ones)."""
    N = grid.n_padded
    xp3 = x.reshape(grid.padded_shape)
    out = np.zeros(grid.shape)
    inner = (slice(1, -1),) * 3
    for d in range(3):
        g3 = G[d * N:(d + 1) * N].reshape(grid.padded_shape)
        if grid.periodic[d]:
            xi = xp3[inner]
            gi = g3[inner]
            out += gi * (xi - np.roll(xi, -1, d)) + np.roll(gi, 1, d) * (xi - np.roll(xi, 1, d))
        else:
            e = [slice(1, -1)] * 3
            w = [slice(1, -1)] * 3
            e[d] = slice(2, None)
            w[d] = slice(0, -2)
            out += g3[inner] * (xp3[inner] - xp3[tuple(e)]) \
                + g3[tuple(w)] * (xp3[inner] - xp3[tuple(w)])
    return out


@pytest.mark.parametrize("shape,periodic", [((5, 4, 7), (False, False, False)),
                                            ((4, 3, 6), (True, False, True)),
                                            ((2, 1, 8), (False, True, True))])
def test_stencil_runs_give_the_same_bits_for_every_run_length(shape, periodic):
    grid, G, act, b = _system(shape, periodic)
    nx, ny, nz = shape
    px, py, pz = (int(p) for p in periodic)
    rng = np.random.default_rng(2)
    x0 = np.zeros(grid.n_padded)
    grid.interior(x0)[...] = rng.normal(size=shape)
    ref_r = ref_x = None
    for run in (nz, 1, 3):
        count = nx * ny * (-(-nz // run))
        r = np.zeros(grid.n_padded)
        P.mg_residual(BE, count, x=x0, b=b, G=G, r=r, nx=nx, ny=ny, nz=nz, px=px, py=py, pz=pz,
                      mode=0, run=run)
        x = x0.copy()
        for color in (0, 1, 1, 0):
            P.mg_smooth(BE, count, x=x, b=b, G=G, nx=nx, ny=ny, nz=nz, px=px, py=py, pz=pz,
                        color=color, run=run)
        if ref_r is None:
            ref_r, ref_x = r, x
            # the residual is b - Σ G (x_P - x_nb), independently evaluated
            want = grid.interior(b) - _numpy_operator(grid, G, x0)
            np.testing.assert_allclose(grid.interior(r), want, rtol=0, atol=1e-12 * np.abs(want).max())
            # a red-black sweep lowers the residual of this diagonally dominant system
            r2 = grid.interior(b) - _numpy_operator(grid, G, x)
            assert np.linalg.norm(r2) < 0.9 * np.linalg.norm(want)
        else:
            assert r.tobytes() == ref_r.tobytes(), run
            assert x.tobytes() == ref_x.tobytes(), run


def _run_solve(grid, G, act, b, first_check, singular, **settings):
    ps = PressureSolver(grid, act, BE, PressureSettings(**settings), G, singular=singular)
    ps.update_coefficients()
    ps.first_check = first_check
    x = np.zeros(grid.n_padded)
    it, res = ps.solve(b.copy(), x)
    return it, res, x


@pytest.mark.parametrize("singular", [False, True])
def test_late_host_checks_give_the_solve_of_checking_every_iteration(singular):
    periodic = (True, True, True) if singular else (False, False, False)
    grid, G, act, b = _system((8, 6, 10), periodic, singular=singular)
    if singular:
        act[...] = 0.0
        grid.interior(act)[...] = 1.0
        G = conductances(grid, np.random.default_rng(4).uniform(0.4, 1.0, grid.shape),
                         dirichlet_top=False)
    for settings in (dict(tolerance=1e-9), dict(tolerance=1e-12, max_iterations=3),
                     dict(tolerance=1e-9, preconditioner="none")):
        ref = _run_solve(grid, G, act, b, 1, singular, **settings)
        assert ref[0] >= 3 and ref[1] > 0.0
        if settings.get("max_iterations") == 3:
            assert ref[0] == 3 and ref[1] > 1e-12   # stopped by the limit, not converged
        else:
            assert ref[1] <= 1e-9
        for first in (2, ref[0], ref[0] + 5, 10_000):
            it, res, x = _run_solve(grid, G, act, b, first, singular, **settings)
            assert (it, res) == ref[:2], (settings, first)
            assert x.tobytes() == ref[2].tobytes(), (settings, first)


def test_void_fraction_scatter_kernels_are_bincount_bit_for_bit():
    try:
        _scatter_checks()
    finally:  # get_backend set the thread count: back to the process default
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def _scatter_checks():
    rng = np.random.default_rng(3)
    for threads in (1, 2):
        be = get_backend("cpu", threads)
        for model in ("centre", "divided", "smoothed"):
            vf = VoidFraction(be, model, (0.0, 0.0, 0.0), (0.01, 0.01, 0.01), (7, 5, 9))
            n = 3000
            vf.update(rng.uniform(-0.005, 0.095, (n, 3)), rng.uniform(0.5e-3, 3e-3, n))
            vals = rng.normal(size=(n, 5))
            share = vf.weight / np.sum(vf.weight, axis=1, keepdims=True)
            want = np.stack([np.bincount(vf.cell.ravel(), weights=(vals[:, k:k + 1] * share).ravel(),
                                         minlength=vf.ncell) for k in range(5)], axis=1)
            got = vf.distribute(vals)
            assert got.shape == want.shape and got.tobytes() == want.tobytes(), (model, threads)
            np.testing.assert_allclose(got.sum(axis=0), vals.sum(axis=0), rtol=0, atol=1e-10)
            vol = np.bincount(vf.cell.ravel(), weights=vf.weight.ravel(), minlength=vf.ncell)
            assert vf.solid_volume().tobytes() == vol.tobytes(), (model, threads)
            # conservation: the solid volume is the particles' volume (001 eq (3))
            np.testing.assert_allclose(vol.sum(), vf.weight.sum(), rtol=1e-13)
