"""Report figures of the spray zone and the compartments (issue 6), drawn from
:meth:`granulab.Results.analysis`.  A figure that does not apply to the run (no
``[spray]``, no compartments, not axisymmetric, no droplets) returns None and is left
out of the report; one that applies but has no data yet returns a note."""
from __future__ import annotations

import numpy as np

from ..analysis.run_analysis import load_or_analyze
from .figures import _COLOURS, FigureOut, _figure, render_png


def _has_spray(results) -> bool:
    try:
        return results.case.spray is not None
    except Exception:  # noqa: BLE001
        return False


def _analysis(results) -> dict:
    try:
        return load_or_analyze(results)
    except Exception:  # noqa: BLE001 - figures fall back to a note
        return {}


def fig_spray_rtd(results, series: dict) -> FigureOut | None:
    """Spray-zone residence time distribution with its Weibull fit, and crossing lengths."""
    out = FigureOut("spray_rtd", "Spray-zone residence times and crossing lengths",
                    "Number density q0 of the residence time per pass τ_α with the Weibull fit "
                    "(004 eq (18), maximum likelihood) and of the crossing length l_α = |x_out − x_in| "
                    "(004 Figs 9-10). Entry and exit are located exactly on each DEM step's path.")
    if not _has_spray(results):
        return None
    z = _analysis(results).get("spray_zone") or {}
    if not z.get("n_passes"):
        out.note = ("No completed spray-zone pass yet (no [spray] zone in the case, or no particle "
                    "crossed it in the simulated time).")
        return out
    fig, axes = _figure(3.0, ncols=2)
    a0, a1 = axes[0]
    tau = z["tau_distribution"]
    w = np.diff(tau["centres"]).mean() if len(tau["centres"]) > 1 else 1.0
    a0.bar(np.asarray(tau["centres"]) * 1e3, np.asarray(tau["q0"]) / 1e3, width=w * 1e3 * 0.9,
           color=_COLOURS[0], alpha=0.8, label=f"{z['n_passes']} passes")
    if "weibull_curve" in z:
        wc = z["weibull_curve"]
        a0.plot(np.asarray(wc["t"]) * 1e3, np.asarray(wc["pdf"]) / 1e3, color=_COLOURS[1], lw=1.6,
                label=f"Weibull a = {z['weibull_a']:.3g} s, b = {z['weibull_b']:.3g}")
    a0.set_xlabel("residence time per pass τ_α [ms]")
    a0.set_ylabel("q0 [1/ms]")
    a0.set_title(f"mean τ_α = {z['tau_alpha_mean'] * 1e3:.3g} ms")
    a0.legend(frameon=False, fontsize=8)
    ld = z["l_distribution"]
    wl = np.diff(ld["centres"]).mean() if len(ld["centres"]) > 1 else 1.0
    a1.bar(np.asarray(ld["centres"]) * 1e3, np.asarray(ld["q0"]) / 1e3, width=wl * 1e3 * 0.9,
           color=_COLOURS[2], alpha=0.8)
    a1.set_xlabel("crossing length l_α [mm]")
    a1.set_ylabel("q0 [1/mm]")
    a1.set_title(f"mean l_α = {z['l_alpha_mean'] * 1e3:.3g} mm")
    out.png = render_png(fig)
    return out


def fig_accumulated_residence(results, series: dict) -> FigureOut | None:
    """Accumulated spray-zone time per particle over the run (passive scalar, seed 002)."""
    out = FigureOut("accumulated_residence", "Accumulated spray-zone time",
                    "Each particle's total time in the spray zone so far (the passive scalar of "
                    "002 §3.2.5, Figs 4.11-4.12): mean and coefficient of variation over the "
                    "particles, and the fraction of particles that never entered the zone.")
    if not _has_spray(results):
        return None
    acc = _analysis(results).get("accumulated") or {}
    if not acc.get("times"):
        out.note = "No spray zone in the case (no accumulated residence times in the snapshots)."
        return out
    t = np.asarray(acc["times"])
    f = lambda k: np.array([np.nan if v is None else v for v in acc[k]], dtype=float)  # noqa: E731
    fig, axes = _figure(3.0, ncols=2)
    a0, a1 = axes[0]
    a0.plot(t, f("mean") * 1e3, "-", color=_COLOURS[0], lw=1.5, label="mean")
    a0.set_xlabel("time [s]")
    a0.set_ylabel("accumulated zone time [ms]")
    a0b = a0.twinx()
    a0b.plot(t, f("cov"), "--", color=_COLOURS[1], lw=1.2, label="CoV")
    a0b.set_ylabel("coefficient of variation [-]")
    a0.set_title("Mean (solid) and CoV (dashed)")
    a1.plot(t, f("fraction_never_entered"), "-", color=_COLOURS[3], lw=1.5)
    a1.set_ylim(-0.02, 1.02)
    a1.set_xlabel("time [s]")
    a1.set_ylabel("fraction never in the zone [-]")
    a1.set_title("Particles not yet sprayed")
    out.png = render_png(fig)
    return out


