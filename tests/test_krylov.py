"""Restarted CGS2 GMRES of the semi-implicit momentum solve (cfd/krylov.py)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from granulab.cfd.krylov import gmres


def _system(n=300, seed=3):
    # a nonsymmetric, diagonally dominant matrix like the Jacobi-preconditioned upwind
    # operator I - M (|M| row sums < 1): GMRES converges, not in one step
    rng = np.random.default_rng(seed)
    M = rng.uniform(-1.0, 1.0, (n, n)) * (0.9 / n) + np.diag(rng.uniform(-0.5, 0.5, n))
    return np.eye(n) - M, rng.normal(size=n)


@pytest.mark.parametrize("restart", [40, 3])
def test_gmres_reaches_the_tolerance_and_matches_the_direct_solve(restart):
    A, b = _system()
    exact = np.linalg.solve(A, b)
    atol = 1e-10 * np.linalg.norm(b)
    x, products, res = gmres(lambda v: A @ v, b, np, atol=atol, restart=restart, max_products=500)
    true_res = np.linalg.norm(b - A @ x)
    assert true_res <= 1.01 * atol and res <= atol
    assert np.linalg.norm(x - exact) <= 1e-8 * np.linalg.norm(exact)
    # the same Krylov space as scipy's (modified Gram-Schmidt): no more products
    # without restarts (measured 18 against scipy's 20: scipy also checks the true
    # residual at its end); restarts (every 3) add one true-residual product a cycle
    count = {"n": 0}

    def mv(v):
        count["n"] += 1
        return A @ v
    y, info = sla.gmres(sla.LinearOperator(A.shape, matvec=mv), b, rtol=0.0, atol=atol,
                        restart=restart, maxiter=500)
    assert info == 0 and np.linalg.norm(x - y) <= 1e-8 * np.linalg.norm(exact)
    if restart == 40:
        assert products <= count["n"]


def test_gmres_stops_at_max_products_and_on_breakdown():
    A, b = _system()
    x, products, res = gmres(lambda v: A @ v, b, np, atol=1e-14, restart=20, max_products=4)
    assert products == 4 and res > 1e-14
    # the GMRES residual estimate is the true residual of the 4-step iterate
    assert res == pytest.approx(np.linalg.norm(b - A @ x), rel=1e-8)
    # A = 2 I: the first Krylov vector is exact (h_next = 0), one product
    x, products, res = gmres(lambda v: 2.0 * v, b, np, atol=1e-12, restart=20, max_products=50)
    assert products == 1 and np.allclose(x, b / 2.0, rtol=1e-14, atol=0.0)
    # b = 0: nothing to do
    x, products, res = gmres(lambda v: A @ v, np.zeros(5), np, atol=1e-12, restart=5,
                             max_products=5)
    assert products == 0 and not x.any()
