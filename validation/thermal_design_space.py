"""Seed 002's thermal design space (table 3.4: 80 / 110 / 130 m^3/h x 30 / 50 °C) on the
thermal GPCG-1 case, run as a study (granulab.study on a dask LocalCluster) for a short
simulated time, with the mean particle temperature of the bottom and top compartments
(below / above the end of the spray zone, 002 §4) beside seed 002 figs 4.4-4.6.

    python validation/thermal_design_space.py [--time 0.005] [--out results/gpcg1_ds]
                                              [--workers 2]

Prints one line per run (compartment temperatures at the end, their rise per second, the
energy and water ledgers' relative residuals, wall seconds per simulated second), the
50 °C / 30 °C ratio of the bottom compartment's heating rate at each flow, and a final JSON
line.  Seed 002 reports over 10 s: a rise of 1.5-2 % at 30 °C and 4.3-5.6 % at 50 °C,
heating about 3x faster at 50 °C, the top compartment slightly slower than the bottom.
"""
from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from granulab.results import Results
from granulab.study import run_study

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from thermal_gpcg1 import compartment_means  # noqa: E402

CASES = HERE.parents[0] / "src" / "granulab" / "cases"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", type=float, default=0.005, help="simulated time per run [s]")
    ap.add_argument("--out", default="results/gpcg1_design_space_short")
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args()
    study = tomllib.loads((CASES / "studies" / "gpcg1_design_space.toml").read_text())
    study["base"] = str(CASES / "top_spray" / "gpcg1_thermal.toml")
    study["common"].update({"run.end_time": a.time, "run.output_interval": a.time / 5,
                            "run.checkpoint_interval": a.time, "output.vtk": False,
                            "output.report": False})
    res = run_study(study, out=a.out, workers=a.workers)
    z_cut = 0.25 - 0.145  # nozzle height - spray length of gpcg1_thermal: end of the spray zone
    rows = []
    for run in res.runs:
        r = Results(Path(a.out) / "runs" / run["id"])
        comp = compartment_means(r, z_cut)
        t, tb, tt = comp[-1][0], comp[-1][1], comp[-1][2]
        t0b, t0t = comp[0][1], comp[0][2]
        en, wa = r.series_arrays("ledger_energy"), r.series_arrays("ledger_water")
        ov = run["overrides"]
        rows.append({"mass_flow": ov["apparatus.params.mass_flow"],
                     "T_in": ov["apparatus.params.inlet_temperature"], "t": t,
                     "T_bottom": tb, "T_top": tt, "dTdt_bottom": (tb - t0b) / t, "dTdt_top": (tt - t0t) / t,
                     "rise_bottom_pct": 100 * (tb - t0b) / t0b, "rise_top_pct": 100 * (tt - t0t) / t0t,
                     "energy_rel_residual": float(np.max(np.abs(en["relative_residual"]))),
                     "water_rel_residual": float(np.max(np.abs(wa["relative_residual"]))),
                     "wall_per_simulated_s": (run.get("wall_time") or float("nan")) / a.time})
    print("# mdot [kg/s]  T_in [K] | T_bot [K]  T_top [K] at t | dT/dt bottom, top [K/s] | "
          "rise bottom, top [%] | ledger residuals E, W | wall s / simulated s")
    for q in rows:
        print(f"{q['mass_flow']:.4f} {q['T_in']:.2f} | {q['T_bottom']:.5f} {q['T_top']:.5f} at {q['t']:.4f} | "
              f"{q['dTdt_bottom']:.4f} {q['dTdt_top']:.4f} | {q['rise_bottom_pct']:.5f} {q['rise_top_pct']:.5f} | "
              f"{q['energy_rel_residual']:.1e} {q['water_rel_residual']:.1e} | {q['wall_per_simulated_s']:.0f}")
    ratios = {}
    for m in sorted({q["mass_flow"] for q in rows}):
        hot = [q for q in rows if q["mass_flow"] == m and q["T_in"] > 313]
        cold = [q for q in rows if q["mass_flow"] == m and q["T_in"] < 313]
        if hot and cold and cold[0]["dTdt_bottom"] != 0:
            ratios[m] = hot[0]["dTdt_bottom"] / cold[0]["dTdt_bottom"]
    for m, k in ratios.items():
        print(f"# {m:.4f} kg/s: bottom heating rate 50 °C / 30 °C = {k:.3f} (seed 002: about 3)")
    print(json.dumps({"simulated_s": a.time, "runs": rows, "ratio_50_30": ratios}))


if __name__ == "__main__":
    main()
