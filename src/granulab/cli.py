"""The ``granulab`` command (typer + rich progress).

Exit codes: 0 success, 2 bad input (nothing written), 3 the run diverged (last
checkpoint kept), 130 interrupted (checkpoint written; ``--resume DIR`` continues).
"""
from __future__ import annotations

import json
import logging
import shutil
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from .clikit import CASES_DIR, NON_CASE_DIRS, console
from .clikit import fail as _fail
from .clikit import setup_logging as _setup_logging
from .flowsheet.cli import flowsheet_command
from .pbm.cli import pbm as pbm_command
from .study.cli import study_command
from .backend.device import DeviceError
from .errors import EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_INTERRUPTED, CaseError, SimulationDiverged

# rich_markup_mode=None: help texts are plain text, so units in brackets ("[s]", "[m]")
# are printed, not read as rich markup (which swallowed them)
app = typer.Typer(add_completion=False, no_args_is_help=False, rich_markup_mode=None,
                  help="granulab: CFD-DEM simulation of fluidised-bed spray granulation and coating.")
bench_app = typer.Typer(help="Performance benchmarks (print one JSON line).", rich_markup_mode=None)
app.add_typer(bench_app, name="bench")


def default_case_path() -> Path:
    """The embedded default case run by ``granulab run`` without an argument."""
    return CASES_DIR / "default.toml"


def shipped_cases() -> list[tuple[str, Path, str]]:
    """(name, path, one-line description) of every shipped case."""
    import tomllib

    out = []
    for p in sorted(CASES_DIR.rglob("*.toml")):
        if p.relative_to(CASES_DIR).parts[0] in NON_CASE_DIRS:  # flowsheet and study files, not CFD-DEM cases
            continue
        try:
            desc = tomllib.loads(p.read_text()).get("case", {}).get("description", "")
        except Exception:
            desc = "(unreadable)"
        out.append((str(p.relative_to(CASES_DIR).with_suffix("")), p, desc.splitlines()[0] if desc else ""))
    return out


def _resolve_case(case: Optional[str]) -> Path:
    if case is None:
        return default_case_path()
    p = Path(case)
    if p.exists():
        return p
    for name, path, _ in shipped_cases():
        if name == case:
            return path
    return p  # the loader reports it as not found


