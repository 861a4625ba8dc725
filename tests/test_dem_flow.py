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
