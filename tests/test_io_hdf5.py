"""ResultsStore (results.h5): series, snapshots, events, restart truncation, kill safety."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from granulab.io import ResultsStore


def test_series_round_trip_and_layout(tmp_path):
    path = tmp_path / "results.h5"
    times = [0.0, 1e-3, 2e-3, 0.1 + 0.2]
    with ResultsStore(path, "w") as store:
        for i, t in enumerate(times):
            row = {"kinetic_energy": 0.5 * i ** 2 + 1e-17, "n_particles": 100 + i}
            if i >= 2:
                row["bed_height"] = 0.01 * i  # a column that appears later
            assert store.append_series("global", t, row) == i
        store.flush()
    with h5py.File(path, "r") as f:  # plain h5py sees the documented layout
        assert f["series/global/time"].maxshape == (None,)
        assert f["series/global/time"].chunks is not None
    with ResultsStore(path, "r") as store:
        s = store.read_series("global")
        assert list(s) == ["time", "kinetic_energy", "n_particles", "bed_height"]
        assert s["time"].tolist() == times
        assert s["kinetic_energy"].tolist() == [0.5 * i ** 2 + 1e-17 for i in range(4)]
        assert s["n_particles"].tolist() == [100.0, 101.0, 102.0, 103.0]
        assert np.isnan(s["bed_height"][:2]).all() and s["bed_height"][2:].tolist() == [0.02, 0.03]
        assert store.list_series() == ["global"]


def test_series_overlapping_time_replaces_rows(tmp_path):
    with ResultsStore(tmp_path / "r.h5", "w") as store:
        for t in (0.0, 1.0, 2.0, 3.0):
            store.append_series("s", t, {"a": t})
        store.append_series("s", 2.0, {"a": -2.0})
        s = store.read_series("s")
        assert s["time"].tolist() == [0.0, 1.0, 2.0] and s["a"].tolist() == [0.0, 1.0, -2.0]
        with pytest.raises(ValueError, match="'time' is reserved"):
            store.append_series("s", 5.0, {"time": 1.0})
        with pytest.raises(ValueError, match="finite"):
            store.append_series("s", float("nan"), {"a": 1.0})


def test_snapshots_and_events_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    x0, x1 = rng.normal(size=(10, 3)), rng.normal(size=(12, 3))
    ids = np.arange(12, dtype=np.int64)
    with ResultsStore(tmp_path / "r.h5", "w") as store:
        assert store.write_snapshot("particles", 0.5, {"x": x0, "id": ids[:10]}) == 0
        assert store.write_snapshot("particles", 1.0, {"x": x1, "id": ids},
                                    attrs={"step": 2000}) == 1
        store.append_events("collisions", {"time": np.array([0.1, 0.2]),
                                           "i": np.array([1, 2], np.int32),
                                           "impulse": np.array([[1.0, 2.0, 3.0], [4, 5, 6]])})
        n = store.append_events("collisions", {"time": [0.3], "i": [7], "impulse": [[7.0, 8, 9]]})
        assert n == 3
        store.append_events("collisions", {"time": np.zeros(0), "i": np.zeros(0, np.int32),
                                           "impulse": np.zeros((0, 3))})
        toml = 'name = "demo"\n[dem]\ndt = 1e-6\n'
        store.set_case_toml(toml)
        store.attrs["granulab_version"] = "0.1.0"
    with ResultsStore(tmp_path / "r.h5", "r") as store:
        assert store.list_snapshots("particles") == [(0, 0.5), (1, 1.0)]
        snap = store.read_snapshot("particles", -1)
        assert (snap.index, snap.time, snap.attrs) == (1, 1.0, {"step": 2000})
        assert snap.arrays["x"].tobytes() == x1.tobytes() and snap.arrays["id"].dtype == np.int64
        assert store.read_snapshot("particles", 0).arrays["x"].tobytes() == x0.tobytes()
        ev = store.read_events("collisions")
        assert ev["time"].tolist() == [0.1, 0.2, 0.3]
        assert ev["i"].dtype == np.int32 and ev["i"].tolist() == [1, 2, 7]
        assert ev["impulse"].tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
        assert store.case_toml == toml
        assert store.attrs["granulab_version"] == "0.1.0"
        with pytest.raises(KeyError, match="available: \\['particles'\\]"):
            store.list_snapshots("fluid")


def test_event_and_case_errors(tmp_path):
    with ResultsStore(tmp_path / "r.h5", "w") as store:
        store.append_events("e", {"time": [0.0], "id": [1]})
        with pytest.raises(ValueError, match="differ"):
            store.append_events("e", {"time": [0.0]})
        with pytest.raises(ValueError, match="different lengths"):
            store.append_events("e", {"time": [0.0, 1.0], "id": [1]})
        with pytest.raises(TypeError, match="cannot be stored"):
            store.append_events("e", {"time": [0.0], "id": [1.5]})
        big = "# " + "x" * 70_000 + "\n"  # beyond the 64 kB attribute limit -> dataset
        store.set_case_toml(big)
        assert store.case_toml == big
    with pytest.raises(ValueError, match="mode='q'"):
        ResultsStore(tmp_path / "r.h5", "q")


def test_truncate_after_for_restart(tmp_path):
    path = tmp_path / "r.h5"
    with ResultsStore(path, "w") as store:
        for k in range(6):  # output every 0.25 s
            t = 0.25 * k
            store.append_series("global", t, {"e": float(k)})
            store.write_snapshot("particles", t, {"x": np.full(3, float(k))})
        store.append_events("collisions", {"time": np.array([0.1, 0.9, 0.3, 1.2, 0.5]),
                                           "i": np.arange(5)})
        store.append_events("no_time", {"i": np.arange(3)})
        store.truncate_after(0.5)  # checkpoint at t = 0.5
    with ResultsStore(path, "a") as store:
        assert store.read_series("global")["time"].tolist() == [0.0, 0.25, 0.5]
        assert store.read_series("global")["e"].tolist() == [0.0, 1.0, 2.0]
        assert store.list_snapshots("particles") == [(0, 0.0), (1, 0.25), (2, 0.5)]
        ev = store.read_events("collisions")
        assert ev["time"].tolist() == [0.1, 0.3, 0.5] and ev["i"].tolist() == [0, 2, 4]
        assert store.read_events("no_time")["i"].tolist() == [0, 1, 2]
        # the resumed run continues: next indices follow on, no duplicates
        store.append_series("global", 0.75, {"e": 30.0})
        assert store.write_snapshot("particles", 0.75, {"x": np.zeros(3)}) == 3
        assert store.read_series("global")["e"].tolist() == [0.0, 1.0, 2.0, 30.0]


_KILLED_WRITER = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from granulab.io.hdf5 import ResultsStore
    store = ResultsStore(sys.argv[1], "w")
    store.set_case_toml("a = 1\\n")
    for k in range(5):
        store.append_series("global", 0.1 * k, {"e": k * 1.5})
    store.write_snapshot("particles", 0.4, {"x": np.arange(6.0)})
    store.flush()
    for k in range(5, 8):  # not flushed
        store.append_series("global", 0.1 * k, {"e": k * 1.5})
    os.kill(os.getpid(), signal.SIGKILL)
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_file_readable_after_kill_between_flushes(tmp_path):
    path = tmp_path / "results.h5"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(path)], env=env,
                          capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    with ResultsStore(path, "r") as store:
        s = store.read_series("global")
        assert len(s["time"]) >= 5 and len(s["time"]) == len(s["e"])
        assert s["time"][:5].tolist() == [0.1 * k for k in range(5)]
        assert s["e"][:5].tolist() == [0.0, 1.5, 3.0, 4.5, 6.0]
        assert store.read_snapshot("particles", 0).arrays["x"].tolist() == [0, 1, 2, 3, 4, 5]
        assert store.case_toml == "a = 1\n"
