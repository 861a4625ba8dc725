"""Exceptions shared across granulab, and the exit codes the CLI maps them to.

* :class:`CaseError` (and subclasses: bad input) -> exit code 2, nothing written;
* :class:`SimulationDiverged` (NaN, particles leaving the domain) -> exit code 3, the
  last checkpoint is kept and the diagnosis is logged.
"""
from __future__ import annotations


class CaseError(ValueError):
    """Invalid input: names the file, the key, the value and what is allowed."""

    def __init__(self, message: str, *, key: str | None = None, file: str | None = None):
        self.key = key
        self.file = file
        where = ""
        if file:
            where += f"{file}: "
        if key:
            where += f"[{key}] "
        super().__init__(where + message)


class TimeStepTooLarge(CaseError):
    """dt exceeds what the contact stiffness allows (message carries the numbers)."""


class SimulationDiverged(RuntimeError):
    """The run blew up; the message is the diagnosis."""


EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130
