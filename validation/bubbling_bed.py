"""Pseudo-2D bubbling bed (issue 4 validation): solid-fraction maps and bubble count.

Reads the results directory of ``cases/fluidisation/bubbling_pseudo2d.toml`` (runs it
when no directory is given) and, for each particle snapshot, bins the particle volume
into square bins of ``BIN`` x full depth to get the solid fraction phi_s on the x-z
plane.  A bubble is a 4-connected set of at least 4 bins with phi_s < 0.15 that lies
below the bed surface (the height under which 95 % of the particles are) and does not
touch it.  Writes ``bubbling_maps.png`` (one panel per selected time) into the results
directory, prints ASCII maps of the selected times and one JSON line: bubbles per
snapshot, bed height, time per simulated second (from log.txt).

    python validation/bubbling_bed.py [RESULTS_DIR] [--times 0.2 0.4 ...]
"""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
from scipy import ndimage

from case_variant import add_numerics_options, run_variant
from granulab.config import load_case
from granulab.io import ResultsStore

BIN = 2.0e-3  # m
LEVELS = " .:-=+*#%@"


def solid_fraction_map(snap, lo, hi):
    """(nx, nz) solid fraction on the x-z plane (bins BIN x BIN x depth)."""
    x = snap.arrays["x"]
    r = snap.arrays["radius"]
    nx = int(round((hi[0] - lo[0]) / BIN))
    nz = int(round((hi[2] - lo[2]) / BIN))
    h, _, _ = np.histogram2d(x[:, 0], x[:, 2], bins=[nx, nz],
                             range=[[lo[0], hi[0]], [lo[2], hi[2]]],
                             weights=4.0 / 3.0 * np.pi * r ** 3)
    return h / (BIN * BIN * (hi[1] - lo[1]))


def bubbles(phi, z_edges, x):
    z_bed = np.quantile(x[:, 2], 0.95)
    below = z_edges[1:] < z_bed - 2 * BIN
    void = (phi < 0.15) & below[None, :]
    lab, n = ndimage.label(void)
    sizes = ndimage.sum(void, lab, index=np.arange(1, n + 1)) if n else np.array([])
    return int(np.sum(sizes >= 4)), float(z_bed)


def ascii_map(phi, z_max_bin):
    rows = []
    for k in range(z_max_bin - 1, -1, -1):
        rows.append("|" + "".join(LEVELS[min(int(v / 0.065), 9)] for v in phi[:, k]) + "|")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("results", nargs="?")
    ap.add_argument("--times", nargs="*", type=float, default=[0.2, 0.4, 0.6, 0.8, 1.0])
    add_numerics_options(ap)
    a = ap.parse_args()
    out = Path(a.results) if a.results else run_variant("fluidisation/bubbling_pseudo2d.toml",
                                                        "validation-bubbling", a)
    case = load_case(out / "case.toml")
    lo, hi = np.array(case.domain.lo), np.array(case.domain.hi)
    z_edges = np.linspace(lo[2], hi[2], int(round((hi[2] - lo[2]) / BIN)) + 1)
    counts, heights, maps = [], [], {}
    with ResultsStore(out / "results.h5", mode="r") as st:
        for idx, t in st.list_snapshots("particles"):
            snap = st.read_snapshot("particles", idx)
            phi = solid_fraction_map(snap, lo, hi)
            n_b, z_bed = bubbles(phi, z_edges, snap.arrays["x"])
            counts.append((round(t, 4), n_b))
            heights.append(z_bed)
            for want in a.times:
                if abs(t - want) < 1e-6:
                    maps[want] = phi
    for t, phi in maps.items():
        print(f"t = {t:.2f} s  solid fraction (x across, z up; ' ' < 0.065 ... '@' > 0.58)")
        print(ascii_map(phi, int(0.6 * len(z_edges))))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, len(maps), figsize=(2.2 * len(maps), 4.6), sharey=True)
        for ax, (t, phi) in zip(np.atleast_1d(axes), maps.items()):
            im = ax.imshow(phi.T, origin="lower", extent=[lo[0] * 1e3, hi[0] * 1e3, lo[2] * 1e3, hi[2] * 1e3],
                           vmin=0, vmax=0.6, cmap="viridis")
            ax.set_title(f"t = {t:.2f} s")
            ax.set_xlabel("x [mm]")
        np.atleast_1d(axes)[0].set_ylabel("z [mm]")
        fig.colorbar(im, ax=axes, label="solid fraction [-]", shrink=0.8)
        fig.savefig(out / "bubbling_maps.png", dpi=110)
    except ImportError:  # pragma: no cover
        pass
    log = (out / "log.txt").read_text() if (out / "log.txt").exists() else ""
    m = re.findall(r"wall ([0-9.]+) s", log)
    late = [c for t, c in counts if t >= 0.2]
    print(json.dumps({"snapshots": len(counts), "bubbles_per_snapshot_after_0.2s": float(np.mean(late)) if late else 0.0,
                      "snapshots_with_bubbles_after_0.2s": int(sum(c > 0 for c in late)),
                      "bubble_counts": counts, "bed_height_mean_m": float(np.mean(heights[len(heights) // 2:])),
                      "log_wall_s": m[-1] if m else None}))


if __name__ == "__main__":
    main()
