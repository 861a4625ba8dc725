"""What every ``granulab`` command shares: the console (stderr), logging set-up, the
error exit, the shipped cases' folder.  A module of its own, below ``granulab.cli`` and the
sub-commands of the packages (``pbm``, ``flowsheet``), so that they need not import the
main CLI (imports run one way)."""
from __future__ import annotations

import logging
from pathlib import Path

import typer
from rich.console import Console
from rich.logging import RichHandler

console = Console(stderr=True)

CASES_DIR = Path(__file__).resolve().parent / "cases"
#: folders of CASES_DIR that hold other files than CFD-DEM cases (flowsheets, studies)
NON_CASE_DIRS = ("flowsheets", "studies")


def setup_logging(verbose: bool) -> None:
    level = logging.INFO if verbose else logging.WARNING
    # the handler's own level: records propagating from 'granulab' (INFO, for log.txt)
    # skip the root logger's level, so only the handler can keep them off the console
    logging.basicConfig(level=level, format="%(message)s",
                        handlers=[RichHandler(console=console, show_path=False, level=level)])


def fail(msg: str, code: int) -> None:
    from rich.markup import escape

    console.print(f"[bold red]error:[/] {escape(msg)}", soft_wrap=True)
    raise typer.Exit(code)