def fig_compartments(results, series: dict) -> FigureOut | None:
    """Compartment particle transfers and collision frequencies (seed 002 §4.1.3, Fig. 4.9)."""
    out = FigureOut("compartments", "Compartments: transfers and collision frequency",
                    "Particles moving between compartments per second (sampled every "
                    "analysis.sample_interval) and the collision frequency f = collisions / "
                    "(N_c² Δt) of each compartment (002 §4.1.3).")
    comp = _analysis(results).get("compartments")
    if not comp:
        return None
    names = comp["names"]
    occupied = [k for k, n in enumerate(names) if (comp["compartments"][n].get("mean_particles") or 0) > 0]
    if not occupied:
        out.note = "No particle sampled in any compartment yet."
        return out
    tr = np.asarray(comp["transfers_per_s"], dtype=float)
    fig, axes = _figure(3.0, ncols=2)
    a0, a1 = axes[0]
    labels, vals = [], []
    for i in range(len(names)):
        for j in range(len(names)):
            if i != j and tr[i, j] > 0:
                labels.append(f"{names[i]}→{names[j]}")
                vals.append(tr[i, j])
    if vals:
        a0.barh(labels, vals, color=_COLOURS[0])
    else:
        a0.text(0.5, 0.5, "no transfers", ha="center", va="center", transform=a0.transAxes)
    a0.set_xlabel("particles per second [1/s]")
    a0.set_title("Transfers between compartments")
    fk = [comp["compartments"][names[k]].get("collision_frequency") for k in occupied]
    a1.bar([names[k] for k in occupied], [np.nan if v is None else v for v in fk], color=_COLOURS[2])
    a1.set_ylabel("collision frequency [1/s]")
    if any(v is not None and v > 0 for v in fk):  # a log axis needs a positive value
        a1.set_yscale("log")
    a1.set_title("Collision frequency (002 §4.1.3)")
    out.png = render_png(fig)
    return out



def fig_collision_velocities(results, series: dict) -> FigureOut | None:
    """Distribution of the particle-particle impact speeds per compartment and in the spray zone."""
    out = FigureOut("collision_velocities", "Collision velocities",
                    "Normal approach speed of the particle-particle collisions of the run, counted "
                    "by the contact kernels in log bins (seed 001 Fig. 9 uses the same quantity), "
                    "per compartment and inside / outside the spray zone; fraction of collisions.")
    data = _analysis(results)
    groups = []
    comp = data.get("compartments")
    if comp:
        edges = np.asarray(comp["impact_speed_edges"])
        for n in comp["names"]:
            groups.append((n, np.asarray(comp["compartments"][n].get("impact_speed_counts", []))))
    io = (data.get("spray_zone") or {}).get("inside_outside")
    if io:
        edges = np.asarray(io["impact_speed_edges"])
        groups.append(("in spray zone", np.asarray(io["inside"].get("impact_speed_counts", []))))
    if not comp and not io:
        return None
    groups = [(n, c) for n, c in groups if c.size and c.sum() > 0]
    if not groups:
        out.note = "No collisions sampled in compartments or the spray zone."
        return out
    fig, axes = _figure(3.0)
    ax = axes[0, 0]
    centres = np.sqrt(edges[1:] * edges[:-1])
    for k, (n, c) in enumerate(groups):
        ax.step(centres, c / c.sum(), where="mid", color=_COLOURS[k % len(_COLOURS)], lw=1.5,
                label=f"{n} ({c.sum():.3g} collisions)")
    ax.set_xscale("log")
    ax.set_xlabel("impact normal speed [m/s]")
    ax.set_ylabel("fraction of collisions [-]")
    ax.legend(frameon=False, fontsize=8)
    out.png = render_png(fig)
    return out


