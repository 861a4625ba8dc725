"""The gas step with the cells split over MPI ranks (issue 17, second piece:
granulab.parallel.slabgas.SlabGasSolver; docs/parallel.md "Gas cells over ranks").

tests/slabgas_ranks.py steps the gas of its :func:`build_model` (6 x 4 x 12 cells: a
scheduled plate inlet and a side inlet across the cuts, an outlet, a solid block across
the cuts, a nozzle jet, Smagorinsky, temperature and humidity with sources, a packed bed
with a rising bubble given as ε / β / momentum-source fields) under ``mpiexec -n 2`` and
``-n 3`` (one module fixture, each launch once), AB2 and semi-implicit, cut along z and
along x; here the one-process GasSolver steps the same case with the same inputs."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mpi_setup import _env, _launcher
from granulab.cfd import GasSolver
from granulab.cfd.stencil import FLUID
from granulab.parallel.cells import CellSlabs
from test_parallel_pressure import _dense
from slabgas_ranks import BE, CONFIGS, HALF, SHAPE, TOL, H, build_model, drive, results

DRIVER = Path(__file__).resolve().parent / "slabgas_ranks.py"
#: the state arrays the coupling writes (the same inputs on both sides: equal to the bit)
INPUTS = ("eps_old", "beta_array", "source", "heat_source_array", "vapour_source_array")
#: the state arrays the gas step computes
COMPUTED = ("vel", "pressure", "temperature", "humidity", "nu_eff", "history")


def _condition_number(gas: GasSolver) -> float:
    """κ of the pressure operator of ``gas``'s last step (dense over the active cells)."""
    A = _dense(gas.pressure_solver, gas.model.arrays.flags == FLUID)
    lam = np.linalg.eigvalsh(0.5 * (A + A.T))
    return float(lam[-1] / lam[0])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One-process references ({scheme: {steps: results}}, the condition numbers), the
    rank runs' directory (each launch once)."""
    d = tmp_path_factory.mktemp("slabgas")
    ref, kappa = {}, {}
    for scheme in ("ab2", "semi_implicit"):
        wanted = sorted({c[2] for n in CONFIGS for c in CONFIGS[n] if c[0] == scheme})
        gas = GasSolver(build_model(scheme), BE)
        gas.track_scalar_flows(293.15)
        dt0, diags, ref[scheme] = gas.stable_dt(), [], {}
        for k, steps in enumerate(wanted):
            diags += drive(gas, steps - (wanted[k - 1] if k else 0), wanted[k - 1] if k else 0)
            ref[scheme][steps] = results(gas, diags, dt0)
        kappa[scheme] = _condition_number(gas)
    for n in CONFIGS:
        r = subprocess.run([*_launcher(), "-n", str(n), sys.executable, str(DRIVER), str(d)],
                           env=_env(), capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
    return d, ref, kappa


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.linalg.norm(a)
    return float(np.linalg.norm(a - b) / scale) if scale > 0 else float(np.linalg.norm(b))


def _configs():
    for n, configs in CONFIGS.items():
        for scheme, axis, steps, resume in configs:
            yield n, scheme, axis, steps, resume


def _load(d, n, scheme, axis):
    return np.load(d / f"slab_{scheme}_{'xyz'[axis]}_{n}.npz")


def test_the_ranks_step_the_one_process_gas(runs):
    """For every rank count, scheme and cut axis: every rank reports the same Diagnostics
    (to the bit); step, time and dt are the one-process ones, each pressure solve
    converged to 1e-12; the coupling inputs (ε, β, the sources) gathered equal the
    one-process arrays to the bit (their overlap was NaN when written: the step refreshes
    it); the computed fields (u, p, T, humidity, ν_eff, AB2 history), the CFL number, the
    output fields, the pressure drop, the boundary mass flows, the scalar boundary flows
    and stable_dt (before and after) within 2 · steps · tol · κ (relative 2-norm) of one
    process: the two pressure solves stop at residuals <= tol, so each step's
    corrections differ by at most 2 tol |b| / λ_min, i.e. 2 tol κ relative, and the
    steps add them (κ of the pressure operator 1.2e3 AB2, 2.0e3 semi-implicit: bounds
    2.8e-8 .. 8.1e-8 at 12 / 20 steps).
    Measured (2 ranks: AB2 cut along z, semi-implicit along x, 20 steps; 3 ranks: AB2
    along x, semi-implicit along z, 12 steps), the largest of the four: u 5.1e-13, p
    9.0e-14, T 1.8e-16, humidity 2.7e-14, ν_eff 1.3e-13, history 1.1e-12, CFL 1.0e-13,
    stable_dt 5.5e-14, pressure drop 3.1e-13, outlet mass flow 4.9e-14 (inlets exact),
    scalar flows 2.2e-15; the pressure solves take 14-23 iterations against one
    process's 9-11 (block Jacobi with the coarse correction)."""
    d, ref, kappa = runs
    for n, scheme, axis, steps, _ in _configs():
        res, one = _load(d, n, scheme, axis), ref[scheme][steps]
        tag = (n, scheme, axis)
        bound = 2 * steps * TOL * kappa[scheme]
        ranks = res["rank_diags"]
        assert all(np.array_equal(r, ranks[0]) for r in ranks), tag
        diag, diag1 = res["diag"], one["diag"]
        assert np.array_equal(diag[:, :3], diag1[:, :3]), tag     # step, time, dt
        assert np.all(diag[:, 4] <= TOL) and np.all(diag1[:, 4] <= TOL), tag
        assert _rel(diag1[:, 6], diag[:, 6]) <= bound, tag        # CFL
        assert np.all(diag[:, 5] <= 1e-10) and np.all(diag1[:, 5] <= 1e-10), tag
        for name in INPUTS:
            assert np.array_equal(res[f"state_{name}"], one[f"state_{name}"]), (tag, name)
        for name in COMPUTED:
            assert _rel(one[f"state_{name}"], res[f"state_{name}"]) <= bound, (tag, name)
        for key in one:
            if key.startswith(("field_", "flow_")) or key in ("pressure_drop", "scalar_flows",
                                                                "stable_dt"):
                assert _rel(one[key], res[key]) <= bound, (tag, key)
        assert res["stable_dt"][0] == one["stable_dt"][0], tag    # before any step: exact
        for k in ("time", "step", "dt_prev"):
            assert res[f"state_{k}"] == one[f"state_{k}"], (tag, k)
        assert bool(res["overlap_1_refused"]), tag


def test_the_state_dict_is_the_one_process_one_and_a_resume_continues_to_the_bit(runs):
    """The 2-rank AB2 run (cut along z) stopped after HALF steps: its state dict has the
    one-process keys and shapes; a fresh SlabGasSolver that loaded it and took the
    remaining steps ends in the uninterrupted run's state, to the bit; a one-process
    GasSolver that loaded it ends within the bound of the first test of the slab run
    (measured: u 6.0e-14, p 8.2e-16 relative)."""
    d, ref, kappa = runs
    for n, scheme, axis, steps, resume in _configs():
        if not resume:
            continue
        res, one = _load(d, n, scheme, axis), ref[scheme][steps]
        keys = sorted(k[6:] for k in one if k.startswith("state_"))
        assert sorted(k[5:] for k in res.files if k.startswith("half_")) == keys
        for k in keys:
            assert res[f"half_{k}"].shape == one[f"state_{k}"].shape, k
            assert np.array_equal(res[f"resumed_{k}"], res[f"state_{k}"]), k
        gas = GasSolver(build_model(scheme), BE)
        gas.load_state_dict({k: res[f"half_{k}"] for k in keys})
        drive(gas, steps - HALF, HALF)
        state = gas.state_dict()
        bound = 2 * steps * TOL * kappa[scheme]
        for name in COMPUTED:
            assert _rel(state[name], res[f"state_{name}"]) <= bound, name


def test_refresh_and_fold_on_known_fields(runs):
    """CellHalo(overlap=2) on slabs of 2 cells along x (3 ranks: the widened arrays reach
    past the neighbour): after a refresh every rank's arrays (a cell field and 3 blocks,
    the non-owned layers NaN before) are the scatter of the known global field, to the
    bit; after a fold of random deposits (magnitudes 1e-8 .. 1e8, so that the order of the
    additions shows) every rank's arrays are the scatter of the owners' sums: per
    interior layer the owner's value, then the other ranks' holding it in rank order
    (computed here independently); the domain's ghost layers the first / last rank's."""
    d, _, _ = runs
    from granulab.cfd import StaggeredGrid

    grid = StaggeredGrid(SHAPE, H)
    N = grid.n_padded
    for n in CONFIGS:
        h = np.load(d / f"halo_{n}.npz")
        slabs = CellSlabs.from_counts(grid, 0, h["counts"])
        known = h["known"]
        for kind, glob in (("cells", known[:N]), ("blocks", known[N:])):
            for r in range(n):
                assert np.array_equal(h[f"refreshed_{kind}_{r}"], slabs.scatter(glob, r, 2))
            before = [h[f"before_{kind}_{r}"] for r in range(n)]
            k = before[0].size // slabs.subgrid(0, 2).n_padded
            expect = np.zeros(k * N).reshape(k, *grid.padded_shape)
            for g in range(grid.shape[0] + 2):
                owner = [r for r in range(n) if slabs.extent(r, 2)[0] + slabs.kept_range(r, 2)[0]
                         <= g < slabs.extent(r, 2)[0] + slabs.kept_range(r, 2)[1]]
                assert len(owner) == 1
                order = owner + [r for r in range(n) if r != owner[0]]
                total = None
                for r in order:
                    lo, hi = slabs.extent(r, 2)
                    if not lo <= g < hi + 2 or (r != owner[0] and g in (0, grid.shape[0] + 1)):
                        continue
                    layer = before[r].reshape(k, *slabs.subgrid(r, 2).padded_shape)[:, g - lo]
                    total = layer.copy() if total is None else total + layer
                expect[:, g] = total
            for r in range(n):
                assert np.array_equal(h[f"after_{kind}_{r}"], slabs.scatter(expect.ravel(), r, 2)), (
                    n, kind, r)


def test_the_case_has_what_the_docstrings_say():
    """The case: an outlet, a jet, a scheduled inlet, solid cells across the 3-rank z cut
    and the 2-rank x cut; the coupling fields move ε from step to step."""
    from slabgas_ranks import coupling

    m = build_model("ab2")
    assert m.arrays.has_outlet and np.any(m.arrays.mass_source > 0)
    assert any(getattr(b, "schedule", ()) for b in m.boundaries)
    solid = m.open_fraction == 0
    for axis, n in ((2, 3), (0, 2)):
        cells = np.flatnonzero(solid.any(axis=tuple(a for a in range(3) if a != axis)))
        cut = CellSlabs.even(m.grid, axis, n).bounds[1 if axis == 0 else 2]
        assert cells.min() < cut <= cells.max(), (axis, cells, cut)
    assert not np.array_equal(coupling(m.grid, 0)["eps"], coupling(m.grid, 1)["eps"])
