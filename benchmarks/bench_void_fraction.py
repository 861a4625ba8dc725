"""The void-fraction and gas -> particle kernels alone (issue 16; benchmarks/README.md
"Session 16"): piece weights (``VoidFraction.update``), the scatter of 4 columns
(``distribute``) and the interpolation with the Di Felice drag (``gas_to_particle_body``)
for N particles of one size, spatially sorted, on a gas grid; best of ``--reps`` calls.
Prints one JSON line.

    python benchmarks/bench_void_fraction.py [--particles 100000] [--diameter 0.004953]
        [--model divided] [--threads 1] [--reps 15]

The defaults are the bed and grid of ``top_spray/borner_top_spray`` (34 x 34 x 57 cells
over 0.3 x 0.3 x 0.5 m, the particles in the lower 0.3 m).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from granulab.backend import get_backend
from granulab.coupling.drag.registry import DRAG_DI_FELICE
from granulab.coupling.exchange import gas_to_particle_body
from granulab.coupling.voidfraction import VoidFraction


def best(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--diameter", type=float, default=0.004953)
    ap.add_argument("--model", default="divided")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=15)
    a = ap.parse_args()
    be = get_backend("cpu", a.threads)
    rng = np.random.default_rng(1)
    n, dims = a.particles, (34, 34, 57)
    h = np.array([0.3 / 34, 0.3 / 34, 0.5 / 57])
    x = rng.uniform([0.0, 0.0, 0.0], [0.3, 0.3, 0.3], (n, 3))
    x = x[np.lexsort((x[:, 2], x[:, 1], x[:, 0]))].copy()
    r = np.full(n, 0.5 * a.diameter)
    vf = VoidFraction(be, a.model, [0.0, 0.0, 0.0], h, dims)
    vf.update(x, r)  # compiles
    t_update = best(lambda: vf.update(x, r), a.reps)
    vals = rng.normal(size=(n, 4))

    def dist():
        vf._share = None  # the shares as after an update
        vf.distribute(vals)

    dist()
    t_dist = best(dist, a.reps)
    nc = vf.ncell
    eps_c, u_c, gp = rng.uniform(0.4, 1.0, nc), rng.normal(size=(nc, 3)), rng.normal(size=(nc, 3))
    v = 0.1 * rng.normal(size=(n, 3))
    beta, ug, fe, ep = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)

    def g2p():
        gas_to_particle_body(be, n, cell=vf.cell, weight=vf.weight, eps_cell=eps_c, u_cell=u_c,
                             gradp_cell=gp, v=v, radius=r, drag_id=DRAG_DI_FELICE, rho_g=1.2,
                             mu_g=4.926e-5, d_mean=a.diameter, pressure_force=1, update_beta=1,
                             beta_p=beta, u_gas=ug, f_ext=fe, eps_p=ep)

    g2p()
    t_g2p = best(g2p, a.reps)
    print(json.dumps({"benchmark": "void_fraction", "model": a.model, "particles": n,
                      "pieces": int(vf.cell.shape[1]), "threads": be.threads,
                      "update_ms": 1e3 * t_update, "distribute_4_ms": 1e3 * t_dist,
                      "gas_to_particle_ms": 1e3 * t_g2p, "beta_sum": float(beta.sum())}))


if __name__ == "__main__":
    main()
