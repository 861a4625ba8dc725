"""Body of ``granulab study STUDY.toml`` (registered in :mod:`granulab.cli`).

Exit codes: 0 every run finished, 2 bad input (a bad study file or a run point the case
schema refuses; nothing runs, nothing is written), 5 some runs failed (recorded in the
manifest; the same command runs them again, finished runs are not redone).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

EXIT_RUNS_FAILED = 5


def resolve_study(name: str, cases_dir: Path) -> Path:
    """A path as given, else a shipped study under ``cases_dir`` (``studies/NAME`` or ``NAME``)."""
    p = Path(name)
    if p.exists():
        return p
    for cand in (cases_dir / name, cases_dir / f"{name}.toml", cases_dir / "studies" / f"{name}.toml",
                 cases_dir / "studies" / name):
        if cand.is_file():
            return cand
    return p  # the loader reports it as not found


def study_command(
        study: str = typer.Argument(..., help="study TOML file or shipped study name (e.g. studies/default_design_space)"),
        out: Optional[Path] = typer.Option(None, "--out", help="output directory (default the study's out, "
                                                               "else results/studies/<name>)"),
        scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                                help="address of a running dask scheduler (default: a LocalCluster)"),
        workers: Optional[int] = typer.Option(None, "--workers", min=1,
                                              help="LocalCluster workers (default cores // threads-per-worker)"),
        threads_per_worker: Optional[int] = typer.Option(None, "--threads-per-worker", min=1,
                                                         help="numba threads of each run (NUMBA_NUM_THREADS)"),
        dry_run: bool = typer.Option(False, "--dry-run", help="validate every run and list them; run nothing"),
        verbose: bool = typer.Option(False, "--verbose", "-v")):
    """Run a parameter study (a base case over a grid or list of case keys) on a dask
    cluster; write each run's results directory, manifest.json, summary.csv and
    summary.html.  Running it again continues it: finished runs are not redone."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .. import clikit
    from ..errors import EXIT_BAD_INPUT, CaseError
    from .engine import run_study
    from .loader import load_study

    clikit.setup_logging(verbose)
    import logging

    logging.getLogger("distributed").setLevel(logging.WARNING)  # the cluster's own chatter
    console = clikit.console
    path = resolve_study(study, clikit.CASES_DIR)
    try:
        spec = load_study(path)
        if dry_run:
            res = run_study(spec, out=out, scheduler=scheduler, workers=workers,
                            threads_per_worker=threads_per_worker, dry_run=True)
            for r in res.runs:
                console.print(f"  {r['id']:40s} {r['status']:8s} " +
                              ", ".join(f"{k} = {v!r}" for k, v in r["overrides"].items()), soft_wrap=True)
            n_todo = sum(1 for r in res.runs if r["status"] != "done")
            console.print(f"{path}: ok, {len(res.runs)} runs ({n_todo} to run) -> {res.out_dir}", soft_wrap=True)
            return
        console.print(f"[bold]granulab[/] study [cyan]{spec.name}[/]: {spec.point_count()} runs of {spec.base}")
        with Progress(TextColumn("[progress.description]{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.fields[last]}"), TimeElapsedColumn(), console=console,
                      transient=False) as prog:
            task = prog.add_task("runs", total=spec.point_count(), last="")
            def on_progress(done, failed, total, rec):
                prog.update(task, completed=done + failed,
                            last=f"{rec['id']}: {rec['status']}" + (f" ({failed} failed)" if failed else ""))

            res = run_study(spec, out=out, scheduler=scheduler, workers=workers,
                            threads_per_worker=threads_per_worker, progress=on_progress)
            prog.update(task, completed=sum(1 for r in res.runs if r["status"] in ("done", "failed")))
    except CaseError as err:
        clikit.fail(str(err), EXIT_BAD_INPUT)
        return
    for r in res.runs:
        if r["status"] != "done":
            console.print(f"[red]{r['id']}[/]: {r['status']}: {r.get('error') or ''}")
    console.print(f"{len(res.runs) - len(res.failed)} of {len(res.runs)} runs finished "
                  f"({len(res.executed)} run now); summary: {res.summary_csv}, {res.summary_html}")
    if not res.complete:
        console.print("run the same command again to retry the failed runs (finished runs are kept)")
        raise typer.Exit(EXIT_RUNS_FAILED)
