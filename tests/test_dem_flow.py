"""Pouring and outlets: particle bookkeeping is exact and contact history survives."""
from __future__ import annotations

import numpy as np

from granulab.cli import CASES_DIR
from granulab.config import load_case
from granulab.simulation import Simulation


def test_pour_and_outlet_bookkeeping(tmp_path):
    case = load_case(CASES_DIR / "dem" / "hopper_pour.toml")
    case.pour[0].rate = 20000.0           # many particles quickly
    case.pour[0].interval = 2e-4
    case.run.output_interval = 2e-3
    case.run.checkpoint_interval = 1e-2
    sim = Simulation(case, out_dir=tmp_path / "o", device="cpu")
    sim.run(until=0.02)
    c = sim.flow.counters()
    st = sim.state
    # exact bookkeeping: particles = inserted - removed, ids unique
    assert c["inserted[feed]"] > 100
    assert st.n == c["inserted[feed]"] - c["removed[discharge]"]
    pid = np.asarray(st.pid)
    assert len(np.unique(pid)) == st.n
    # scheduled count is exact: floor(rate * t), minus what is still in the backlog
    ins = sim.flow.pours[0][1]
    assert ins.n_inserted + ins.backlog == int(np.floor(20000.0 * 0.02 + 1e-9))
    assert np.all(np.isfinite(np.asarray(st.x)))
    # the bed starts empty: stats.csv's header still names every column of the later rows
    # (it was the first row's "time,particles" only, the DEM's other columns unnamed)
    from granulab.results import _read_stats_csv

    rows = [ln.split(",") for ln in (tmp_path / "o" / "stats.csv").read_text().splitlines()]
    assert {len(r) for r in rows} == {len(rows[0])}
    assert {"inserted[feed]", "removed[discharge]", "kinetic_energy"} <= set(rows[0])
    cols = _read_stats_csv(tmp_path / "o" / "stats.csv")
    assert cols["particles"][0] == 0.0 and np.isnan(cols["kinetic_energy"][0])
    assert cols["particles"][-1] == st.n == cols["inserted[feed]"][-1] - cols["removed[discharge]"][-1]


def test_stats_csv_columns_are_the_union_in_order_of_appearance():
    from granulab.simulation import _stats_csv_with_row

    text = _stats_csv_with_row("", {"time": 0.0, "particles": 0.0})
    text = _stats_csv_with_row(text, {"time": 0.1, "particles": 2.0, "ke": 0.5})
    text = _stats_csv_with_row(text, {"time": 0.2, "ke": 0.25, "particles": 1.0})
    assert text.splitlines() == ["time,particles,ke", "0,0,", "0.1,2,0.5", "0.2,1,0.25"]
    # unchanged columns: the earlier text is kept byte for byte, one row appended
    assert _stats_csv_with_row(text, {"time": 0.3}).startswith(text)
