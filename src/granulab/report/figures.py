"""Figures of the HTML report, drawn from a :class:`granulab.Results` (matplotlib, Agg).

Each ``fig_*`` function returns a :class:`FigureOut`: a title, a caption, and either
the PNG bytes or a one-line ``note`` saying why the figure was skipped (e.g. a DEM-only
run has no gas).  Figures are made with :class:`matplotlib.figure.Figure` and the Agg
canvas directly -- never ``pyplot`` -- so building a report in a notebook or a
headless job leaves matplotlib's global backend and open figures alone.
"""
from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

__all__ = ["FIGURES", "FigureOut", "render_png"]

_DPI = 110
_WIDTH = 7.6  # inches
_COLOURS = ("#1f4e79", "#c55a11", "#548235", "#7030a0", "#bf9000")


@dataclass
class FigureOut:
    """One report figure: PNG bytes, or ``png=None`` and a ``note`` why it is skipped."""

    key: str
    title: str
    caption: str = ""
    png: bytes | None = None
    note: str = ""


def _figure(height: float, ncols: int = 1, nrows: int = 1, sharex: bool = False, width=_WIDTH):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    for ax in axes.flat:
        ax.grid(True, color="#d9d9d9", linewidth=0.6)
        ax.set_axisbelow(True)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
    return fig, axes