def fig_poloidal_maps(results, series: dict) -> FigureOut | None:
    """Time-averaged poloidal maps of solid fraction and velocities (seed 001 Figs 3, 5-7)."""
    out = FigureOut("poloidal_maps", "Poloidal maps (r–z ring cells)",
                    "Time average over the particle snapshots of the second half, ring cells about "
                    "the vessel axis: solid fraction, tangential velocity u_θ and the poloidal "
                    "velocity (u_r, u_z) as arrows. PRN: revolutions about the axis per second; "
                    "RMP: radial share of the in-plane motion (seed 001 Table 4).")
    flow = _analysis(results).get("flow")
    if not flow:
        return None  # not an axisymmetric apparatus, or too few snapshots
    m = flow["maps"]
    f = lambda k: np.array([[np.nan if v is None else v for v in row] for row in m[k]], dtype=float)  # noqa: E731
    re, ze = np.asarray(flow["r_edges"]) * 1e3, np.asarray(flow["z_edges"]) * 1e3
    fig, axes = _figure(3.6, ncols=2)
    for ax in axes.flat:
        ax.grid(False)
    a0, a1 = axes[0]
    p0 = a0.pcolormesh(re, ze, f("solid_fraction").T, cmap="viridis", shading="flat")
    fig.colorbar(p0, ax=a0, label="solid fraction [-]")
    p1 = a1.pcolormesh(re, ze, f("u_theta").T, cmap="coolwarm", shading="flat")
    fig.colorbar(p1, ax=a1, label="u_θ [m/s]")
    rc, zc = 0.5 * (re[1:] + re[:-1]), 0.5 * (ze[1:] + ze[:-1])
    R, Z = np.meshgrid(rc, zc, indexing="ij")
    a1.quiver(R, Z, np.nan_to_num(f("u_r")), np.nan_to_num(f("u_z")), color="k", alpha=0.7)
    for ax in (a0, a1):
        ax.set_xlabel("r [mm]")
        ax.set_ylabel("z [mm]")
    title = f"{flow['snapshots']} snapshots from t = {flow['t_from']:.3g} s"
    if flow.get("PRN") is not None:
        title += f"; PRN = {flow['PRN']:.3g} 1/s, RMP = {100 * flow['RMP']:.3g} %"
    fig.suptitle(title, fontsize=9)
    out.png = render_png(fig)
    return out


def fig_droplets(results, series: dict) -> FigureOut | None:
    """Droplet existence-time distribution and overspray (seed 004 Fig. 12)."""
    out = FigureOut("droplets", "Droplet existence times",
                    "Cumulative number distribution Q0 of the existence time (creation to removal) "
                    "of the removed droplets, by fate; overspray = sprayed droplets that did not "
                    "wet a particle (004 §3).")
    if not _has_spray(results) or results.case.spray.model != "droplets":
        return None
    dr = _analysis(results).get("droplets")
    if not dr or not dr.get("existence_time_cdf"):
        out.note = "No droplets (spray.model is not 'droplets', or none was removed yet)."
        return out
    cdf = dr["existence_time_cdf"]
    fig, axes = _figure(3.0)
    ax = axes[0, 0]
    ax.plot(np.asarray(cdf["t"]) * 1e3, cdf["Q0"], color=_COLOURS[0], lw=1.6)
    ax.set_xlabel("droplet existence time [ms]")
    ax.set_ylabel("Q0 [-]")
    ratio = dr.get("overspray_ratio")  # None in analysis.json when nothing was sprayed yet
    ax.set_title(f"overspray ratio {'n/a' if ratio is None else format(ratio, '.3g')}; "
                 f"{dr['on_particles']} on particles, {dr['on_walls']} on walls, {dr['lost']} lost",
                 fontsize=9)
    out.png = render_png(fig)
    return out


SPRAY_FIGURES = (fig_spray_rtd, fig_accumulated_residence, fig_compartments,
                 fig_collision_velocities, fig_poloidal_maps, fig_droplets)