@app.command()
def run(case: Optional[str] = typer.Argument(None, help="case TOML file or shipped case name (default: embedded default case)"),
        out: Optional[Path] = typer.Option(None, "--out", help="results directory (default results/<case name>)"),
        device: Optional[str] = typer.Option(None, "--device", help="auto | cpu | cuda"),
        until: Optional[float] = typer.Option(None, "--until", help="simulated time to reach [s] (default run.end_time)"),
        resume: Optional[Path] = typer.Option(None, "--resume",
                                              help="continue the run in this results directory from its last checkpoint"),
        overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing results directory"),
        from_run: Optional[str] = typer.Option(None, "--from", metavar="RESULTS_DIR[:TIME]",
                                               help="start from the particles (positions, velocities, spins) of another "
                                                    "run at TIME [s] (default its last snapshot), in place of the case's "
                                                    "[[particles]]"),
        contacts: bool = typer.Option(False, "--contacts",
                                      help="with --from: also take the contact history from the run's checkpoint at that time"),
        verbose: bool = typer.Option(False, "--verbose", "-v")):
    """Run a case and write its results directory (under ``mpirun -n N`` the particles are
    decomposed over the N ranks: docs/parallel.md)."""
    _setup_logging(verbose)
    from .parallel import world_size

    if world_size() > 1:
        return _run_mpi(case, out, device, until, resume, overwrite, from_run, contacts)
    from .simulation import Simulation

    if device is not None and device not in ("auto", "cpu", "cuda", "cudasim"):
        _fail(f"--device {device!r} is not allowed; use auto, cpu or cuda", EXIT_BAD_INPUT)
    try:
        if resume is not None:
            if not (resume / "case.toml").exists():
                _fail(f"--resume {resume}: no case.toml there (not a results directory)", EXIT_BAD_INPUT)
            sim = Simulation(resume / "case.toml", device=device, resume=resume)
        else:
            path = _resolve_case(case)
            from .config import load_case

            c = load_case(path)
            if from_run is not None:
                _start_from(c, from_run, contacts)
            elif contacts:
                _fail("--contacts needs --from RESULTS_DIR[:TIME]", EXIT_BAD_INPUT)
            target = out or Path("results") / c.case.name
            if out is None and not overwrite:
                # default location: never overwrite an earlier run, take the next free name
                k = 1
                base = target
                while target.exists() and any(target.iterdir()):
                    target = base.with_name(f"{base.name}-{k}")
                    k += 1
            if target.exists() and any(target.iterdir()) and not overwrite:
                _fail(f"results directory {target} exists and is not empty; use --overwrite, "
                      f"another --out DIR, or --resume {target}", EXIT_BAD_INPUT)
            if target.exists() and overwrite:
                shutil.rmtree(target)
            sim = Simulation(c, out_dir=target, device=device)
    except (CaseError, DeviceError) as err:  # DeviceError: --device cuda without a GPU
        _fail(str(err), EXIT_BAD_INPUT)
    end = until if until is not None else sim.case.run.end_time
    console.print(f"[bold]granulab[/] case [cyan]{sim.case.case.name}[/]: {sim.state.n} particles, "
                  f"dt = {sim.dt:.3g} s, to t = {end:g} s on {sim.backend.name} "
                  f"({sim.backend.threads} threads) -> {sim.out_dir}")
    with Progress(TextColumn("[progress.description]{task.description}"), BarColumn(),
                  TextColumn("{task.fields[simt]}"), TextColumn("{task.fields[rate]}"),
                  TimeRemainingColumn(), console=console, transient=False) as prog:
        task = prog.add_task("simulating", total=end, simt="", rate="")

        def on_progress(t, t_end, _steps, pps):
            prog.update(task, completed=t, simt=f"t = {t:.4g}/{t_end:g} s",
                        rate=f"{pps:.3g} particle-steps/s")

        try:
            summary = sim.run(until=until, progress=on_progress)
        except SimulationDiverged as err:
            _fail(f"the run diverged: {err}\nlast checkpoint kept in {sim.out_dir / 'checkpoints'}", EXIT_DIVERGED)
    if summary.interrupted:
        console.print(f"[yellow]interrupted[/] at t = {summary.time:.6g} s; checkpoint written. "
                      f"Continue with: granulab run --resume {summary.out_dir}")
        raise typer.Exit(EXIT_INTERRUPTED)
    console.print(f"done: t = {summary.time:.6g} s, {summary.steps} steps in {summary.wall_seconds:.1f} s "
                  f"({summary.particle_steps_per_s:.3g} particle-steps/s); results in {summary.out_dir}")


def _run_mpi(case, out, device, until, resume, overwrite, from_run, contacts) -> None:
    """``granulab run`` on every rank of an MPI job: rank 0 checks the results directory
    (and, with ``--resume``, that it holds a checkpoint) and alone prints and writes; a
    failure on one rank ends the whole job.  ``--resume DIR`` continues a decomposed or a
    one-process run's last checkpoint on these ranks; ``--from DIR[:TIME]`` (with
    ``--contacts``) starts from another run's particles, as on one process."""
    from mpi4py import MPI

    from .parallel.simulation import ParallelSimulation

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    problem = target = c = None
    if device not in (None, "auto", "cpu"):
        problem = f"--device {device!r} is not supported under MPI yet; use cpu"
    elif resume is not None and from_run is not None:
        problem = "--resume and --from exclude each other (--resume continues DIR's own run)"
    elif contacts and from_run is None:
        problem = "--contacts needs --from RESULTS_DIR[:TIME]"
    elif resume is not None:
        problem = _resume_problem(resume) if rank == 0 else None
        if problem is None:
            try:
                from .config import load_case

                c = load_case(resume / "case.toml")
            except CaseError as err:
                problem = str(err)
    else:
        try:
            from .config import load_case

            c = load_case(_resolve_case(case))
            if from_run is not None:
                problem = _apply_from(c, from_run, contacts)
        except CaseError as err:
            problem = str(err)
    if problem is None and rank == 0 and resume is None:
        target = out or Path("results") / c.case.name
        if target.exists() and any(target.iterdir()):
            if not overwrite:
                problem = (f"results directory {target} exists and is not empty; use --overwrite "
                           "or another --out DIR")
            else:
                shutil.rmtree(target)
    # the first rank's problem stops all of them (rank 0 alone checked the directories)
    problem = next((p for p in comm.allgather(problem) if p is not None), None)
    target = comm.bcast(target, root=0)
    if problem is not None:
        if rank == 0:
            _fail(problem, EXIT_BAD_INPUT)
        raise typer.Exit(EXIT_BAD_INPUT)
    try:
        sim = ParallelSimulation(c, out_dir=target, device="cpu", comm=comm, resume=resume)
    except CaseError as err:
        if rank == 0:
            _fail(str(err), EXIT_BAD_INPUT)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    if rank == 0:
        console.print(f"[bold]granulab[/] case [cyan]{sim.case.case.name}[/]: {sim.state.n} particles "
                      f"on {comm.Get_size()} MPI ranks, dt = {sim.dt:.3g} s -> {sim.out_dir}")
    try:
        summary = sim.run(until=until)
    except Exception as err:  # noqa: BLE001 - one rank failing must stop all of them
        console.print(f"[red]rank {rank}:[/] {type(err).__name__}: {err}")
        comm.Abort(EXIT_DIVERGED if isinstance(err, SimulationDiverged) else 1)
        raise
    if summary.interrupted:
        if rank == 0:
            console.print(f"[yellow]interrupted[/] at t = {summary.time:.6g} s; checkpoint written")
        raise typer.Exit(EXIT_INTERRUPTED)
    if rank == 0:
        console.print(f"done: t = {summary.time:.6g} s, {summary.steps} steps on {comm.Get_size()} "
                      f"ranks in {summary.wall_seconds:.1f} s; results in {summary.out_dir}")


