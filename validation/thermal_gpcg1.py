"""Thermal GPCG-1 top-spray (seed 002 table 3.4, figs 4.4-4.6): energy and water balance
and the mean particle temperature in the bottom and top compartments over time.

    python validation/thermal_gpcg1.py [--time 0.005] [--case top_spray/gpcg1_thermal.toml]
                                       [--out results/gpcg1_thermal] [--interval 0.001]

Runs the case for ``--time`` simulated seconds (outputs every ``--interval``), then prints
one line per output: time, mean particle temperature below / above the end of the spray
zone (002 §4: "the bottom compartment is demarcated by the end of the spray zone"), and
the energy and water ledgers (inlet - outlet against accumulation + evaporation), and a
final JSON line.  Not a test: the full 10 s of the seed cost days on 2 cores.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from granulab.config import load_case
from granulab.results import Results
from granulab.simulation import Simulation

CASES = Path(__file__).resolve().parents[1] / "src" / "granulab" / "cases"


def compartment_means(res: Results, z_cut: float):
    """[(t, T_bottom, T_top, n_bottom, n_top)] over the particle snapshots [s, K, K]."""
    rows = []
    for k, t in enumerate(res.times("particles")):
        snap = res.particles(k)
        z, temp = np.asarray(snap["x"])[:, 2], np.asarray(snap["temperature"])
        lo, hi = z < z_cut, z >= z_cut
        rows.append((float(t), float(temp[lo].mean()) if lo.any() else float("nan"),
                     float(temp[hi].mean()) if hi.any() else float("nan"), int(lo.sum()), int(hi.sum())))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", type=float, default=0.005, help="simulated time [s]")
    ap.add_argument("--case", default="top_spray/gpcg1_thermal.toml")
    ap.add_argument("--out", default="results/gpcg1_thermal")
    ap.add_argument("--interval", type=float, default=None, help="output interval [s] (default time/5)")
    a = ap.parse_args()
    case = load_case(CASES / a.case)
    case.run.end_time = a.time
    case.run.output_interval = a.interval or a.time / 5
    case.run.checkpoint_interval = max(a.time, case.run.checkpoint_interval)
    p = case.apparatus.params
    z_cut = float(p.get("nozzle_height", 0.25)) - float(p.get("spray_length", 0.145))
    sim = Simulation(case, out_dir=a.out)
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    res = Results(a.out)
    en = res.series_arrays("ledger_energy")
    wa = res.series_arrays("ledger_water")
    comp = compartment_means(res, z_cut)
    print(f"# z_cut = {z_cut:.3f} m (end of the spray zone); energy [J], water [kg]")
    print("# t [s]  T_bottom [K]  T_top [K]  n_bot n_top | E in-out  E accumulated  E residual |"
          " W in-out  W accumulated  evaporated  W residual")
    for k, (t, tb, tt, nb, nt) in enumerate(comp):
        if k >= len(en["time"]):
            break
        e_io = en["in_inlet_sensible"][k] + en["in_inlet_latent"][k] + en["in_sprayed"][k] \
            - en["out_outlet_sensible"][k] - en["out_outlet_latent"][k]
        e_acc = sum(en[c][k] - en[c.replace("stock_", "initial_")][k] for c in en if c.startswith("stock_"))
        w_io = wa["in_inlet"][k] + wa["in_sprayed"][k] - wa["out_outlet"][k]
        w_acc = sum(wa[c][k] - wa[c.replace("stock_", "initial_")][k] for c in wa if c.startswith("stock_"))
        evap = wa["stock_vapour"][k] - wa["initial_vapour"][k] + wa["out_outlet"][k] - wa["in_inlet"][k]
        print(f"{t:8.4f}  {tb:10.4f}  {tt:10.4f}  {nb:5d} {nt:5d} | {e_io:11.4e} {e_acc:11.4e} "
              f"{en['residual'][k]:10.2e} | {w_io:10.3e} {w_acc:10.3e} {evap:10.3e} {wa['residual'][k]:9.2e}")
    last = {"case": a.case, "simulated_s": a.time, "wall_s": round(wall, 1),
            "wall_per_simulated_s": round(wall / a.time, 1),
            "energy_relative_residual": float(en["relative_residual"][-1]),
            "water_relative_residual": float(wa["relative_residual"][-1]),
            "T_bottom_K": comp[-1][1] if comp else None, "T_top_K": comp[-1][2] if comp else None}
    print(json.dumps(last))


if __name__ == "__main__":
    main()
