"""``granulab bench coupled``: CFD-DEM throughput on a shipped coupled case.

Runs ``steps`` DEM steps (with the gas steps they contain) of a case without output and
prints particle-steps/s including the gas solve (and the case's spray: zone tracking and
deposition), gas cell-updates/s, the share of the
wall time spent in the coupling interval (void fraction, exchange, gas step), and the
wall time per simulated second.
"""
from __future__ import annotations

import tempfile
import time

from ..config import load_case


def run_coupled_benchmark(case_path, steps: int = 2000, device: str = "auto",
                          threads: int | None = None, warmup: int = 100,
                          time_scheme: str | None = None) -> dict:
    """Time ``steps`` coupled steps of the case at ``case_path``; returns the JSON-ready dict.
    ``time_scheme``: the gas ``numerics.time_scheme`` to run instead of the case's."""
    from ..backend import get_backend
    from ..backend.device import prefer_threading_layer
    from ..dem.particle_source import planned_particle_count
    from ..simulation import Simulation

    case = load_case(case_path)
    prefer_threading_layer(planned_particle_count(case))
    get_backend(device, threads)  # sets the thread count the run will use

    if case.gas is None:
        raise ValueError(f"{case_path}: not a coupled case (no [gas] section)")
    if time_scheme is not None:
        case.gas.numerics.time_scheme = time_scheme
    case.output.vtk = False
    case.output.hdf5 = False
    case.output.report = False
    case.run.output_interval = 1e6
    case.run.checkpoint_interval = 1e6
    with tempfile.TemporaryDirectory(prefix="granulab-bench-") as wd:
        # the same thread count as above: without it the run's backend took the default
        # (all cores), and until 2026-12-18 ``--threads`` was undone here
        sim = Simulation(case, out_dir=wd, device=device, threads=threads)
        st, dt, cp, dem, be = sim.state, sim.dt, sim.coupler, sim.solver, sim.backend
        spray = sim.spray
        dem.initialize(st, dt)
        cp.start()

        def advance(k0: int, k1: int) -> float:
            spent = 0.0
            for k in range(k0, k1):
                if cp.due(k):
                    t0 = time.perf_counter()
                    cp.exchange(k)
                    be.synchronize()
                    spent += time.perf_counter() - t0
                dem.step(st, dt)
                if spray is not None:  # the spray-zone tracking and deposition of a run
                    spray.after_step(k * dt, dt, cp.gas_cells() if spray.droplets else None)
            be.synchronize()
            return spent

        advance(0, warmup)  # compiles, fills the contact list
        g0 = cp.gas_steps
        t0 = time.perf_counter()
        spent = advance(warmup, warmup + steps)
        el = time.perf_counter() - t0
        gas_steps = cp.gas_steps - g0
        n = st.n
        cells = sim.gas.grid.n_cells
        return {
            "benchmark": "coupled_" + case.case.name,
            "particles": n,
            "steps": steps,
            "gas_cells": cells,
            "gas_steps": gas_steps,
            "time_scheme": case.gas.numerics.time_scheme,
            **be.describe(),
            "dt": dt,
            "seconds": el,
            "particle_steps_per_s": n * steps / el,
            "cell_updates_per_s": cells * gas_steps / el,
            "coupling_share": spent / el,
            "seconds_per_simulated_second": el / (steps * dt),
            "bytes_per_particle": st.nbytes() / max(n, 1),
            "gas_bytes": sim.gas.nbytes(),
        }
