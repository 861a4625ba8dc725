"""Bytes per cell-update and achieved bandwidth of the pressure solve and the coupling
kernels on a seed-size grid (issue 16, Build item 2).

    python benchmarks/bench_gas_bandwidth.py [CASE] [--repeat 7] [--threads 2 1]
        [--particles N] [--device cpu|cuda]

CASE is a shipped case (default ``top_spray/borner_top_spray``): its gas model is built
(grid, apparatus geometry, boundaries), a packed bed of its particle count and diameter
is put into the lower fluid cells (synthetic positions, gas fraction from the case's
void-fraction model, Ergun β), and the gas solver takes two steps, so that the
conductances and right-hand side are those of a bed.  Then each kernel is timed alone on
the solver's own arrays (best of ``--repeat`` wall times after a warm-up, and the process
CPU time of the same calls), at each thread count.

Bytes are the *minimum* traffic of one launch: every array the kernel reads or writes
counted once per sweep (8 B per float64, the int8 flags 1 B), writes without
write-allocate -- the way McCalpin's STREAM counts, so GB/s compare with
``bench_stream.py``'s triad.  Stencil kernels count per interior cell, vector updates
per padded element (they run over the padded arrays), the coupling kernels per particle
piece (S pieces a particle: 29 for ``divided``) and per cell.

Prints one JSON line per thread count (kernels: seconds, CPU seconds, bytes, GB/s).
Works on older trees too (PYTHONPATH=/work/main/src): kernels a tree lacks are left out.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np


def _timed(fn, repeat: int, sync) -> tuple[float, float]:
    """(best wall seconds, CPU seconds of that same call) of ``fn()`` after a warm-up."""
    fn()
    sync()
    best, best_cpu = math.inf, math.inf
    for _ in range(repeat):
        c0 = time.process_time()
        t0 = time.perf_counter()
        fn()
        sync()
        t = time.perf_counter() - t0
        if t < best:
            best, best_cpu = t, time.process_time() - c0
    return best, best_cpu


def build(case_name: str, backend, n_particles: int | None):
    """(gas solver, void fraction, cell fields, particle arrays dict, case)."""
    import granulab
    from granulab.cfd import GasSolver
    from granulab.cfd.build import build_gas_model
    from granulab.cfd.stencil import FLUID
    from granulab.config import load_case
    from granulab.coupling.gas_fields import CellGasFields
    from granulab.coupling.voidfraction import VoidFraction

    case = load_case(Path(granulab.__file__).parent / "cases" / f"{case_name}.toml")
    model = build_gas_model(case)
    grid = model.grid
    gas = GasSolver(model, backend)
    xp = backend.xp
    spec = case.particles[0]
    d = float(spec.size.diameter)
    n = int(n_particles or sum(int(p.count) for p in case.particles))
    # a packed bed (eps ~ 0.45) in the lowest fluid cells, positions uniform in them
    flags = np.asarray(backend.to_host(gas.flags)).reshape(grid.padded_shape)[1:-1, 1:-1, 1:-1]
    fluid = (flags == FLUID).ravel()
    phi = np.asarray(model.open_fraction, float).ravel()
    order = np.argsort(np.indices(grid.shape)[2].ravel(), kind="stable")  # by height
    order = order[fluid[order] & (phi[order] > 0.5)]
    v_cell = grid.cell_volume
    need = n * math.pi * d ** 3 / 6.0 / 0.55
    take = order[: max(1, min(order.size, int(math.ceil(need / v_cell))))]
    rng = np.random.default_rng(16)
    cells = take[rng.integers(0, take.size, n)]
    ijk = np.stack(np.unravel_index(cells, grid.shape), axis=1)
    h = np.asarray(grid.spacing, float)
    x = np.asarray(grid.origin, float) + (ijk + rng.uniform(0.05, 0.95, (n, 3))) * h
    radius = np.full(n, 0.5 * d)
    vf = VoidFraction(backend, case.coupling.void_fraction, grid.origin, grid.spacing, grid.shape,
                      eps_min=case.coupling.eps_min)
    parts = {"x": xp.asarray(x), "radius": xp.asarray(radius), "v": xp.zeros((n, 3)),
             "beta": xp.zeros(n), "u_gas": xp.zeros((n, 3)), "f_ext": xp.zeros((n, 3)),
             "eps_p": xp.ones(n)}
    vf.update(parts["x"], parts["radius"])
    solid = backend.to_host(vf.solid_volume())
    eps = np.clip(1.0 - solid / np.maximum(phi * v_cell, 1e-300), case.coupling.eps_min, 1.0)
    eps = np.where(phi > 0.0, eps, 1.0).reshape(grid.shape)
    gas.initialize_gas_fraction(backend.asarray(eps))
    mu, rho = model.gas.viscosity, model.gas.density
    beta = np.where(eps < 1.0, 150.0 * mu * (1 - eps) ** 2 / (eps * d ** 2)
                    + 1.75 * rho * (1 - eps) * 1.0 / d, 0.0)
    gas.beta[...] = backend.asarray(beta)
    for _ in range(2):
        gas.step()
    fields = CellGasFields(grid, gas.flags, backend)
    return gas, vf, fields, parts, case


def pressure_kernels(gas, backend):
    """{name: (callable, bytes)} for the pressure solve's kernels on the finest level
    (plus the whole V-cycle and one whole solve, whose bytes are not counted)."""
    from granulab.cfd import pressure as P

    ps = gas.pressure_solver
    lv = ps.levels[0]
    n, p = lv.shape, lv.periodic
    nc = lv.n_cells            # interior cells
    N = lv.n_padded            # padded elements of the vectors
    be = backend
    xp = be.xp
    dims = dict(nx=n[0], ny=n[1], nz=n[2], px=p[0], py=p[1], pz=p[2])
    launch = dict(n=nc)
    if "run" in P.mg_residual.arg_names:      # kernels over runs of cells along z
        run, count, serial = ps._runs(n)
        launch = dict(n=count, serial=serial)
        dims["run"] = run
    runs = {"run": dims["run"]} if "run" in dims else {}
    # a realistic state: a residual and a preconditioned residual of the current system
    xp.copyto(ps.r, gas.rhs)
    ps._precondition()
    out = {}
    B = 8
    out["residual (r = b - A x)"] = (lambda: P.mg_residual(be, launch["n"], serial=launch.get("serial"), x=lv.x, b=lv.b, G=lv.G,
        r=lv.r, mode=0, **dims), nc * B * (1 + 1 + 3 + 1))        # x, b, G(3), r
    out["operator (q = A p)"] = (lambda: ps.apply_operator(ps.p, ps.q), nc * B * (1 + 3 + 1))
    for color in (0, 1):
        # one colour: reads x (all: neighbours), b and G of the colour's cells -- but a
        # cache line holds both colours, so b, G and x are streamed whole -- writes half of x
        # (whole lines written back)
        out[f"smooth colour {color}"] = (lambda color=color: P.mg_smooth(
            be, launch["n"], serial=launch.get("serial"), x=lv.x, b=lv.b, G=lv.G, color=color,
            **dims), nc * B * (1 + 1 + 3 + 1))
    if len(ps.levels) > 1:
        co = ps.levels[1]
        ncs, f = co.shape, co.factors
        claunch, cruns = dict(n=co.n_cells), {}
        if "run" in P.mg_restrict.arg_names:
            crun, ccount, cserial = ps._runs(ncs)
            claunch, cruns = dict(n=ccount, serial=cserial), {"run": crun}
        out["restrict"] = (lambda: P.mg_restrict(be, claunch["n"], serial=claunch.get("serial"),
            r_f=lv.r, b_c=co.b, x_c=co.x, nfx=n[0], nfy=n[1], nfz=n[2], ncy=ncs[1], ncz=ncs[2],
            cx=f[0], cy=f[1], cz=f[2], **cruns),
            nc * B + co.n_cells * 2 * B)                              # r_f; b_c, x_c
        out["prolong"] = (lambda: P.mg_prolong(be, launch["n"],
            serial=launch.get("serial"), x_f=lv.x, x_c=co.x, active_f=lv.active, nfy=n[1], nfz=n[2],
            ncy=ncs[1], ncz=ncs[2], cx=f[0], cy=f[1], cz=f[2], **runs),
            nc * (2 * B + 1) + co.n_cells * B)                        # x_f r+w, active; x_c
    x = gas.correction
    if "alpha" in P.cg_update.arg_names:                          # host scalars
        out["cg update (x += a p, r -= a q)"] = (lambda: P.cg_update(be, N, x=x, r=ps.r, p=ps.p,
            q=ps.q, alpha=1e-30), N * B * 6)                          # x, r r+w; p, q
        out["p update (p = z + b p)"] = (lambda: P.axpby_mask(be, N, y=ps.p, a=1.0, x=ps.z,
            b=1e-30, mask=ps.mask, c=0.0), N * B * 4)                 # p r+w, z, mask
    else:                                                         # device scalars
        h = ps.hist
        h.fill(0.0)
        h[0, :] = 1e-30
        h[1, :] = 1.0
        h[2, :] = 1.0
        h[3, 1:3] = 1e-30
        out["cg update (x += a p, r -= a q)"] = (lambda: P.cg_update(be, N, x=x, r=ps.r, p=ps.p,
            q=ps.q, hist=h), N * B * 6)
        out["p update (p = z + b p)"] = (lambda: P.cg_direction(be, N, p=ps.p, z=ps.z,
            mask=ps.mask, hist=h), N * B * 4)
        out["cg scalars (one index)"] = (lambda: P.cg_scalars(be, 1, hist=h, it=2, stage=0,
            norm_b=1.0, tol=1e-30), None)
    out["dot p.q"] = (lambda: P.dot(xp, ps.p, ps.q), N * B * 2)
    out["dot r.r"] = (lambda: P.dot(xp, ps.r, ps.r), N * B * 1)
    if hasattr(P, "dot_into"):   # the solve's dots: the result stays on the device
        out["dot p.q (on the device)"] = (lambda: P.dot_into(xp, ps.p, ps.q, ps.hist, (1, 1)),
                                          N * B * 2)
    out["V-cycle (whole preconditioner)"] = (lambda: ps._precondition(), None)
    rhs = gas.rhs.copy()
    out["solve (whole PCG)"] = (lambda: ps.solve(rhs, x), None)
    return out


def coupling_kernels(gas, vf, fields, parts, case, backend):
    """{name: (callable, bytes)} for the coupling kernels (per gas step)."""
    from granulab.coupling.drag.registry import drag_model_id
    from granulab.coupling.exchange import gas_to_particle_body

    be, xp = backend, backend.xp
    n = int(parts["radius"].shape[0])
    S = vf.S
    ncell = vf.ncell
    B = 8
    cb = vf.cell.dtype.itemsize
    grid = gas.grid
    eps_i = grid.interior(gas.eps_old)
    eps_flat = xp.ascontiguousarray(eps_i.reshape(-1))
    u = fields.velocity(gas.vel, eps_i)
    gp = fields.pressure_gradient(gas.pressure, eps_i, gas.beta, (0.0, 0.0, -9.81 * 1.2))
    vals = xp.ones((n, 4))
    drag_id = drag_model_id(case.coupling.drag)
    out = {}
    out["void fraction pieces (update)"] = (lambda: vf.update(parts["x"], parts["radius"]),
                                            n * (4 * B + S * (cb + B)))   # x, r; cell, weight
    out["solid volume (scatter)"] = (lambda: vf.solid_volume(),
                                     n * S * (cb + B) + ncell * B)        # cell, weight; out
    out["distribute 4 columns (scatter)"] = (lambda: vf.distribute(vals),
                                             n * (S * (cb + B) + 4 * B) + ncell * 4 * B)
    out["cell velocity (face -> centre)"] = (lambda: fields.velocity(gas.vel, eps_i),
                                             ncell * B * (3 + 1 + 3))     # faces, eps; out
    out["cell pressure gradient"] = (lambda: fields.pressure_gradient(gas.pressure, eps_i,
        gas.beta, (0.0, 0.0, -9.81 * 1.2)), ncell * B * (1 + 1 + 1 + 3))  # p, eps, beta; out
    out["interpolate to particles + drag"] = (lambda: gas_to_particle_body(be, n, cell=vf.cell,
        weight=vf.weight, eps_cell=eps_flat, u_cell=u, gradp_cell=gp, v=parts["v"],
        radius=parts["radius"], drag_id=drag_id, rho_g=1.2, mu_g=1.8e-5, d_mean=1e-3,
        pressure_force=1, update_beta=1, beta_p=parts["beta"], u_gas=parts["u_gas"],
        f_ext=parts["f_ext"], eps_p=parts["eps_p"]),
        n * (S * (cb + B) + B * (3 + 1 + 1 + 3 + 3 + 1)) + ncell * 7 * B)
    # S pieces; v, radius; beta, u_gas, f_ext, eps_p; the cell fields once
    return out, {"particles": n, "pieces_per_particle": S, "cells": ncell,
                 "cell_index_bytes": cb}


def run(args, threads: int) -> dict:
    from granulab.backend import get_backend

    be = get_backend(args.device, threads if args.device == "cpu" else None)
    if args.device == "cpu":
        import numba

        numba.set_num_threads(threads)
        be.threads = threads
    gas, vf, fields, parts, case = build(args.case, be, args.particles)
    ps = gas.pressure_solver
    kernels = pressure_kernels(gas, be)
    ck, cinfo = coupling_kernels(gas, vf, fields, parts, case, be)
    res = {}
    for group, ks in (("pressure", kernels), ("coupling", ck)):
        for name, (fn, nbytes) in ks.items():
            wall, cpu = _timed(fn, args.repeat, be.synchronize)
            row = {"group": group, "s": round(wall, 7), "cpu_s": round(cpu, 7)}
            if nbytes is not None:
                row["bytes"] = int(nbytes)
                row["GB_per_s"] = round(nbytes / wall / 1e9, 2)
            res[name] = row
    # iterations of the whole solve on this right-hand side
    it, r = ps.solve(gas.rhs.copy(), gas.correction)
    lv = ps.levels[0]
    return {"bench": "gas_bandwidth", "case": args.case, "device": be.name, "threads": threads,
            "grid": list(gas.grid.shape), "cells": gas.grid.n_cells, "padded": lv.n_padded,
            "levels": [list(s) for s in ps.level_shapes], "pcg_iterations": it,
            "residual": r, "tolerance": ps.settings.tolerance, **cinfo,
            "load_average": os.getloadavg()[0], "kernels": res}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default="top_spray/borner_top_spray")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--threads", type=int, nargs="*", default=[2, 1])
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    for t in (a.threads if a.device == "cpu" else [1]):
        print(json.dumps(run(a, t)), flush=True)


if __name__ == "__main__":
    main()
