"""Gas fields written to .vtr/.pvd and HDF5 read back exactly."""
from __future__ import annotations

import numpy as np

from granulab.backend import Backend
from granulab.cfd import GasModel, GasSolver, StaggeredGrid
from granulab.cfd.output import FluidWriter
from granulab.io import ResultsStore, read_pvd, read_vtr


def test_fluid_fields_round_trip(tmp_path):
    grid = StaggeredGrid((4, 3, 5), (0.01, 0.01, 0.01))
    solver = GasSolver(GasModel(grid), Backend("cpu", np, 1))
    solver.step(1e-4)
    with ResultsStore(tmp_path / "results.h5", "w") as store:
        w = FluidWriter(tmp_path, store)
        path = w.write(solver, 1e-4, 0)
        f = solver.fields()
        d = read_vtr(path)
        for k in ("pressure", "temperature", "eps_g"):
            np.testing.assert_array_equal(d.cell_data[k].reshape(f[k].shape, order="F"), f[k])
        snap = store.read_snapshot("fluid", 0)
        np.testing.assert_array_equal(snap.arrays["velocity"], f["velocity"])
    assert [e.time for e in read_pvd(tmp_path / "fluid.pvd")] == [1e-4]
