"""Shared by the MPI tests (tests/test_parallel.py, tests/test_parallel_spray.py): the
launcher (the venv's mpiexec from the mpich wheel of the test extra, else the system's),
the environment of the subprocesses, and the small pseudo-2D bubbling bed they run."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"


def _launcher() -> list[str]:
    """The MPI launcher next to this Python (the mpich wheel's mpiexec), else the
    system's; Open MPI's needs --oversubscribe (2 ranks on a 1-core runner) and, in
    containers, --allow-run-as-root."""
    here = Path(sys.executable).parent
    for exe in (here / "mpiexec", here / "mpirun"):
        if exe.exists():
            path = str(exe)
            break
    else:
        path = shutil.which("mpiexec") or shutil.which("mpirun")
    assert path, "no MPI launcher: install the test extra (pip install -e .[test])"
    version = subprocess.run([path, "--version"], capture_output=True, text=True).stdout
    if "Open MPI" in version or "OpenRTE" in version:
        return [path, "--oversubscribe", "--allow-run-as-root"]
    return [path]


def _env(**extra) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    env["NUMBA_NUM_THREADS"] = "1"           # one thread per rank (and the serial run alike)
    env["OMPI_MCA_mpi_yield_when_idle"] = "1"  # Open MPI: waiting ranks yield the core
    env.update(extra)
    return env


GRANULAB = [sys.executable, "-c", "from granulab.cli import main; main()"]

CASE = """
[case]
name = "mpi_bubbling"
description = "test: a small pseudo-2D bubbling bed (jet + background air) for the MPI decomposition"

[run]
end_time = 0.005
dt = 1.25e-5
device = "cpu"
seed = 7
max_impact_velocity = 1.0
output_interval = 0.0025
checkpoint_interval = 0.0025

[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.02, 0.004, 0.05]

[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1.0e6
poisson_ratio = 0.3

[[materials]]
name = "perspex"
density = 1200.0
youngs_modulus = 1.0e6
poisson_ratio = 0.3

[[interactions]]
materials = ["glass", "glass"]
restitution = 0.9
friction = 0.1

[[interactions]]
materials = ["glass", "perspex"]
restitution = 0.9
friction = 0.1

[[walls]]
name = "column"
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.02, 0.004, 0.05]
material = "perspex"

[[particles]]
name = "bed"
material = "glass"
file = "bed.csv"

[gas]
cells = [8, 1, 20]
density = 1.204
viscosity = 1.81e-5

[[gas.boundaries]]
type = "inlet"
name = "jet"
face = "z-"
velocity = 4.0
region = { type = "box", lo = [0.0075, 0.0, 0.0], hi = [0.0125, 0.004, 0.0] }

[[gas.boundaries]]
type = "inlet"
name = "left"
face = "z-"
velocity = 0.6
region = { type = "box", lo = [0.0, 0.0, 0.0], hi = [0.0075, 0.004, 0.0] }

[[gas.boundaries]]
type = "inlet"
name = "right"
face = "z-"
velocity = 0.6
region = { type = "box", lo = [0.0125, 0.0, 0.0], hi = [0.02, 0.004, 0.0] }

[[gas.boundaries]]
type = "outlet"
name = "top"
face = "z+"

[coupling]
drag = "gidaspow"
void_fraction = "divided"
substeps = 40

[output]
vtk = false
report = false

[parallel]
axis = "z"
rebalance = 0.01   # 1 % imbalance: the cuts move during the run (rebalancing tested)
check = true       # exact count / mass / liquid asserts at every rebuild
"""


def _write_case(d: Path) -> Path:
    """714 beads of 1 mm on a jittered 17 x 3 x 14 lattice (pitch 1.1 mm) with random
    velocities (0.15 m/s per component: they cross the cuts, so particles migrate) and
    random liquid loads (1-2 ng: a non-trivial liquid total to conserve)."""
    rng = np.random.default_rng(3)
    i, j, k = np.meshgrid(np.arange(17), np.arange(3), np.arange(14), indexing="ij")
    n = i.size
    pos = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1) * 1.1e-3 + 0.6e-3
    pos += rng.uniform(-5e-5, 5e-5, (n, 3))
    vel = rng.normal(0.0, 0.15, (n, 3))
    liquid = 1e-9 * (1.0 + rng.random(n))
    lines = ["x,y,z,diameter,vx,vy,vz,liquid"]
    for p, v, q in zip(pos, vel, liquid):
        lines.append(",".join(repr(float(a)) for a in (*p, 1e-3, *v, q)))
    (d / "bed.csv").write_text("\n".join(lines) + "\n")
    (d / "case.toml").write_text(CASE)
    return d / "case.toml"


def _mpi(d: Path, *args: str, n: int = 2, code: int = 0) -> subprocess.CompletedProcess:
    r = subprocess.run([*_launcher(), "-n", str(n), *GRANULAB, *args], cwd=d, env=_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == code, r.stdout + r.stderr
    return r


def _serial(d: Path, *args: str) -> None:
    r = subprocess.run([*GRANULAB, *args], cwd=d, env=_env(), capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def _final(d: Path, step: int | None = None):
    """(checkpoint, its per-particle arrays sorted by particle id) of the checkpoint at
    ``step`` (default the last) in the results directory ``d``; the neighbour-list and gas
    arrays left out."""
    from granulab.io import load_latest_checkpoint
    from granulab.io.checkpoint import list_checkpoints, load_checkpoint

    ck = (load_latest_checkpoint(d) if step is None
          else load_checkpoint(dict(list_checkpoints(d))[step]))
    order = np.argsort(ck.arrays["pid"])
    return ck, {k: np.asarray(v)[order] for k, v in ck.arrays.items()
                if np.ndim(v) and np.shape(v)[0] == len(order) and not k.startswith(("nl_", "gas_"))}


def _series(d: Path, name: str) -> dict:
    """The results.h5 series ``name`` of the results directory ``d``."""
    from granulab.io import ResultsStore

    with ResultsStore(d / "results.h5", "r") as s:
        return s.read_series(name)

