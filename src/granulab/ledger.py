"""Conservation ledgers: one per conserved quantity of a run (liquid, water, energy, ...).

A ledger balances what the system *holds* against what *crossed* its boundary:

    residual(t) = Σ_s S_s(t) - Σ_s S_s(t0) - (Σ_i I_i(t) - Σ_o O_o(t))

with ``S_s`` the stocks (liquid on the particles, in bridges, vapour in the gas, ...),
``I_i`` the cumulative inflows (sprayed, entering with the inlet air, ...) and ``O_o``
the cumulative outflows (overspray, outlet, leaving with the exhaust, ...) since ``t0``,
the start of the run.  Moves *inside* the system (film -> bridge, film -> vapour) change
two stocks by opposite amounts and are not booked.  ``residual`` is zero to round-off
when every process books what it moves; ``relative_residual`` divides it by the larger of
the stocks' and the flows' magnitudes.

Stocks and flows are callables (read when the ledger is evaluated, so nothing is copied
every step); a flow that is not kept as a running total elsewhere is booked with
:meth:`Ledger.book`.  A ledger is exactly restartable (:meth:`state_dict`: the initial
stocks and the booked totals; callable flows checkpoint with their owners).

Ledgers are created on first use by :meth:`granulab.subsystems.RunContext.ledger` and
written by the ``ledgers`` subsystem to results.h5 (series ``ledger_<name>``, one row per
output: every stock, flow, ``residual`` and ``relative_residual``).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Mapping

Reader = Callable[[], float]

INFLOW, OUTFLOW = 1, -1


class LedgerError(ValueError):
    """A ledger account is declared twice or booked under an unknown name."""


class Ledger:
    """The balance of one conserved quantity ``name`` [``unit``] (module docstring)."""

    def __init__(self, name: str, unit: str):
        self.name = name
        self.unit = unit
        self._stocks: dict[str, Reader] = {}
        self._flows: dict[str, tuple[int, Reader]] = {}
        self._booked: dict[str, float] = {}
        self._initial: dict[str, float] | None = None

    # --- declaring accounts ------------------------------------------------------------
    def _check_new(self, account: str) -> None:
        if account in self._stocks or account in self._flows:
            raise LedgerError(f"ledger {self.name!r}: account {account!r} declared twice")

    def add_stock(self, account: str, read: Reader) -> None:
        """A stock held inside the system; ``read()`` returns its amount now [unit]."""
        self._check_new(account)
        self._stocks[account] = read
        if self._initial is not None:  # declared after opening: it starts from its value now
            self._initial[account] = float(read())

    def add_flow(self, account: str, direction: int, read: Reader | None = None) -> None:
        """A cumulative flow across the boundary (``INFLOW`` or ``OUTFLOW``) since the
        start of the run; ``read()`` returns the total so far [unit].  Without ``read``
        the flow is a running total kept here and advanced by :meth:`book`."""
        if direction not in (INFLOW, OUTFLOW):
            raise LedgerError(f"ledger {self.name!r}: direction of {account!r} must be INFLOW or OUTFLOW")
        self._check_new(account)
        if read is None:
            self._booked.setdefault(account, 0.0)
            read = self._booked_reader(account)
        self._flows[account] = (direction, read)

    def _booked_reader(self, account: str) -> Reader:
        return lambda: self._booked[account]

    def book(self, account: str, amount: float) -> None:
        """Add ``amount`` [unit] to the booked flow ``account`` (declared with
        :meth:`add_flow` without a reader)."""
        if account not in self._booked:
            raise LedgerError(f"ledger {self.name!r}: {account!r} is not a booked flow; "
                              f"booked flows: {sorted(self._booked)}")
        self._booked[account] += float(amount)

    # --- evaluating ----------------------------------------------------------------------
    def open(self) -> None:
        """Record the initial stocks (the start of a fresh run)."""
        self._initial = {k: float(r()) for k, r in self._stocks.items()}

    def stocks(self) -> dict[str, float]:
        return {k: float(r()) for k, r in self._stocks.items()}

    def flows(self) -> dict[str, float]:
        """Cumulative flows, signed: inflows positive, outflows negative [unit]."""
        return {k: d * float(r()) for k, (d, r) in self._flows.items()}

    def row(self) -> dict[str, float]:
        """Every stock (``stock_<name>`` and its initial value ``initial_<name>``), every
        signed flow (``in_<name>`` / ``out_<name>``, outflows as positive totals), the
        ``residual`` [unit] and the ``relative_residual`` [-]."""
        if self._initial is None:
            self.open()
        s, f = self.stocks(), self.flows()
        s0 = self._initial
        held = sum(s.values()) - sum(s0.get(k, 0.0) for k in s)
        crossed = sum(f.values())
        scale = max([abs(v) for v in s.values()] + [abs(v) for v in s0.values()]
                    + [abs(v) for v in f.values()] + [0.0])
        res = held - crossed
        out: dict[str, float] = {}
        for k, v in s.items():
            out[f"stock_{k}"] = v
            out[f"initial_{k}"] = s0.get(k, 0.0)
        for k, v in f.items():
            out[("in_" if self._flows[k][0] == INFLOW else "out_") + k] = abs(v) if v else 0.0
        out["residual"] = res
        out["relative_residual"] = abs(res) / scale if scale > 0.0 and math.isfinite(scale) else 0.0
        return out

    def residual(self) -> float:
        return self.row()["residual"]

    # --- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"unit": self.unit, "initial": dict(self._initial or {}), "booked": dict(self._booked),
                "opened": self._initial is not None}

    def load_state_dict(self, d: Mapping[str, Any]) -> None:
        self._initial = dict(d["initial"]) if d.get("opened", True) else None
        for k, v in d["booked"].items():
            if k in self._booked:
                self._booked[k] = float(v)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "unit": self.unit, "stocks": sorted(self._stocks),
                "inflows": sorted(k for k, (d, _) in self._flows.items() if d == INFLOW),
                "outflows": sorted(k for k, (d, _) in self._flows.items() if d == OUTFLOW)}