def _start_from(case, spec: str, contacts: bool) -> None:
    """``--from DIR[:TIME]``: the case starts from that run's particles (its own
    ``[[particles]]`` groups are dropped); a bad DIR or TIME exits with code 2."""
    problem = _apply_from(case, spec, contacts)
    if problem is not None:
        _fail(problem, EXIT_BAD_INPUT)


def _apply_from(case, spec: str, contacts: bool) -> str | None:
    """Put ``--from DIR[:TIME]`` into ``case`` (``case.from_run``; its ``[[particles]]``
    dropped); returns what is wrong with DIR or TIME instead (None when all is well)."""
    from .config.schema import FromRunSpec

    d, t = spec, None
    if not Path(spec).exists() and ":" in spec:
        d, _, tail = spec.rpartition(":")
        try:
            t = float(tail)
        except ValueError:
            return (f"--from {spec!r}: TIME {tail!r} is not a number of seconds "
                    "(use --from RESULTS_DIR or RESULTS_DIR:TIME)")
        if not t >= 0:
            return f"--from {spec!r}: TIME must be >= 0 s"
    if not Path(d).is_dir():
        return f"--from {spec!r}: {d} is not a results directory"
    if case.particles:
        logging.getLogger("granulab").info("--from %s: the case's %d [[particles]] groups are "
                                           "replaced by the run's particles", d, len(case.particles))
    case.particles = []
    case.from_run = FromRunSpec(dir=str(Path(d).resolve()), time=t, contacts=contacts)
    return None


def _resume_problem(resume: Path) -> str | None:
    """What keeps ``--resume DIR`` from continuing under MPI (None: DIR has a case.toml
    and a readable checkpoint)."""
    from .io.checkpoint import CheckpointNotFoundError
    from .io import load_latest_checkpoint

    if not (resume / "case.toml").exists():
        return f"--resume {resume}: no case.toml there (not a results directory)"
    try:
        load_latest_checkpoint(resume)
    except CheckpointNotFoundError as err:
        return f"--resume {resume}: {err}"
    return None


@app.command()
def export(directory: Path = typer.Argument(..., metavar="DIR", help="results directory of a run"),
           time: Optional[float] = typer.Option(None, "--time", help="snapshot time [s] (default: the last)"),
           fmt: str = typer.Option("csv", "--format", help="csv | liggghts-data"),
           out: Path = typer.Option(..., "--out", help="file to write"),
           verbose: bool = typer.Option(False, "--verbose", "-v")):
    """Write a particle snapshot of DIR as CSV (x,y,z,diameter,vx..wz,material,liquid,id;
    exact doubles) or as a LIGGGHTS/LAMMPS read_data file (atom_style sphere)."""
    _setup_logging(verbose)
    from .io.particle_files import ParticleFileError, export_snapshot

    try:
        path, n, t = export_snapshot(directory, out, fmt, time)
    except ParticleFileError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    except OSError as err:
        _fail(f"cannot write {out}: {err}", EXIT_BAD_INPUT)
    console.print(f"exported {n} particles at t = {t:.9g} s to {path}")


