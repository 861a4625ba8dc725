"""Conservation ledgers (granulab.ledger): the balance arithmetic, booking, restart, and the
run's liquid ledger with particles leaving through an outlet with their liquid."""
from __future__ import annotations

import numpy as np
import pytest

from granulab.io import ResultsStore
from granulab.ledger import INFLOW, OUTFLOW, Ledger, LedgerError
from granulab.simulation import Simulation

from spray_setup import place, spray_case


def test_ledger_balances_stocks_against_flows():
    held = {"a": 2.0, "b": 1.0}
    led = Ledger("water", "kg")
    led.add_stock("a", lambda: held["a"])
    led.add_stock("b", lambda: held["b"])
    led.add_flow("inlet", INFLOW)
    led.add_flow("exhaust", OUTFLOW)
    led.open()
    # an internal move (a -> b) changes nothing; 0.5 in and 0.25 out change the stocks by 0.25
    held["a"], held["b"] = 1.5, 1.5
    led.book("inlet", 0.5)
    led.book("exhaust", 0.25)
    held["b"] += 0.25
    row = led.row()
    assert row["in_inlet"] == 0.5 and row["out_exhaust"] == 0.25
    assert row["initial_a"] == 2.0 and row["stock_b"] == 1.75
    assert row["residual"] == pytest.approx(0.0, abs=1e-15)
    held["a"] += 1e-3  # an unbooked source shows up as the residual, relative to the largest amount
    row = led.row()
    assert row["residual"] == pytest.approx(1e-3, rel=1e-9)
    assert row["relative_residual"] == pytest.approx(1e-3 / 2.0, rel=1e-9)  # initial a = 2 kg


def test_ledger_restart_and_bad_accounts():
    led = Ledger("liquid", "kg")
    held = [1.0]
    led.add_stock("s", lambda: held[0])
    led.add_flow("in", INFLOW)
    led.open()
    led.book("in", 0.3)
    held[0] = 1.3
    saved = led.state_dict()
    again = Ledger("liquid", "kg")
    again.add_stock("s", lambda: held[0])
    again.add_flow("in", INFLOW)
    again.load_state_dict(saved)
    assert again.row() == led.row() and again.residual() == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(LedgerError, match="declared twice"):
        led.add_stock("s", lambda: 0.0)
    with pytest.raises(LedgerError, match="not a booked flow"):
        led.book("s", 1.0)
    with pytest.raises(LedgerError, match="INFLOW or OUTFLOW"):
        led.add_flow("x", 0)


OUTLET = """
[[outlets]]
name = "side"
region = { type = "box", lo = [-0.2, -0.2, -0.1], hi = [0.0, 0.2, 0.1] }
interval = 0.01
"""


def test_liquid_leaving_through_an_outlet_is_booked(tmp_path):
    # a zone spray wets a layer of particles; at t = 0.01 s and 0.02 s the outlet takes
    # the half with x < 0 away with its liquid: sprayed = held + outlets (+ no overspray)
    case = spray_case(tmp_path, n=49, end=0.03, model="zone", mdot=1e-3, out=0.01, extra=OUTLET)
    sim = Simulation(case, out_dir=tmp_path / "out", device="cpu")
    g = np.linspace(-0.05, 0.05, 7)
    xy = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    place(sim, np.c_[xy, np.zeros(49)], np.zeros((49, 3)))
    sim.run()
    led = sim.context.ledgers["liquid"]
    row = led.row()
    flow = sim.context.get("dem").flow
    assert sim.state.n < 49 and flow.removed["liquid"] > 0
    assert row["out_outlets"] == flow.removed["liquid"]
    assert row["in_sprayed"] == pytest.approx(1e-3 * 0.03, rel=1e-9)
    held = float(sim.state.liquid.sum())
    assert held + row["out_outlets"] + row["out_overspray"] == pytest.approx(row["in_sprayed"], rel=1e-12)
    assert row["relative_residual"] < 1e-12
    with ResultsStore(tmp_path / "out" / "results.h5", "r") as store:
        s = store.read_series("ledger_liquid")
    assert np.all(np.abs(s["relative_residual"]) < 1e-12) and s["out_outlets"][-1] == row["out_outlets"]
