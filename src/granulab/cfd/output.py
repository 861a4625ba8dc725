"""Gas fields to the results directory: ``fluid/fluid_<k>.vtr`` in ``fluid.pvd`` (ParaView)
and ``/snapshots/fluid/<k>`` in results.h5 (velocity, pressure, eps_g, temperature,
humidity, open fraction, effective viscosity; cell-centred, SI).  Called by the run
loop at output intervals; the solver itself never does I/O (DESIGN.md principle 4)."""
from __future__ import annotations

from pathlib import Path

from ..io import PvdSeries, ResultsStore, write_vtr


class FluidWriter:
    """Writes :meth:`GasSolver.fields` snapshots; reopen with ``restart_time`` to resume."""

    def __init__(self, out_dir: str | Path, store: ResultsStore | None = None,
                 restart_time: float | None = None):
        self.dir = Path(out_dir)
        (self.dir / "fluid").mkdir(parents=True, exist_ok=True)
        self.store = store
        mode = "a" if restart_time is not None else "w"
        self.pvd = PvdSeries(self.dir / "fluid.pvd", mode=mode, restart_time=restart_time)

    def write(self, solver, time: float, index: int) -> Path:
        """One snapshot at ``time`` [s]; returns the .vtr path."""
        f = solver.fields()
        g = solver.grid
        path = self.dir / "fluid" / f"fluid_{index:06d}.vtr"
        write_vtr(path, g.edges(0), g.edges(1), g.edges(2), cell_data=f, time=time)
        self.pvd.add(time, path)
        if self.store is not None:
            self.store.write_snapshot("fluid", time, f)
        return path