@app.command()
def check(case: Optional[str] = typer.Argument(
        None, help="case TOML file or shipped case name (default: embedded default case)")):
    """Check a case without running it: the schema (types, ranges) and every name the
    builders own (contact, drag and void-fraction models, the apparatus and its
    parameters).  Exit code 0 when it would run, 2 with the file, key and value when not."""
    from .config import load_case
    from .preflight import check_case

    path = _resolve_case(case)
    try:
        check_case(load_case(path))
    except CaseError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    console.print(f"{path}: ok")


@app.command()
def report(directory: Path = typer.Argument(..., metavar="DIR", help="results directory of a run"),
           verbose: bool = typer.Option(False, "--verbose", "-v")):
    """Rebuild DIR/report.html (self-contained: figures embedded, no server needed)."""
    _setup_logging(verbose)
    import time

    from .report import write_report
    from .results import NotAResultsDirectoryError

    t0 = time.perf_counter()
    try:
        path = write_report(directory)
    except NotAResultsDirectoryError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    except CaseError as err:
        _fail(f"{directory}: the stored case is not valid: {err}", EXIT_BAD_INPUT)
    except OSError as err:  # e.g. a truncated or foreign results.h5
        _fail(f"{directory}: cannot read the results: {err}", EXIT_BAD_INPUT)
    except (KeyError, IndexError) as err:  # a run stopped before its first output
        _fail(f"{directory}: the results are incomplete: {err}", EXIT_BAD_INPUT)
    console.print(f"report written: {path} ({time.perf_counter() - t0:.1f} s)")


@app.command()
def analyze(directory: Path = typer.Argument(..., metavar="DIR", help="results directory of a run"),
            verbose: bool = typer.Option(False, "--verbose", "-v")):
    """Recompute DIR/analysis.json from results.h5: spray-zone residence times (seed 004
    table 4, Weibull fit), accumulated zone time, compartments and collision frequencies,
    droplets and overspray; prints the spray-zone table."""
    _setup_logging(verbose)
    from .analysis.run_analysis import write_analysis
    from .results import NotAResultsDirectoryError

    try:
        path, data = write_analysis(directory)
    except NotAResultsDirectoryError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    except CaseError as err:
        _fail(f"{directory}: the stored case is not valid: {err}", EXIT_BAD_INPUT)
    except OSError as err:
        _fail(f"{directory}: cannot read the results: {err}", EXIT_BAD_INPUT)
    except (KeyError, IndexError) as err:
        _fail(f"{directory}: the results are incomplete: {err}", EXIT_BAD_INPUT)
    from .report.analysis_tables import spray_zone_rows

    rows = spray_zone_rows(data)
    if rows:
        from rich.table import Table

        t = Table(title="Spray zone (seed 004 table 4)")
        t.add_column("quantity")
        t.add_column("value", justify="right")
        for k, v in rows:
            t.add_row(k, v)
        console.print(t)
    console.print(f"analysis written: {path}")


scale_app = typer.Typer(help="Similarity scaling of a fluidised bed (prints original, scaled, invariants).",
                        rich_markup_mode=None)
app.add_typer(scale_app, name="scale")


def _print_rows(title: str, rows) -> None:
    from rich.table import Table

    t = Table(title=title)
    for col in ("quantity", "original", "scaled", "unit"):
        t.add_column(col, justify="right" if col in ("original", "scaled") else "left")
    for name, a, b, unit in rows:
        fa = f"{a:.6g}" if isinstance(a, (int, float)) else str(a)
        fb = f"{b:.6g}" if isinstance(b, (int, float)) else str(b)
        t.add_row(str(name), fa, fb, str(unit))
    Console().print(t)


@scale_app.command("link")
def scale_link(d_p: float = typer.Option(..., help="particle diameter [m]"),
               rho_p: float = typer.Option(..., help="particle density [kg/m^3]"),
               rho_g: float = typer.Option(1.2, help="gas density [kg/m^3]"),
               nu_g: float = typer.Option(1.5e-5, help="gas kinematic viscosity [m^2/s]"),
               k: float = typer.Option(..., help="particle size factor d_p2/d_p1 (> 1)"),
               bed_mass: float = typer.Option(..., help="bed mass [kg] (gives the particle numbers)"),
               g: float = typer.Option(9.81, help="gravity [m/s^2] (002 table 3.3 uses 9.8)")):
    """Link et al. (002 eqs (12)-(14)): keep U_mf, Ar, Re_mf; larger, lighter particles."""
    from .scaling import link_scaling

    try:
        res = link_scaling(d_p, rho_p, rho_g, nu_g, k, bed_mass=bed_mass, g=g)
    except ValueError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    _print_rows("Link et al. similarity scaling (002 table 3.3)", res.table())


