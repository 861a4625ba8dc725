"""Restarted GMRES for the semi-implicit momentum system (cfd/solver.py).

Why not scipy.sparse.linalg.gmres: scipy's Arnoldi step is modified Gram-Schmidt in a
Python loop, 2(k + 1) passes over the Krylov vectors at iteration k.  On the seed-size
grids (0.2-0.7 M faces, 7-9 iterations a gas step) that was a third of the momentum
solve's time next to the sweeps themselves (cProfile of rotor/grohn_rotor, issue 16).
Here the Arnoldi step is classical Gram-Schmidt applied twice (CGS2: Giraud, Langou,
Rozloznik & van den Eshof 2005, Numer. Math. 101, 87-100 -- as stable as modified
Gram-Schmidt), four BLAS-2 products (V h and V^T w) a step, on NumPy or CuPy arrays
alike; the small Hessenberg problem is solved on the host with Givens rotations
(Saad & Schultz 1986, SIAM J. Sci. Stat. Comput. 7, 856-869).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.linalg import solve_triangular


def _host(a) -> np.ndarray:
    return np.asarray(a.get() if hasattr(a, "get") else a, dtype=np.float64)


def gmres(matvec: Callable, b, xp, atol: float, restart: int, max_products: int,
          dot: Callable | None = None, norm: Callable | None = None):
    """Solve A x = b from x = 0 to |b - A x|_2 <= ``atol`` or ``max_products`` products.

    ``matvec(v)``: A v for a vector (n,) of ``xp``; ``b`` (n,).  ``dot(V, w)``: the
    products V @ w of the (k, n) basis with a vector (default V @ w); ``norm(v)``: |v|_2
    as a float (default xp.linalg.norm): the hooks of a vector distributed over ranks
    (parallel/slabgas.py: sums over the owned entries, the same bits on every rank).
    Returns (x, products, residual) with the residual the GMRES estimate |g_k| (exact in
    exact arithmetic)."""
    if dot is None:
        dot = lambda V, w: V @ w  # noqa: E731
    if norm is None:
        norm = lambda v: float(xp.linalg.norm(v))  # noqa: E731
    n = int(b.shape[0])
    x = xp.zeros_like(b)
    r = b
    beta = norm(r)
    products = 0
    V = None
    while beta > atol and products < max_products:
        m = max(1, min(int(restart), max_products - products))
        if V is None or V.shape[0] < m + 1:
            V = xp.empty((m + 1, n), dtype=b.dtype)
        V[0] = r / beta
        H = np.zeros((m + 1, m))
        g = np.zeros(m + 1)
        g[0] = beta
        cs = np.zeros(m)
        sn = np.zeros(m)
        k_done = 0
        for k in range(m):
            w = matvec(V[k])
            products += 1
            basis = V[:k + 1]
            h = dot(basis, w)                 # classical Gram-Schmidt ...
            w = w - basis.T @ h
            h2 = dot(basis, w)                # ... and once more (CGS2)
            w -= basis.T @ h2
            col = _host(h) + _host(h2)
            h_next = norm(w)
            for i in range(k):                # the earlier rotations on the new column
                a, c = col[i], col[i + 1]
                col[i], col[i + 1] = cs[i] * a + sn[i] * c, -sn[i] * a + cs[i] * c
            d = math.hypot(col[k], h_next)
            k_done = k + 1
            if d == 0.0:                      # A v = 0: breakdown, x is final
                H[:k + 1, k] = col[:k + 1]
                break
            cs[k], sn[k] = col[k] / d, h_next / d
            col[k] = d
            H[:k + 1, k] = col[:k + 1]
            g[k + 1] = -sn[k] * g[k]
            g[k] = cs[k] * g[k]
            if abs(g[k + 1]) <= atol or h_next == 0.0 or products >= max_products:
                break
            V[k + 1] = w / h_next
        R = H[:k_done, :k_done]
        keep = np.abs(np.diag(R)) > 0.0
        y = np.zeros(k_done)
        if keep.all():
            y = solve_triangular(R, g[:k_done])
        elif keep.any():                      # breakdown at the first columns only
            q = int(np.argmin(keep))
            y[:q] = solve_triangular(R[:q, :q], g[:q])
        x += V[:k_done].T @ xp.asarray(y)
        beta = abs(float(g[k_done]))
        if beta > atol and products < max_products:
            r = b - matvec(x)                 # restart from the true residual
            products += 1
            beta = norm(r)
    return x, products, beta