def render_png(fig) -> bytes:
    """PNG bytes of a matplotlib ``Figure`` (Agg canvas; no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, facecolor="white")
    return buf.getvalue()


def _mm(z: float) -> str:
    """z [m] in mm with one decimal, never '-0.0'."""
    return f"{round(z * 1e3, 1) + 0.0:.1f}"


def _column(series: dict, name: str) -> np.ndarray | None:
    a = series.get(name)
    if a is None or not np.any(np.isfinite(a)):
        return None
    return a


# --------------------------------------------------------------------------- figures
def fig_pressure_bed(results, series: dict) -> FigureOut:
    """Bed pressure drop [Pa] (with the buoyant bed weight per area) and bed height over time."""
    out = FigureOut("pressure_bed", "Pressure drop and bed height",
                    "Bed pressure drop: gas pressure difference between the lowest and the highest "
                    "cell layer minus the gas column's hydrostatic part. Bed height: highest "
                    "particle top, max(z + r).")
    t = series["time"]
    dp = _column(series, "bed_pressure_drop")
    h = _column(series, "bed_height")
    if dp is None and h is None:
        out.note = "No pressure drop or bed height in the series (no particles, no gas)."
        return out
    panels = [p for p in (("dp", dp), ("h", h)) if p[1] is not None]
    fig, axes = _figure(2.3 * len(panels) + 0.4, nrows=len(panels), sharex=True)
    for ax, (kind, y) in zip(axes[:, 0], panels):
        if kind == "dp":
            ax.plot(t, y, "-o", color=_COLOURS[0], ms=3, lw=1.4, label="bed pressure drop")
            w = results.bed_weight_per_area()
            if w is not None:
                ax.axhline(w, color=_COLOURS[1], ls="--", lw=1.2,
                           label=f"buoyant bed weight / area = {w:.4g} Pa")
            ax.set_ylabel("bed pressure drop [Pa]")
            ax.set_title("Bed pressure drop")
            ax.legend(frameon=False, fontsize=8, loc="best")
        else:
            ax.plot(t, y * 1e3, "-o", color=_COLOURS[2], ms=3, lw=1.4)
            ax.set_ylabel("bed height [mm]")
            ax.set_title("Bed height (highest particle top)")
    axes[-1, 0].set_xlabel("time [s]")
    out.png = render_png(fig)
    if dp is None:
        out.note = "No gas phase (DEM-only run): pressure drop not available; bed height only."
    return out


def fig_compartment_speeds(results, series: dict) -> FigureOut:
    """Mean particle speed |v| per horizontal compartment over time."""
    out = FigureOut("compartment_speeds", "Mean particle speed per compartment",
                    "Compartments: bottom / middle / top thirds of the particle-occupied height "
                    "(lowest particle bottom to highest particle top over all snapshots), fixed "
                    "in space; particles assigned by centre.")
    if not results.has_snapshots("particles"):
        out.note = "No particle snapshots in results.h5."
        return out
    comps = results.compartments()
    if not comps:
        out.note = "No particles in the snapshots: compartments undefined."
        return out
    t, speeds = results.compartment_speeds()
    fig, axes = _figure(3.2)
    ax = axes[0, 0]
    for k, c in enumerate(comps):
        ax.plot(t, speeds[c["name"]], "-o", ms=3, lw=1.4, color=_COLOURS[k % len(_COLOURS)],
                label=f"{c['name']} ({_mm(c['z_lo'])}–{_mm(c['z_hi'])} mm)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("mean particle speed |v| [m/s]")
    ax.set_title("Mean particle speed per compartment")
    ax.legend(frameon=False, fontsize=8, title="compartment (z range)", title_fontsize=8)
    out.png = render_png(fig)
    return out


def _mid_y(a: np.ndarray) -> np.ndarray:
    """The x-z plane through the middle of y of a (nx, ny, nz[, c]) array: the middle cell
    layer (odd ny) or the mean of the two layers beside the mid-plane (even ny)."""
    ny = a.shape[1]
    if ny % 2:
        return a[:, ny // 2]
    return 0.5 * (a[:, ny // 2 - 1] + a[:, ny // 2])


def fig_fluid_maps(results, series: dict) -> FigureOut:
    """Time-averaged solid fraction and gas velocity on the x-z mid-plane (second half)."""
    out = FigureOut("fluid_maps", "Time-averaged solid fraction and gas velocity",
                    "Vertical cut: the x–z plane through the middle of y. Averages over the "
                    "fluid snapshots of the second half of the run. Gas velocity: interstitial, "
                    "cell-centred; colour = in-plane speed, arrows = direction.")
    if results.case.gas is None:
        out.note = "No gas phase (DEM-only run): no fluid maps."
        return out
    if not results.has_snapshots("fluid"):
        out.note = "No fluid snapshots in results.h5 (output.vtk or gas.write_fields off)."
        return out
    t_from = results.default_t_from("fluid")
    idx = results.fluid_indices(t_from)
    solid = _mid_y(results.time_average_fluid("solid_fraction", t_from))
    vel = _mid_y(results.time_average_fluid("velocity", t_from))
    ex, _ey, ez = results.fluid_edges()
    times = results.times("fluid")
    ux, uz = vel[..., 0], vel[..., 2]
    speed = np.hypot(ux, uz)
    lx, lz = ex[-1] - ex[0], ez[-1] - ez[0]
    # two panels side by side, each with the domain's aspect ratio (plus colour bars)
    panel_w = 3.1
    height = float(np.clip(panel_w * lz / lx, 2.6, 7.5)) + 0.8
    fig, axes = _figure(height, ncols=2, width=2 * panel_w + 1.6)
    for ax in axes.flat:
        ax.grid(False)
    X, Z = ex * 1e3, ez * 1e3
    a0, a1 = axes[0]
    m0 = a0.pcolormesh(X, Z, solid.T, cmap="viridis", vmin=0.0,
                       vmax=max(0.65, float(np.nanmax(solid))), shading="flat")
    fig.colorbar(m0, ax=a0, label="solid fraction 1 − ε_g [-]", shrink=0.9)
    a0.set_title("Solid fraction")
    m1 = a1.pcolormesh(X, Z, speed.T, cmap="magma", shading="flat")
    fig.colorbar(m1, ax=a1, label="gas speed |(u_x, u_z)| [m/s]", shrink=0.9)
    xc, zc = 0.5 * (X[1:] + X[:-1]), 0.5 * (Z[1:] + Z[:-1])
    sx, sz = max(1, len(xc) // 16), max(1, len(zc) // 24)
    XC, ZC = np.meshgrid(xc[::sx], zc[::sz], indexing="ij")
    U, W = ux[::sx, ::sz], uz[::sx, ::sz]
    norm = np.hypot(U, W)
    with np.errstate(invalid="ignore", divide="ignore"):
        a1.quiver(XC, ZC, np.where(norm > 0, U / norm, 0), np.where(norm > 0, W / norm, 0),
                  color="white", alpha=0.85, pivot="mid", scale=22, width=0.007)
    a1.set_title("Gas velocity")
    for ax in (a0, a1):
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("z [mm]")
    fig.suptitle(f"Mean over {len(idx)} snapshots, t = {times[idx[0]]:.4g}–{times[idx[-1]]:.4g} s",
                 fontsize=9)
    out.png = render_png(fig)
    return out


def fig_velocity_distribution(results, series: dict) -> FigureOut:
    """Histograms of particle speed |v| and vertical velocity v_z (second half)."""
    out = FigureOut("velocity_distribution", "Particle velocity distribution",
                    "All particles of the particle snapshots of the second half of the run, "
                    "pooled; probability density.")
    if not results.has_snapshots("particles"):
        out.note = "No particle snapshots in results.h5."
        return out
    times = results.times("particles")
    t_from = results.default_t_from("particles")
    chosen = [k for k, t in enumerate(times) if t >= t_from - 1e-12]
    vs = [results.particles(k)["v"] for k in chosen]
    v = np.concatenate(vs) if vs else np.zeros((0, 3))
    if not len(v):
        out.note = "No particles in the snapshots of the second half."
        return out
    speed, vz = np.linalg.norm(v, axis=1), v[:, 2]
    fig, axes = _figure(3.0, ncols=2)
    a0, a1 = axes[0]
    bins = min(60, max(10, int(np.sqrt(len(v)))))
    a0.hist(speed, bins=bins, density=True, color=_COLOURS[0], alpha=0.85)
    a0.axvline(float(np.mean(speed)), color=_COLOURS[1], ls="--", lw=1.2,
               label=f"mean {np.mean(speed):.3g} m/s")
    a0.set_xlabel("particle speed |v| [m/s]")
    a0.set_ylabel("probability density [s/m]")
    a0.set_title("Speed |v|")
    a0.legend(frameon=False, fontsize=8)
    a1.hist(vz, bins=bins, density=True, color=_COLOURS[2], alpha=0.85)
    a1.axvline(0.0, color="#404040", lw=0.8)
    a1.set_xlabel("vertical velocity v_z [m/s]")
    a1.set_ylabel("probability density [s/m]")
    a1.set_title("Vertical velocity v_z")
    fig.suptitle(f"{len(v)} samples from {len(chosen)} snapshots, "
                 f"t = {times[chosen[0]]:.4g}–{times[chosen[-1]]:.4g} s", fontsize=9)
    out.png = render_png(fig)
    return out


def fig_energy_contacts(results, series: dict) -> FigureOut:
    """Total kinetic energy and the number of contacts over time."""
    out = FigureOut("energy_contacts", "Kinetic energy and contacts",
                    "Kinetic energy: translational + rotational of all particles. Contacts: "
                    "touching particle pairs at the output time.")
    t = series["time"]
    ke, nc = _column(series, "kinetic_energy"), _column(series, "contacts")
    if ke is None and nc is None:
        out.note = "No kinetic energy or contacts in the series (no particles)."
        return out
    panels = [p for p in (("ke", ke), ("nc", nc)) if p[1] is not None]
    fig, axes = _figure(2.3 * len(panels) + 0.4, nrows=len(panels), sharex=True)
    for ax, (kind, y) in zip(axes[:, 0], panels):
        if kind == "ke":
            ax.plot(t, y, "-o", color=_COLOURS[3], ms=3, lw=1.4)
            ax.set_ylabel("kinetic energy [J]")
            ax.set_title("Kinetic energy of the particles")
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        else:
            ax.plot(t, y, "-o", color=_COLOURS[4], ms=3, lw=1.4)
            ax.set_ylabel("contacts [pairs]")
            ax.set_title("Contacts (touching particle pairs)")
    axes[-1, 0].set_xlabel("time [s]")
    out.png = render_png(fig)
    return out


#: The report's figures, in order.
FIGURES = (fig_pressure_bed, fig_compartment_speeds, fig_fluid_maps,
           fig_velocity_distribution, fig_energy_contacts)