@scale_app.command("borner")
def scale_borner(n_p: float = typer.Option(..., "--n-p", help="original particle number"),
                 d_p: float = typer.Option(..., help="particle diameter [m]"),
                 rho_p: float = typer.Option(..., help="particle density [kg/m^3]"),
                 n_p_scaled: float = typer.Option(..., "--n-p-scaled", help="particle number of the model"),
                 rho_g: float = typer.Option(1.2, help="gas density [kg/m^3]"),
                 nu_g: float = typer.Option(1.5e-5, help="gas kinematic viscosity [m^2/s]"),
                 u: Optional[float] = typer.Option(None, help="gas velocity [m/s] (for Re)"),
                 d_droplet: Optional[float] = typer.Option(None, help="droplet diameter [m]"),
                 rho_droplet: Optional[float] = typer.Option(None, help="droplet density [kg/m^3]"),
                 spray_mass_flow: Optional[float] = typer.Option(None, help="spray rate [kg/s]"),
                 conserve: str = typer.Option("mass", help="what fixes d_p2: mass (004 eq (11)) "
                                              "or solids_volume (the fixed-bed height)")):
    """Börner et al. (004 eqs (7)-(17)): keep bed mass, Ar, Re; droplets scaled too."""
    from .scaling import borner_scaling

    try:
        res = borner_scaling(n_p, d_p, rho_p, rho_g, nu_g, n_p_scaled, u=u, d_droplet=d_droplet,
                             rho_droplet=rho_droplet, spray_mass_flow=spray_mass_flow,
                             conserve=conserve)
    except ValueError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    _print_rows("Börner et al. similarity scaling (004 eqs (7)-(17))", res.table())


@app.command()
def cases():
    """List the shipped cases."""
    for name, _path, desc in shipped_cases():
        typer.echo(f"{name:40s} {desc}")


app.command("flowsheet")(flowsheet_command)


@bench_app.command("dem")
def bench_dem(particles: int = typer.Option(20000, "--particles", min=10),
              steps: int = typer.Option(1000, "--steps", min=1),
              device: str = typer.Option("auto", "--device"),
              vs_liggghts: bool = typer.Option(False, "--vs-liggghts",
                                               help="run the identical case in LIGGGHTS 3.8.0 on the same cores"),
              threads: Optional[int] = typer.Option(None, "--threads")):
    """Dense settling bed (Hertz + Mindlin history + constant-torque rolling)."""
    from .bench.dem import run_dem_benchmark

    try:
        res = run_dem_benchmark(particles, steps, device, threads=threads, vs_liggghts=vs_liggghts)
    except DeviceError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    typer.echo(json.dumps(res))


@bench_app.command("cfd")
def bench_cfd(cells: int = typer.Option(64 ** 3, "--cells", min=64, help="total cells (about N^3; e.g. 262144 = 64^3)"),
              steps: int = typer.Option(5, "--steps", min=1),
              device: str = typer.Option("auto", "--device"),
              threads: Optional[int] = typer.Option(None, "--threads")):
    """Gas solver: full time steps (momentum, MG-preconditioned CG pressure, scalars)."""
    from .cfd.bench import run_cfd_benchmark

    try:
        res = run_cfd_benchmark(cells, steps, device, threads=threads)
    except DeviceError as err:
        _fail(str(err), EXIT_BAD_INPUT)
    typer.echo(json.dumps(res))


@bench_app.command("coupled")
def bench_coupled(case: str = typer.Argument("fluidisation/bubbling_pseudo2d", help="coupled case file or shipped name"),
                  steps: int = typer.Option(2000, "--steps", min=1),
                  device: str = typer.Option("auto", "--device"),
                  threads: Optional[int] = typer.Option(None, "--threads")):
    """CFD-DEM throughput of a coupled case (particle-steps/s incl. the gas, cell-updates/s)."""
    from .bench.coupled import run_coupled_benchmark

    try:
        res = run_coupled_benchmark(_resolve_case(case), steps, device, threads=threads)
    except (CaseError, DeviceError, ValueError) as err:
        _fail(str(err), EXIT_BAD_INPUT)
    typer.echo(json.dumps(res))


app.command("pbm")(pbm_command)
app.command("study")(study_command)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:  # pragma: no cover
        sys.exit(EXIT_INTERRUPTED)


if __name__ == "__main__":  # pragma: no cover
    main()
