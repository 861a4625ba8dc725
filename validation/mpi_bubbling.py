"""The shipped pseudo-2D bubbling bed on one process and decomposed over MPI ranks
(issue 17): how far apart the runs drift, and whether the bed statistics agree.

Runs ``fluidisation/bubbling_pseudo2d`` (5000 beads, slot jet + background air, gas
replicated on the ranks) to ``--until`` with ``granulab run`` and with
``mpiexec -n N granulab run`` (report and VTK off, an output every 0.01 s), then prints
one JSON line: per output time the largest position difference of any particle [m] and
the relative differences of the stats columns, plus the decomposition (parallel.json)
and the wall times.

    python validation/mpi_bubbling.py [--until 0.05] [--ranks 2] [--work DIR]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"
COLUMNS = ("bed_height", "mean_z", "kinetic_energy", "mean_speed", "contacts", "collisions",
           "gas_pressure_drop")


def launcher() -> list[str]:
    here = Path(sys.executable).parent
    path = next((str(p) for p in (here / "mpiexec", here / "mpirun") if p.exists()), None)
    path = path or shutil.which("mpiexec") or shutil.which("mpirun")
    v = subprocess.run([path, "--version"], capture_output=True, text=True).stdout
    return [path, "--oversubscribe", "--allow-run-as-root"] if ("Open MPI" in v or "OpenRTE" in v) else [path]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--until", type=float, default=0.05)
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--work", type=Path, default=None)
    a = ap.parse_args()
    sys.path.insert(0, str(SRC))
    from granulab.config import dump_case, load_case
    from granulab.results import Results

    work = a.work or Path(tempfile.mkdtemp(prefix="mpi-bubbling-"))
    work.mkdir(parents=True, exist_ok=True)
    case = load_case(SRC / "granulab" / "cases" / "fluidisation" / "bubbling_pseudo2d.toml")
    case = case.model_copy(update={
        "output": case.output.model_copy(update={"vtk": False, "report": False}),
        "run": case.run.model_copy(update={"output_interval": 0.01, "device": "cpu"})})
    path = work / "case.toml"
    path.write_text(dump_case(case))
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMPI_MCA_mpi_yield_when_idle="1",
               PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cli = [sys.executable, "-c", "from granulab.cli import main; main()", "run", str(path),
           "--until", str(a.until), "--overwrite"]
    wall = {}
    for name, pre in (("serial", []), ("mpi", [*launcher(), "-n", str(a.ranks)])):
        t0 = time.perf_counter()
        p = subprocess.run([*pre, *cli, "--out", str(work / name)], env=env, capture_output=True,
                           text=True)
        wall[name] = time.perf_counter() - t0
        if p.returncode:
            raise SystemExit(f"{name} run failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")

    def stats(d):
        with open(d / "stats.csv") as f:
            return list(csv.DictReader(f))

    rows = []
    rs_, rp_ = Results(work / "serial"), Results(work / "mpi")
    for k, (rs, rp) in enumerate(zip(stats(work / "serial"), stats(work / "mpi"))):
        ss, sp = rs_.particles(k), rp_.particles(k)
        xs = ss["x"][np.argsort(ss["pid"])]
        xp_ = sp["x"][np.argsort(sp["pid"])]
        row = {"time": float(rs["time"]), "max_dx_m": float(np.max(np.abs(xs - xp_)))}
        for k in COLUMNS:
            a_, b_ = float(rs[k]), float(rp[k])
            row[k] = [a_, b_, abs(b_ - a_) / max(abs(a_), 1e-300)]
        rows.append(row)
    print(json.dumps({"case": "fluidisation/bubbling_pseudo2d", "until": a.until, "ranks": a.ranks,
                      "wall_s": wall, "load_average": os.getloadavg()[0], "rows": rows,
                      "parallel": json.loads((work / "mpi" / "parallel.json").read_text())}))


if __name__ == "__main__":
    main()
