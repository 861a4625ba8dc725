"""The ``ledgers`` subsystem: writes the run's conservation ledgers (:mod:`granulab.ledger`).

Other subsystems create ledgers through :meth:`RunContext.ledger` while they are built and
declare their stocks and flows; this one, last in the run order, opens them at the start
(initial stocks), appends one row per output to results.h5 series ``ledger_<name>``,
checkpoints the booked totals, and warns at the end of a run when a ledger does not close
to ``RESIDUAL_WARN`` relative (a process moved a quantity without booking it).
"""
from __future__ import annotations

import json
import logging
from typing import Any, Mapping

from .base import Outputs, RunContext, Subsystem, register_subsystem

log = logging.getLogger(__name__)

RESIDUAL_WARN = 1e-9  # relative; the ledgers close to round-off (module docstring)


@register_subsystem
class LedgersSubsystem(Subsystem):
    """Conservation ledgers of the run (module docstring)."""

    name = "ledgers"

    def __init__(self, ctx: RunContext):
        self.ledgers = ctx.ledgers

    @classmethod
    def build(cls, case, ctx):
        return cls(ctx) if ctx.ledgers else None

    def at_start(self) -> None:
        for led in self.ledgers.values():
            led.open()

    def at_output(self, out: Outputs, time: float, index: int) -> None:
        if out.store is None:
            return
        for name, led in self.ledgers.items():
            out.store.append_series(f"ledger_{name}", time, led.row())
        out.store.attrs["ledgers"] = json.dumps({n: led.describe() for n, led in self.ledgers.items()})

    def at_checkpoint(self):
        return {}, {"ledgers": {n: led.state_dict() for n, led in self.ledgers.items()}}

    def restore(self, arrays: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
        saved = meta.get("ledgers", {})
        for name, led in self.ledgers.items():
            if name in saved:
                led.load_state_dict(saved[name])
            else:  # a checkpoint from before the ledgers: balance from the restart on
                led.open()

    def at_end(self) -> None:
        for name, led in self.ledgers.items():
            row = led.row()
            if row["relative_residual"] > RESIDUAL_WARN:
                log.warning("ledger %s does not close: residual %.3e %s (%.2e relative)", name,
                            row["residual"], led.unit, row["relative_residual"])
