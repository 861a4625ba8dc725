"""Report figure of a thermal run (issue 14): particle, film and gas temperatures and the
size distribution (layering growth) over time.

Drawn from the ``dem`` series columns of the ``thermal`` subsystem's stats and the
results.h5 series ``size_distribution``; a run without ``[thermal]`` has neither and the
figure is left out.
"""
from __future__ import annotations

import numpy as np

from .figures import _COLOURS, FigureOut, _figure, render_png


def fig_thermal(results, series: dict) -> FigureOut | None:
    """Temperatures and size distribution over time (heat and mass transfer, growth)."""
    if "particle_temperature_mean" not in series:
        return None
    t = np.asarray(series["time"])
    out = FigureOut(
        "thermal", "Heat and mass transfer, drying and growth (000, 002)",
        "Top: mean particle temperature (with min and max), mean temperature of the wet films "
        "and mean gas temperature [K]. Bottom: particle diameter d10 / d50 / d90 [mm] from the "
        "results.h5 series size_distribution (layering growth, 000 dR_p/dt).")
    fig, axes = _figure(5.2, nrows=2, sharex=True)
    ax = axes[0, 0]
    ax.plot(t, series["particle_temperature_mean"], "-", color=_COLOURS[0], lw=1.4, label="particles")
    ax.fill_between(t, series["particle_temperature_min"], series["particle_temperature_max"],
                    color=_COLOURS[0], alpha=0.2, lw=0)
    wet = np.asarray(series.get("film_temperature_wet_mean", np.zeros_like(t)), float)
    if np.any(wet > 0):
        ax.plot(t, np.where(wet > 0, wet, np.nan), "--", color=_COLOURS[1], lw=1.2, label="wet films")
    if "gas_temperature_mean" in series:
        ax.plot(t, series["gas_temperature_mean"], "-", color=_COLOURS[2], lw=1.2, label="gas")
    ax.set_ylabel("T [K]")
    ax.legend(frameon=False, fontsize=8)
    ax = axes[1, 0]
    note = ""
    if "size_distribution" in results.series_names():
        sd = results.series_arrays("size_distribution")
        for k, c in enumerate(("d10", "d50", "d90")):
            ax.plot(sd["time"], 1e3 * np.asarray(sd[c]), "-", color=_COLOURS[k], lw=1.2, label=c)
        ax.legend(frameon=False, fontsize=8)
        if len(sd["time"]):
            note = (f"d50 {1e3 * sd['d50'][0]:.5g} -> {1e3 * sd['d50'][-1]:.5g} mm; "
                    f"evaporated {series['evaporated'][-1]:.3g} kg, layer {series['layer_mass'][-1]:.3g} kg.")
    ax.set_ylabel("d [mm]")
    axes[-1, 0].set_xlabel("time [s]")
    out.png = render_png(fig)
    out.note = note
    return out


THERMAL_FIGURES = (fig_thermal,)
