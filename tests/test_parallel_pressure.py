"""The pressure solve with the gas cells split over MPI ranks (issue 17, first piece:
granulab.parallel.cells, granulab.parallel.pressure; docs/parallel.md "Gas cells over
ranks").

Two systems built by cfd/solver.py itself (a GasSolver's third step: its conductances G,
right-hand side b and active cells): a bed column (inlet below, outlet on top: a
Dirichlet face; a dense bed at ε 0.4-0.5 with Ergun drag, a bubble, the jump to the free
board, a solid block across the cuts; 7 x 4 x 23 cells: neither 23 nor 7 divisible by 2 or
3 ranks) and a closed box (walls only: singular, its right-hand side incompatible through
a change of ε).  The one-process PressureSolver solves them here; tests/pressure_ranks.py
solves them under ``mpiexec -n 2`` and ``-n 3`` (one module fixture, each launch once),
cut along z and along x, with block Jacobi, the coarse correction, the overlapping
blocks (additive Schwarz) and both (the default).  The one-process pieces (slabs, sub-grids, scatter / gather,
the slab operator, the block-Jacobi preconditioner's symmetry) need no MPI."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mpi_setup import _env, _launcher
from granulab.backend import Backend
from granulab.cfd import (CFDInputError, GasModel, GasSolver, InletZone, Outlet,
                          PressureSettings, PressureSolver, StaggeredGrid)
from granulab.cfd.stencil import FLUID
from granulab.parallel.cells import CellSlabs, bounds_from_cuts, even_bounds
from granulab.parallel.coarse import COARSE_CELLS, coarse_blocks, coarse_inverse, colour_moduli
from granulab.parallel.pressure import OVERLAP
from granulab.parallel.schwarz import check_overlap

BE = Backend("cpu", np, 1)
TOL = 1e-10
RANKS = (2, 3)
#: the coarse-corrected solve's iterations at most this times the one-process PCG's
#: (measured 1.6 .. 2.0, test_the_coarse_correction)
MARGIN = 2.0
DRIVER = Path(__file__).resolve().parent / "pressure_ranks.py"


def _ergun_beta(eps, U=0.3, d=1e-3, mu=1.81e-5, rho=1.204):
    """Ergun (1952) drag coefficient β [kg/m³/s] of a bed of d [m] at superficial U."""
    return 150.0 * mu * (1 - eps) ** 2 / (eps * d * d) + 1.75 * rho * (1 - eps) * U / d


def _gas_system(grid, boundaries, eps, eps_last, geometry=None, steps=3, dt=1e-3):
    """(G, active, b, singular) of the pressure equation of a GasSolver's last step:
    ε then ``eps_last`` at its end (a ∂ε/∂t), Ergun drag where ε < 1."""
    gas = GasSolver(GasModel(grid, boundaries=boundaries, geometry=geometry,
                             transport_scalars=False, pressure=PressureSettings(tolerance=TOL)),
                    BE)
    gas.initialize_gas_fraction(eps)
    gas.beta[...] = np.where(eps < 1.0, _ergun_beta(eps), 0.0)
    for k in range(steps):
        if k == steps - 1:
            gas.set_gas_fraction(eps_last)
        gas.step(dt)
    flags = gas.model.arrays.flags
    return (gas.conductance.copy(), (flags == FLUID).astype(np.int8), gas.rhs.copy(),
            gas.pressure_solver.singular)


def _bed():
    grid = StaggeredGrid.from_bounds([0, 0, 0], [0.07, 0.04, 0.23], (7, 4, 23))
    x, y, z = (grid.cell_centres()[..., a] for a in range(3))
    eps = np.where(z < 0.10, 0.45 + 0.05 * np.sin(90 * x) * np.cos(60 * y), 1.0)
    bubble = (x - 0.035) ** 2 + (y - 0.02) ** 2 + (z - 0.05) ** 2 < 0.015 ** 2
    eps = np.where(bubble, 0.85, eps)
    moved = (x - 0.035) ** 2 + (y - 0.02) ** 2 + (z - 0.053) ** 2 < 0.015 ** 2
    eps_last = np.where(moved, 0.85, np.where(z < 0.10, eps, 1.0))
    frac = np.ones(grid.shape)
    frac[2:5, :, 14:17] = 0.0  # a solid block across the cuts (z 0.15 at 3 ranks, x 0.03 at 2)
    return grid, _gas_system(grid, [InletZone("in", "z-", velocity=0.3), Outlet("out", "z+")],
                             eps, eps_last, geometry=frac)


def _closed():
    grid = StaggeredGrid.from_bounds([0, 0, 0], [0.06, 0.03, 0.13], (6, 3, 13))
    x, z = grid.cell_centres()[..., 0], grid.cell_centres()[..., 2]
    eps = np.where(z < 0.06, 0.5, 1.0)
    eps_last = np.where(z < 0.06 + 0.01 * np.sin(100 * x), 0.48, 1.0)
    return grid, _gas_system(grid, [], eps, eps_last)


def _dense(ps, active):
    """The operator of ``ps`` as a dense matrix over the active cells."""
    idx = np.flatnonzero(active)
    A = np.zeros((idx.size, idx.size))
    e, out = np.zeros(ps.grid.n_padded), np.zeros(ps.grid.n_padded)
    for col, p in enumerate(idx):
        e[p] = 1.0
        ps.apply_operator(e, out)
        A[:, col] = out[idx]
        e[p] = 0.0
    return A


def _reference(grid, G, active, b, singular):
    """One-process solve: dict of x, the projected b, iterations, residual, the dense
    operator over the active cells, its smallest eigenvalue on the range of A, the
    condition number and the solver."""
    ps = PressureSolver(grid, active, BE, PressureSettings(tolerance=TOL), G.copy(), singular)
    ps.update_coefficients()
    bp, x = b.copy(), np.zeros_like(b)
    it, res = ps.solve(bp, x)
    A = _dense(ps, active)
    lam = np.linalg.eigvalsh(A)
    lam_min = lam[1] if singular else lam[0]
    return dict(x=x, b=bp, it=it, res=res, A=A, lam_min=lam_min, kappa=lam[-1] / lam_min,
                ps=ps)


def _block_jacobi(grid, G, active, slabs, overlap=0):
    """M(v) without MPI, for a global padded v, zero outside the active cells: block Jacobi
    (``overlap`` 0: each slab's PressureSolver V-cycle on its principal block, what
    DistributedPressureSolver applies on its rank) or symmetric additive Schwarz (each
    slab widened by ``overlap`` cells, CellSlabs.scatter of the global G and active with
    the widened padding cleared, the widened blocks' values added into the global cells:
    what parallel/schwarz.py applies, written out independently of its exchanges)."""
    blocks, axis = [], slabs.axis
    for r in range(slabs.n_ranks):
        sub = slabs.subgrid(r, overlap)
        act = np.array(slabs.scatter(active, r, overlap)).reshape(sub.padded_shape)
        for index in (0, sub.shape[axis] + 1):
            np.moveaxis(act, axis, 0)[index] = 0
        ps = PressureSolver(sub, act.ravel(), BE, PressureSettings(),
                            slabs.scatter(G, r, overlap), False)
        ps.update_coefficients()
        blocks.append(ps)

    def M(v):
        out = np.zeros(grid.n_padded)
        cut = np.moveaxis(out.reshape(grid.padded_shape), axis, 0)
        for r, ps in enumerate(blocks):
            ps.r[...] = slabs.scatter(v, r, overlap)
            ps._precondition()
            lo, hi = slabs.extent(r, overlap)
            cut[lo + 1:hi + 1] += np.moveaxis(ps.z.reshape(ps.grid.padded_shape), axis, 0)[1:-1]
        return out * active

    return blocks, M


def _preconditioners(s, slabs, overlap=0):
    """(the block preconditioner B, the two-level M = Q + (I - Q A) B (I - A Q), the
    Galerkin coarse operator A_c = Pᵀ A P) of system ``s`` on ``slabs``, dense NumPy over
    the active cells: B from :func:`_block_jacobi` (blocks overlapping by ``overlap``
    cells), P piecewise constant on the aggregates of
    parallel/coarse.py, Q = P A_c⁺ Pᵀ -- what DistributedPressureSolver applies, written
    out independently of it."""
    A, idx, grid = s["ref"]["A"], np.flatnonzero(s["active"]), s["grid"]
    _, M_full = _block_jacobi(grid, s["G"], s["active"], slabs, overlap)
    full = np.zeros(grid.n_padded)

    def B(v):
        full[idx] = v
        return M_full(full)[idx]

    blocks, shape = coarse_blocks(grid, COARSE_CELLS)
    coords = (np.stack(np.unravel_index(idx, grid.padded_shape), axis=1) - 1) // blocks
    _, agg = np.unique(np.ravel_multi_index(tuple(coords.T), shape), return_inverse=True)
    P = np.zeros((idx.size, agg.max() + 1))
    P[np.arange(idx.size), agg] = 1.0
    Ac = P.T @ A @ P
    Q = P @ np.linalg.pinv(Ac) @ P.T

    def two_level(v):
        z = Q @ v
        z = z + B(v - A @ z)
        return z + Q @ (v - A @ z)

    return B, two_level, Ac


def _preconditioners_of(s, axis, n, overlap=0):
    """:func:`_preconditioners` of system ``s`` on ``n`` even slabs along ``axis``
    overlapping by ``overlap``, built once per module (kept in ``s``)."""
    cache = s.setdefault("preconditioners", {})
    if (axis, n, overlap) not in cache:
        cache[axis, n, overlap] = _preconditioners(s, CellSlabs.even(s["grid"], axis, n),
                                                   overlap)
    return cache[axis, n, overlap]


def _pcg_iterations(s, M, tol=TOL):
    """Iterations of textbook PCG (NumPy, the dense A of system ``s`` over its active
    cells) with the preconditioner ``M`` (on vectors over the active cells;
    :func:`_preconditioners`) to ||r|| <= tol ||b||."""
    A, singular = s["ref"]["A"], s["singular"]

    def Mp(v):
        z = M(v)
        return z - z.mean() if singular else z

    b = s["ref"]["b"][np.flatnonzero(s["active"])]
    x, r = np.zeros_like(b), b.copy()
    z = Mp(r)
    p, rz = z.copy(), r @ z
    for it in range(1, 301):
        q = A @ p
        alpha = rz / (p @ q)
        x += alpha * p
        r -= alpha * q
        if np.linalg.norm(r) <= tol * np.linalg.norm(b):
            return it
        z = Mp(r)
        rz, rz_old = r @ z, rz
        p = z + (rz / rz_old) * p
    return 300


@pytest.fixture(scope="module")
def systems(tmp_path_factory):
    """The two systems, their one-process solves and the N-rank results (each launch
    once)."""
    d = tmp_path_factory.mktemp("pressure")
    out = {}
    for name, build, axes in (("bed", _bed, (2, 0)), ("closed", _closed, (2,))):
        grid, (G, active, b, singular) = build()
        np.savez(d / f"system_{name}.npz", G=G, active=active, b=b, shape=grid.shape,
                 spacing=grid.spacing, origin=grid.origin, periodic=grid.periodic,
                 singular=singular, tolerance=TOL, axes=axes)
        out[name] = dict(grid=grid, G=G, active=active, b=b, singular=singular, axes=axes,
                         ref=_reference(grid, G, active, b, singular))
    for n in RANKS:
        r = subprocess.run([*_launcher(), "-n", str(n), sys.executable, str(DRIVER), str(d)],
                           env=_env(), capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
    return d, out


def _results(d, name, axis, n, tag=""):
    return np.load(d / f"result_{name}_{'xyz'[axis]}_{n}{tag}.npz")


def _zero_mean(x, active):
    return np.where(active != 0, x - x[active != 0].mean(), 0.0)


def test_the_ranks_solve_agrees_with_one_process(systems):
    """For each system, cut axis and rank count, with block Jacobi alone and with the
    coarse correction: every rank stops at the same iteration with the same residual
    (<= 1e-10); the gathered solution's true residual ||b - A x|| / ||b|| <= 1e-10
    (one-process operator); its difference from the one-process solution <= 2 (res_1 +
    res_N) ||b|| / (λ_min ||x_1||), twice the bound exact arithmetic gives (x_N - x_1 =
    A⁻¹(r_1 - r_N), λ_min the smallest eigenvalue of A on its range); the iteration count
    that of textbook PCG (NumPy, dense A) with the same preconditioner
    (:func:`_preconditioners`) to within one.
    Measured, block Jacobi (2 / 3 ranks; one process in brackets):
    bed z: 23 / 26 iterations (10), difference 2.2e-12 / 4.4e-12, bound 1.3e-9 / 1.9e-9,
    true residual 2.2e-11 / 4.7e-11; bed x: 29 / 35 (10), 5.4e-12 / 3.0e-12,
    3.1e-9 / 2.0e-9, 9.7e-11 / 5.0e-11; closed z: 15 / 20 (7), 7.6e-12 / 1.2e-11,
    1.2e-9 / 1.4e-9, 2.0e-11 / 2.5e-11 (κ 6.6e3 bed, 8.1e2 closed).  The textbook counts
    are 23 / 26, 30 / 35, 15 / 20; with exact block inverses instead of the V-cycles
    20 / 25, 29 / 34, 12 / 18: the growth with the ranks is block Jacobi's (no coupling
    between the slabs but through the Krylov iteration), not the V-cycle's.
    With the coarse correction: see :func:`test_the_coarse_correction`; with the
    overlapping blocks (alone, "_asm", and the default, coarse-corrected, ""):
    :func:`test_the_overlapping_blocks`."""
    d, out = systems
    for name, s in out.items():
        ref = s["ref"]
        assert ref["res"] <= TOL
        b, x1 = ref["b"], ref["x"]
        if s["singular"]:
            x1 = _zero_mean(x1, s["active"])
        for axis in s["axes"]:
            for n in RANKS:
                for tag, overlap, coarse in (("_bj", 0, False), ("_coarse", 0, True),
                                             ("_asm", OVERLAP, False), ("", OVERLAP, True)):
                    B, two_level, _ = _preconditioners_of(s, axis, n, overlap)
                    M = two_level if coarse else B
                    res = _results(d, name, axis, n, tag)
                    stops = res["stops"]
                    assert np.all(stops == stops[0]), (name, axis, n, tag, stops)
                    it, r_n = int(stops[0, 0]), float(stops[0, 1])
                    textbook = _pcg_iterations(s, M)
                    assert r_n <= TOL and abs(it - textbook) <= 1, (name, axis, n, tag, it,
                                                                    textbook)
                    xn = res["x"]
                    Ax = np.zeros_like(xn)
                    ref["ps"].apply_operator(xn, Ax)
                    true_res = np.linalg.norm((b - Ax) * s["active"]) / np.linalg.norm(b)
                    assert true_res <= TOL, (name, axis, n, tag, true_res)
                    if s["singular"]:
                        xn = _zero_mean(xn, s["active"])
                    diff = np.linalg.norm(xn - x1) / np.linalg.norm(x1)
                    bound = 2 * (ref["res"] + r_n) * np.linalg.norm(b) / (
                        ref["lam_min"] * np.linalg.norm(x1))
                    assert diff <= bound, (name, axis, n, tag, diff, bound)


def test_the_coarse_correction(systems):
    """The two-level preconditioner (parallel/coarse.py, parallel/pressure.py) on 2 and 3
    ranks, blocks without overlap: the coarse operator the ranks probe is the Galerkin
    Pᵀ A P (dense, NumPy) to 1e-12 relative; the iterations are fewer than block
    Jacobi's alone and at most MARGIN (2) times the one-process multigrid PCG's.
    Measured (2 / 3 ranks, coarse space 94 aggregates of 2 x 2 x 2 cells on the bed,
    42 on the closed box; one process in brackets, block Jacobi alone in braces):
    bed z 16 / 17 (10) {23 / 26}, bed x 20 / 17 (10) {29 / 35}, closed z 12 / 14 (7)
    {15 / 20}: a third fewer than block Jacobi, half as many as it adds, the growth from
    2 to 3 ranks gone, but still 1.6 .. 2.0 times the one-process count.  Textbook
    PCG with the same dense M gives the same counts; with 12 / 8 aggregates
    (coarse_cells 16) 20 / 22, 24 / 27, 15 / 17.  Solution differences 2.2e-12 ..
    1.6e-11 (bounds 1.4e-9 .. 2.9e-9), true residuals 2.2e-11 .. 8.9e-11; symmetry
    (:func:`test_the_overlapping_blocks`) 0 .. 2.1e-15 relative; probed A_c to 2.8e-16
    relative."""
    d, out = systems
    for name, s in out.items():
        ref = s["ref"]
        for axis in s["axes"]:
            for n in RANKS:
                res = _results(d, name, axis, n)
                _, _, Ac = _preconditioners_of(s, axis, n)
                scale = np.abs(Ac).max()
                assert np.abs(res["coarse_matrix"] - Ac).max() <= 1e-12 * scale, (name, axis, n)
                it = int(_results(d, name, axis, n, "_coarse")["stops"][0, 0])
                assert it <= MARGIN * ref["it"], (name, axis, n, it, ref["it"])
                assert it < int(_results(d, name, axis, n, "_bj")["stops"][0, 0])


def test_the_overlapping_blocks(systems):
    """The blocks widened by OVERLAP (2) cells (symmetric additive Schwarz,
    parallel/schwarz.py), alone and with the coarse correction (the default), on 2 and 3
    ranks: the preconditioner is symmetric, r2·M r1 = r1·M r2 to 1e-12 relative, and
    positive; alone and with the coarse correction it takes fewer iterations than block
    Jacobi (the iteration counts and the solutions:
    :func:`test_the_ranks_solve_agrees_with_one_process`, which checks them against
    textbook PCG with the dense M written out independently).  overlap beyond the fewest
    cells of a slab is refused.
    Measured (2 / 3 ranks; block Jacobi alone, coarse-corrected without overlap in
    braces): overlap alone bed z 16 / 19 {23 / 26}, bed x 20 / 23 {29 / 35}, closed z
    13 / 16 {15 / 20}; with the coarse correction 16 / 16 {16 / 17}, 18 / 19 {20 / 17},
    11 / 13 {12 / 14}.  Overlap 1: alone 17 / 20, 22 / 25, 13 / 17, with the coarse
    correction 14 / 16, 16 / 21, 14 / 15.  Overlap alone removes a fifth to a third of
    block Jacobi's iterations; with the coarse correction, on these tiny systems (slabs
    of 2 .. 12 cells along the cut, aggregates of 2 cells) it gains on some and loses on
    others (the real grids, where it gains everywhere: benchmarks/README.md).  Solution
    differences 2.2e-12 .. 2.5e-11 (bounds 1.0e-9 .. 2.6e-9), true residuals 7.7e-12 ..
    6.7e-11; symmetry 1.7e-16 .. 2.2e-15 relative.  overlap 0 reproduces the solver
    before the overlap to the bit (checked once against main 6899cd8's driver: the same
    x, slab parts and stops for block Jacobi and the coarse correction)."""
    d, out = systems
    for name, s in out.items():
        for axis in s["axes"]:
            for n in RANKS:
                for tag in ("_asm", ""):
                    res = _results(d, name, axis, n, tag)
                    a, c, p1, p2 = res["symmetry"]
                    assert abs(a - c) <= 1e-12 * abs(a) and p1 > 0 and p2 > 0, (name, axis, n,
                                                                               tag, a, c)
                it = int(_results(d, name, axis, n)["stops"][0, 0])
                asm = int(_results(d, name, axis, n, "_asm")["stops"][0, 0])
                bj = int(_results(d, name, axis, n, "_bj")["stops"][0, 0])
                assert it < bj and asm < bj, (name, axis, n, it, asm, bj)
    slabs = CellSlabs.from_counts(out["bed"]["grid"], 2, [3, 20])
    assert check_overlap(slabs, 3) == 3
    for bad in (4, -1):
        with pytest.raises(CFDInputError, match=r"pressure\.overlap.*0 \.\. 3"):
            check_overlap(slabs, bad)


def test_the_ranks_halos_and_the_unconverged_stop(systems):
    """Each rank's slab solution carries the neighbours' boundary layers in its padding
    (the halo exchange: the slab equals the scatter of the gathered solution, to the
    bit); with max_iterations = 2 every rank returns (2, the same residual > tolerance),
    the return GasSolver.step turns into PressureSolveError."""
    d, out = systems
    for name, s in out.items():
        for axis in s["axes"]:
            for n in RANKS:
                res = _results(d, name, axis, n)
                slabs = CellSlabs.even(s["grid"], axis, n)
                for r in range(n):
                    assert np.array_equal(res[f"part{r}"], slabs.scatter(res["x"], r))
                capped = _results(d, name, axis, n, "_capped")["stops"]
                assert np.all(capped == capped[0]) and capped[0, 0] == 2 and capped[0, 1] > TOL


def test_slab_bounds_and_their_errors():
    assert even_bounds(23, 3) == (0, 7, 15, 23)
    assert even_bounds(7, 2) == (0, 3, 7)
    grid = StaggeredGrid.from_bounds([0, 0, -0.05], [0.07, 0.04, 0.18], (7, 4, 23))
    assert CellSlabs.from_counts(grid, 2, [10, 13]).bounds == (0, 10, 23)
    # particle cuts (parallel/decomposition.py: ends at infinity) to the nearest edges
    assert bounds_from_cuts(grid, 2, [-np.inf, 0.0149, 0.1151, np.inf]) == (0, 6, 17, 23)
    assert CellSlabs.from_cuts(grid, 0, [-np.inf, 0.031, np.inf]).bounds == (0, 3, 7)
    with pytest.raises(CFDInputError, match=r"gas\.cells\.z.*>= 2 cells per rank.*\[1, 22\]"):
        CellSlabs.from_counts(grid, 2, [1, 22])
    with pytest.raises(CFDInputError, match=r"gas\.cells\.x = 7.*>= 2 cells per rank"):
        CellSlabs.even(grid, 0, 4)
    with pytest.raises(CFDInputError, match="slab bounds"):
        CellSlabs(grid, 2, (0, 10, 20))
    periodic = StaggeredGrid((4, 4, 8), 0.01, periodic=(True, False, False))
    with pytest.raises(CFDInputError, match="periodic cut axis is not supported"):
        CellSlabs.even(periodic, 0, 2)
    assert CellSlabs.even(periodic, 0, 1).subgrid(0) == periodic


def test_coarse_blocks_moduli_and_inverse():
    """The coarse space's pieces without MPI: the first multigrid level with at most
    coarse_cells cells (the bed's 7 x 4 x 23 -> 4 x 2 x 12 of 2 x 2 x 2 blocks; 12
    cells -> 2 x 1 x 6), a periodic axis's colour modulus (its count where 3 does not
    divide it), a bad bound refused; the singular coarse inverse is the pseudo-inverse
    (A_c X A_c = A_c, X 1 = 0) and symmetric to the bit."""
    grid = StaggeredGrid.from_bounds([0, 0, 0], [0.07, 0.04, 0.23], (7, 4, 23))
    assert coarse_blocks(grid, 512) == ((2, 2, 2), (4, 2, 12))
    assert coarse_blocks(grid, 16) == ((4, 4, 4), (2, 1, 6))
    assert colour_moduli((4, 2, 12), (True, False, False)) == (4, 2, 3)
    assert colour_moduli((6, 5, 1), (True, False, False)) == (3, 3, 1)
    with pytest.raises(CFDInputError, match=r"pressure\.coarse_cells"):
        coarse_blocks(grid, 0)
    # a chain of 5 cells with Neumann ends: singular, null space the constant
    g = np.array([1.0, 2.0, 0.5, 3.0])
    L = np.zeros((5, 5))
    for i, c in enumerate(g):
        L[np.ix_([i, i + 1], [i, i + 1])] += c * np.array([[1, -1], [-1, 1]])
    X = coarse_inverse(L, singular=True)
    assert np.array_equal(X, X.T)
    assert np.allclose(L @ X @ L, L, atol=1e-13) and np.allclose(X @ np.ones(5), 0, atol=1e-13)
    assert np.allclose(coarse_inverse(L + np.diag([1.0, 0, 0, 0, 0]), False) @
                       (L + np.diag([1.0, 0, 0, 0, 0])), np.eye(5), atol=1e-12)
    assert coarse_inverse(L, singular=False) is None


def test_subgrids_scatter_and_gather():
    grid = StaggeredGrid.from_bounds([0, 0, -0.05], [0.07, 0.04, 0.18], (7, 4, 23),
                                     periodic=(False, True, False))
    rng = np.random.default_rng(1)
    cells, faces = rng.normal(size=grid.n_padded), rng.normal(size=3 * grid.n_padded)
    for axis in (0, 2):
        slabs = CellSlabs.even(grid, axis, 3)
        for r in range(3):
            sub = slabs.subgrid(r)
            assert sub.shape[axis] == slabs.count(r) and sub.spacing == grid.spacing
            assert sub.origin[axis] == pytest.approx(grid.edges(axis)[slabs.bounds[r]], abs=1e-15)
            assert sub.periodic == (False, True, False)
            # the slab's padding: the neighbour's boundary layer (or the domain ghosts)
            part = slabs.scatter(cells, r).reshape(sub.padded_shape)
            full = cells.reshape(grid.padded_shape)
            lo = slabs.bounds[r]
            assert np.array_equal(np.take(part, 0, axis), np.take(full, lo, axis))
            fb = slabs.scatter(faces, r).reshape(3, *sub.padded_shape)[axis]
            assert np.array_equal(np.take(fb, 0, axis),  # the slab's lower face
                                  np.take(faces.reshape(3, *grid.padded_shape)[axis], lo, axis))
        for a in (cells, faces):
            assert np.array_equal(slabs.gather([slabs.scatter(a, r) for r in range(3)]), a)


def test_slab_operator_and_block_jacobi_preconditioner():
    """On the bed system cut in 3 slabs along z: the slab operator on the scattered x
    (its padding the neighbours' values) gives the global A x on the owned cells, to the
    bit; the block-Jacobi preconditioner (each slab's V-cycle on its principal block,
    tested without MPI) is symmetric, r2·M r1 = r1·M r2 to 1e-13 relative (measured
    5.7e-15; 1.8e-16 .. 5.7e-15 over 2 and 3 slabs along x and z), and positive."""
    grid, (G, active, b, _) = _bed()
    slabs = CellSlabs.even(grid, 2, 3)
    glob = PressureSolver(grid, active, BE, PressureSettings(), G.copy(), False)
    rng = np.random.default_rng(2)
    x = rng.normal(size=grid.n_padded) * active
    Ax = np.zeros_like(x)
    glob.apply_operator(x, Ax)
    blocks, M = _block_jacobi(grid, G, active, slabs)
    for r, ps in enumerate(blocks):
        out = np.zeros(ps.grid.n_padded)
        ps.apply_operator(slabs.scatter(x, r), out)
        assert np.array_equal(slabs.owned(out, r), slabs.owned(slabs.scatter(Ax, r), r))
    r1, r2 = (rng.normal(size=grid.n_padded) * active for _ in range(2))
    a, c = r2 @ M(r1), r1 @ M(r2)
    assert abs(a - c) <= 1e-13 * abs(a), (a, c)
    assert r1 @ M(r1) > 0 and r2 @ M(r2) > 0


def test_momentum_predictor_on_slabs_with_a_two_cell_overlap():
    """The explicit (AB2, TVD, Smagorinsky) momentum predictor of a nozzle jet against
    the fluidisation gas (8 x 8 x 16 cells, tests/test_semi_implicit.py's jet) after 6
    gas steps, run on 3 slabs cut along z and along x, each widened by 2 cells on its cut
    sides (CellSlabs overlap: the reach of the TVD upwind-upwind value and of the
    cross-flux cells): the gathered u*, conductances G and AB2 history of every slab's
    own faces equal the one-process predictor's, to the bit (the same arithmetic per
    face).  The plan it proves for the gas step on slabs (docs/parallel.md)."""
    from granulab.cfd import Jet
    from granulab.cfd.momentum import momentum_predictor

    grid = StaggeredGrid((8, 8, 16), 0.01)
    jet = Jet("nozzle", position=(0.04, 0.04, 0.12), direction=(0, 0, -1),
              mass_flow=3.6 / 3600.0, diameter=0.002)
    gas = GasSolver(GasModel(grid, jets=[jet], transport_scalars=False, turbulence="smagorinsky",
                             boundaries=[InletZone("plate", "z-", velocity=0.3),
                                         Outlet("top", "z+")]), BE)
    for _ in range(6):
        gas.step()
    dt = gas.stable_dt()
    gas.turbulence.update(BE, grid, gas.nu_eff, gas.vel, gas.flags, gas.dims, gas.h, gas.nu)
    args = gas.predictor_arguments(dt)
    assert args["c_old"] > 0.0 and np.ptp(gas.nu_eff) > 0.0
    ref = {k: v.copy() for k, v in args.items() if k in ("hist", "G")}
    ref["vel_star"] = np.zeros(3 * grid.n_padded)
    momentum_predictor(BE, grid.n_face_threads, w=args["vel"], mode=0,
                       **{**args, **{"hist": ref["hist"], "G": ref["G"],
                                     "vel_star": ref["vel_star"]}})
    for axis in (2, 0):
        slabs = CellSlabs.even(grid, axis, 3)
        parts = {k: [] for k in ref}
        for r in range(3):
            kw = slabs.scatter_arguments(args, r, overlap=2)
            kw["vel_star"] = np.zeros_like(kw["vel"])
            momentum_predictor(BE, slabs.subgrid(r, 2).n_face_threads, w=kw["vel"], mode=0, **kw)
            for k in parts:
                parts[k].append(kw[k])
        for k in ref:
            assert np.array_equal(slabs.gather(parts[k], overlap=2), ref[k]), (axis, k)
