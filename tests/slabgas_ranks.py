"""Run by tests/test_parallel_slabgas.py under mpiexec: ``python slabgas_ranks.py DIR``
steps the gas of :func:`build_model` with the cells split over the ranks
(granulab.parallel.slabgas.SlabGasSolver) for the cut axes and time schemes of
:data:`CONFIGS` (by rank count) and writes on rank 0
``DIR/slab_<scheme>_<axis>_<ranks>.npz``: the gathered state dict, the per-step
diagnostics, stable_dt before and after, the fields, the pressure drop, the boundary mass
flows, the scalar flows and the steps' wall time [s]; with ``resume`` also the state
after :data:`HALF` steps and the state of a fresh SlabGasSolver that loaded it and took
the remaining steps.  Before that, ``DIR/halo_<ranks>.npz``: every rank's arrays before
and after a refresh and a fold of known fields.

The one-process side (the test) imports :func:`build_model`, :func:`coupling` and
:func:`drive` from here, so both sides step the same case with the same inputs."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from granulab.backend import Backend
from granulab.cfd import GasModel, InletZone, Jet, Outlet, PressureSettings, StaggeredGrid

BE = Backend("cpu", np, 1)
SHAPE = (6, 4, 12)
H = 0.01
STEPS = 20
HALF = 10
#: fixed time steps [s] (0.8 / 0.5 of the one-process stable_dt at the start)
DT = {"ab2": 2.5e-4, "semi_implicit": 1e-3}
TOL = 1e-12
#: (scheme, cut axis, steps, resume) run by each rank count: every scheme along both axes
#: once; 3 ranks along x are slabs of 2 cells, whose widened arrays reach past the
#: neighbour (12 steps on 3 ranks: oversubscribed on 2 cores, a step there costs 2-3 times
#: a 2-rank step, the collectives' latency)
CONFIGS = {2: (("ab2", 2, STEPS, True), ("semi_implicit", 0, STEPS, False)),
           3: (("ab2", 0, 12, False), ("semi_implicit", 2, 12, False))}


def build_model(scheme: str) -> GasModel:
    """6 x 4 x 12 cells of 1 cm: a scheduled plate inlet (z-) with warm humid air, a side
    inlet (x-, z 2-10 cm: across the z cuts), an outlet on top, a solid block across the
    cuts, a downward nozzle jet, Smagorinsky, transported scalars."""
    grid = StaggeredGrid(SHAPE, H)
    frac = np.ones(SHAPE)
    frac[1:4, 1:3, 7:9] = 0.0
    side = np.zeros((SHAPE[1], SHAPE[2]))
    side[:, 2:10] = 1.0
    jet = Jet("nozzle", position=(0.045, 0.015, 0.095), direction=(0, 0, -1),
              mass_flow=2e-5, diameter=0.002, temperature=350.0, humidity=0.02)
    return GasModel(grid, geometry=frac, jets=[jet], turbulence="smagorinsky",
                    time_scheme=scheme, pressure=PressureSettings(tolerance=TOL),
                    boundaries=[InletZone("plate", "z-", velocity=0.3, temperature=330.0,
                                          humidity=0.01, schedule=((0.003, 0.4),)),
                                InletZone("side", "x-", region=side, velocity=0.1),
                                Outlet("top", "z+")])


def _ergun(eps, U=0.3, d=1e-3, mu=1.81e-5, rho=1.204):
    """Ergun (1952) drag coefficient β [kg/m³/s] of a bed of d [m] at superficial U [m/s]."""
    return 150.0 * mu * (1 - eps) ** 2 / (eps * d * d) + 1.75 * rho * (1 - eps) * U / d


def coupling(grid: StaggeredGrid, k: int) -> dict:
    """The particle -> gas fields of step ``k`` on the whole grid ((nx, ny, nz) each; the
    momentum source (3, nx, ny, nz)): a packed bed (z < 6 cm) with a bubble rising 1 mm a
    step, Ergun β, the drag reaction on particles moving at u_p [N/m³], heat [W/m³] and
    vapour [kg/m³/s] sources in the bed."""
    x, y, z = (grid.cell_centres()[..., a] for a in range(3))
    eps = np.where(z < 0.06, 0.45 + 0.05 * np.sin(90 * x) * np.cos(60 * y), 1.0)
    bubble = (x - 0.03) ** 2 + (y - 0.02) ** 2 + (z - 0.025 - 0.001 * k) ** 2 < 0.012 ** 2
    eps = np.where(bubble, 0.85, eps)
    beta = np.where(eps < 1.0, _ergun(eps), 0.0)
    u_p = (0.02 * np.sin(50 * z), 0.0 * z, -0.05 + 0.0 * z)
    return dict(eps=eps, beta=beta, source=np.stack([beta * u for u in u_p]),
                heat=2e4 * (1.0 - eps), vapour=1e-3 * (1.0 - eps))


def drive(gas, steps: int, start: int, local=lambda a: a) -> list:
    """``steps`` gas steps of the case's dt from step ``start``, each after writing the
    coupling fields of its step (:func:`coupling` of the global grid, ``local``: to the
    solver's cells); the first (start 0) with initialize_gas_fraction.  Returns the
    Diagnostics."""
    grid = getattr(gas, "global_grid", gas.grid)
    dt = DT[gas.model.time_scheme]
    out = []
    for k in range(start, start + steps):
        f = {n: local(v) for n, v in coupling(grid, k).items()}
        if k == 0:
            gas.initialize_gas_fraction(f["eps"])
        else:
            gas.set_gas_fraction(f["eps"])
        gas.beta[...] = f["beta"]
        for c in range(3):
            gas.momentum_source[c][...] = f["source"][c]
        gas.heat_source[...] = f["heat"]
        gas.vapour_source[...] = f["vapour"]
        out.append(gas.step(dt))
    return out


def diagnostics(diags) -> np.ndarray:
    """(steps, 7) step, time, dt, iterations, residual, continuity residual, CFL."""
    return np.array([[d.step, d.time, d.dt, d.pressure_iterations, d.pressure_residual,
                      d.continuity_residual, d.max_cfl] for d in diags])


def results(gas, diags, dt0) -> dict:
    """The arrays a run writes (collective for a SlabGasSolver)."""
    state = gas.state_dict()
    out = {f"state_{k}": np.asarray(v) for k, v in state.items()}
    out.update({f"field_{k}": v for k, v in gas.fields().items()})
    out.update({f"flow_{k}": v for k, v in gas.boundary_mass_flows().items()})
    out.update(diag=diagnostics(diags), stable_dt=np.array([dt0, gas.stable_dt()]),
               pressure_drop=np.array(gas.pressure_drop()),
               scalar_flows=np.array([gas.scalar_flows["temperature"],
                                      gas.scalar_flows["humidity"]]))
    return out


def _slab_local(slabs, rank, overlap):
    """Global interior field -> the widened slab's interior, the non-owned layers NaN (the
    contract: their values must not matter)."""
    lo, hi = slabs.extent(rank, overlap)
    first, end = slabs.kept_range(rank, overlap)
    a = slabs.axis

    def local(v):
        v = np.array(v, dtype=float)
        ax = a + v.ndim - 3
        part = np.take(v, np.arange(lo, hi), axis=ax)
        idx = np.arange(hi - lo) + 1          # padded layer of each interior layer
        bad = (idx < first) | (idx >= end)
        sl = [slice(None)] * part.ndim
        sl[ax] = bad
        part[tuple(sl)] = np.nan
        return part

    return local


def halo_check(comm, d: Path) -> None:
    """Refresh and fold a known cell field and a 3-block field on slabs of 2 cells along x
    (a widened slab reaching past its neighbour at 3 ranks): each rank's arrays before and
    after, gathered to rank 0."""
    from granulab.parallel.cells import CellHalo, CellSlabs

    grid = StaggeredGrid(SHAPE, H)
    n = comm.Get_size()
    slabs = CellSlabs.from_counts(grid, 0, [2] * (n - 1) + [SHAPE[0] - 2 * (n - 1)])
    r = comm.Get_rank()
    halo = CellHalo(slabs, r, comm, BE, overlap=2)
    rng = np.random.default_rng(7)
    known = rng.normal(size=4 * grid.n_padded) * 10.0 ** rng.uniform(-8, 8, 4 * grid.n_padded)
    cells, blocks = slabs.scatter(known[:grid.n_padded], r, 2), slabs.scatter(known[grid.n_padded:], r, 2)
    first, end = slabs.kept_range(r, 2)
    for a in (cells, blocks):   # the non-owned layers spoiled
        v = a.reshape(-1, *slabs.subgrid(r, 2).padded_shape)
        v[:, :first] = np.nan
        v[:, end:] = np.nan
    halo.exchange(cells, blocks)
    refreshed = (cells.copy(), blocks.copy())
    mine = np.random.default_rng(100 + r)
    dep = [mine.normal(size=a.size) * 10.0 ** mine.uniform(-8, 8, a.size) for a in (cells, blocks)]
    before = [a.copy() for a in dep]
    halo.fold(*dep)
    parts = comm.gather(dict(refreshed_cells=refreshed[0], refreshed_blocks=refreshed[1],
                             before_cells=before[0], before_blocks=before[1],
                             after_cells=dep[0], after_blocks=dep[1]), root=0)
    if r == 0:
        np.savez(d / f"halo_{n}.npz", known=known, counts=np.diff(slabs.bounds),
                 **{f"{k}_{q}": v for q, p in enumerate(parts) for k, v in p.items()})


def main(d: Path) -> None:
    from mpi4py import MPI

    from granulab.parallel.cells import CellSlabs
    from granulab.parallel.slabgas import SlabGasSolver

    comm = MPI.COMM_WORLD
    n, r = comm.Get_size(), comm.Get_rank()
    halo_check(comm, d)
    from granulab.cfd import CFDInputError

    try:
        SlabGasSolver(build_model("ab2"), BE, comm, CellSlabs.even(StaggeredGrid(SHAPE, H), 2, n),
                      overlap=1)
        refused = False
    except CFDInputError:
        refused = True
    for scheme, axis, steps, resume in CONFIGS[n]:
        model = build_model(scheme)
        slabs = CellSlabs.even(model.grid, axis, n)
        gas = SlabGasSolver(model, BE, comm, slabs)
        gas.track_scalar_flows(293.15)
        local = _slab_local(slabs, r, gas.overlap)
        dt0 = gas.stable_dt()
        extra = {}
        comm.Barrier()
        t0 = time.perf_counter()
        if resume:
            diags = drive(gas, HALF, 0, local)
            half = gas.state_dict()
            diags += drive(gas, steps - HALF, HALF, local)
            again = SlabGasSolver(build_model(scheme), BE, comm, slabs)
            again.load_state_dict(half)
            drive(again, steps - HALF, HALF, local)
            extra = {f"half_{k}": np.asarray(v) for k, v in half.items()}
            extra.update({f"resumed_{k}": np.asarray(v) for k, v in again.state_dict().items()})
        else:
            diags = drive(gas, steps, 0, local)
        wall = time.perf_counter() - t0
        out = results(gas, diags, dt0)
        all_diags = comm.gather(out["diag"], root=0)
        if r == 0:
            np.savez(d / f"slab_{scheme}_{'xyz'[axis]}_{n}.npz", rank_diags=np.array(all_diags),
                     overlap_1_refused=refused, wall=wall, **out, **extra)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
