"""Report figures of a run with liquid bridges (seed 001): bridges over time and a particle
snapshot coloured by the liquid each particle holds.

Drawn from the ``dem`` series columns of the ``wet`` subsystem and the last ``particles``
snapshot (``liquid``, ``bridge_liquid``); a dry run has neither and the figures are left out.
"""
from __future__ import annotations

import numpy as np

from ..analysis.wet import liquid_snapshot
from .figures import _COLOURS, FigureOut, _figure, render_png


def fig_wet_bridges(results, series: dict) -> FigureOut | None:
    """Liquid bridges over time: intact bridges and cumulative formations."""
    if "bridges_formed_pp" not in series:
        return None
    t = np.asarray(series["time"])
    out = FigureOut("wet_bridges", "Liquid bridges (seed 001 section 2.2.2)",
                    "Top: bridges intact at each output, particle-particle and particle-wall. "
                    "Bottom: cumulative bridge formations (= wet contacts, from the touch of the "
                    "liquid layers to the rupture, 001 table 5).")
    fig, axes = _figure(5.0, nrows=2, sharex=True)
    for k, (kind, label) in enumerate((("pp", "particle-particle"), ("pw", "particle-wall"))):
        axes[0, 0].plot(t, series[f"bridges_{kind}"], "-o", ms=3, color=_COLOURS[k], label=label)
        axes[1, 0].plot(t, series[f"bridges_formed_{kind}"], "-", color=_COLOURS[k], label=label)
    axes[0, 0].set_ylabel("bridges")
    axes[0, 0].legend(frameon=False, fontsize=8)
    axes[1, 0].set_ylabel("formed (cumulative)")
    axes[1, 0].set_xlabel("time [s]")
    out.png = render_png(fig)
    return out


def fig_wet_snapshot(results, series: dict) -> FigureOut | None:
    """Particles of the last snapshot coloured by their liquid (film + bridge shares)."""
    if "bridges_formed_pp" not in series or not results.has_snapshots("particles"):
        return None
    k = len(results.times("particles")) - 1
    snap = results.particles(k)
    if "liquid" not in snap:
        return None
    s = liquid_snapshot(snap["x"], snap["liquid"], snap.get("bridge_liquid"))
    out = FigureOut("wet_snapshot", "Particles coloured by liquid",
                    f"Last snapshot (t = {results.times('particles')[k]:.4g} s), side view (x, z): "
                    "each particle's liquid [kg], its film plus its share of its bridges.")
    fig, axes = _figure(4.6)
    ax = axes[0, 0]
    sc = ax.scatter(s["x"][:, 0], s["x"][:, 2], c=s["liquid"], s=6, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="liquid [kg]")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    out.png = render_png(fig)
    return out


WET_FIGURES = (fig_wet_bridges, fig_wet_snapshot)
