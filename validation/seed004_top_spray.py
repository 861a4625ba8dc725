"""Seed 004 tables 4 and 5: the spray-zone statistics of the top-spray bed at 2 and 3 u_mf
against the paper's simulation and the experiment of Börner et al. (2014) (issue 16).

Runs ``cases/top_spray/borner_top_spray_{2umf,3umf}.toml`` (or reads their finished
results directories), takes the spray-zone passes and the stats rows of the window
[--t-from, --t-to] (004 §3 uses "all crossing particles in the total simulation time of
15 s"; the default window is the whole run) and prints two markdown tables:

* table 5: mean residence time per pass tau_alpha and the spray-zone fraction alpha,
  ours beside 004's simulation and the experiment, with the difference to the experiment
  ``(ours - exp) / exp`` and, for comparison, in 004's own convention: its "Diff." column
  is ``|sim - exp| / sim`` (0.0524 vs 0.0412 s -> 21.4 %);
* table 4: every row of 004 table 4 beside ours.

alpha is what 004 tables 4-5 call the "mean solid volume fraction in the spray zone": its
numbers are the fraction of the bed's particles inside the zone, ``tau_alpha N_alpha /
N_p`` (Little's law: 0.0524 s x 1707 1/s / 100 000 = 8.94e-4, printed 8.9e-4); the table
shows it beside the time-mean count fraction and the volumetric solid fraction
(sum V_p / V_zone) that the stats rows also hold.  JSON of everything goes to --json.

    python validation/seed004_top_spray.py --run [--end-time 15] [--out-root results]
    python validation/seed004_top_spray.py --dir 2umf=results/borner_top_spray_2umf \\
        --dir 3umf=results/borner_top_spray_3umf [--t-from 1.0] [--t-to 15] [--json seed004.json]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from granulab.analysis.run_analysis import spray_zone_statistics
from granulab.io import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
CASES = {v: ROOT / f"src/granulab/cases/top_spray/borner_top_spray_{v}.toml" for v in ("2umf", "3umf")}

#: 004 table 4 (the paper's DEM-CFD simulation), SI units; per velocity.
PAPER_TABLE4 = {
    "2umf": {"tau_alpha_mean": 0.0524, "tau_alpha_max": 0.227, "recirculation_time": 58.5,
             "pass_rate": 1707.0, "alpha": 8.9e-4, "l_alpha_mean": 0.0307, "l_alpha_max": 0.122,
             "velocity_mean": 0.781, "velocity_max": 6.86, "velocity_outside_mean": 0.426,
             "weibull_a": 0.09, "weibull_b": 2.05},
    "3umf": {"tau_alpha_mean": 0.0404, "tau_alpha_max": 0.208, "recirculation_time": 51.1,
             "pass_rate": 1957.0, "alpha": 8e-4, "l_alpha_mean": 0.0317, "l_alpha_max": 0.122,
             "velocity_mean": 0.778, "velocity_max": 4.65, "velocity_outside_mean": 0.639,
             "weibull_a": 0.077, "weibull_b": 2.09},
}
#: 004 table 5: the experiment of Börner et al. (2014) and the printed "Diff." [-].
EXPERIMENT = {"2umf": {"tau_alpha_mean": 0.0412, "alpha": 1.02e-3},
              "3umf": {"tau_alpha_mean": 0.0323, "alpha": 9.69e-4}}
PAPER_DIFF = {"2umf": {"tau_alpha_mean": 0.214, "alpha": 0.146},
              "3umf": {"tau_alpha_mean": 0.201, "alpha": 0.221}}

#: table-4 rows: (key in our statistics / PAPER_TABLE4, label, unit, display scale)
TABLE4_ROWS = (
    ("tau_alpha_mean", "mean residence time in the spray zone τ_α", "s", 1.0),
    ("tau_alpha_max", "max residence time τ_α,max", "s", 1.0),
    ("recirculation_time", "re-circulation time τ_re = N_p / N_α", "s", 1.0),
    ("drying_time", "drying-zone time τ_1−α = τ_re − τ_α", "s", 1.0),
    ("pass_rate", "total particle passes N_α", "1/s", 1.0),
    ("alpha", "spray-zone fraction α = τ_α N_α / N_p", "-", 1.0),
    ("l_alpha_mean", "mean crossing length l̄_α", "m", 1.0),
    ("l_alpha_max", "max crossing length l_α,max", "m", 1.0),
    ("velocity_mean", "mean particle velocity in the zone v̄_α", "m/s", 1.0),
    ("velocity_max", "max particle velocity in the zone v_α,max", "m/s", 1.0),
    ("velocity_outside_mean", "mean particle velocity in the bed v_1−α", "m/s", 1.0),
    ("weibull_a", "Weibull a (004 eq (18))", "s", 1.0),
    ("weibull_b", "Weibull b", "-", 1.0),
)


def measured_row(stats: dict) -> dict:
    """Our table-4/5 quantities from :func:`spray_zone_statistics` output (SI, NaN where
    missing): tau_alpha_mean/max, recirculation_time (N_p / pass rate), drying_time,
    pass_rate, alpha (Little's law), alpha_count (time-mean particles in the zone / N_p),
    eps_p_zone (volumetric solid fraction in the zone), l_alpha_mean/max, velocity_mean/max,
    velocity_outside_mean, weibull_a/b, n_passes, duration."""
    n = stats.get("n_particles")      # spray_zone_statistics always sets it

    def g(key):
        v = stats.get(key)
        return math.nan if v is None else float(v)

    count = g("particles_in_zone_mean")
    return {
        "tau_alpha_mean": g("tau_alpha_mean"), "tau_alpha_max": g("tau_alpha_max"),
        "recirculation_time": g("recirculation_time_from_rate"),
        "drying_time": g("drying_time_from_rate"), "pass_rate": g("pass_rate"),
        "alpha": g("spray_zone_fraction") if stats.get("n_passes") else math.nan,
        "alpha_count": count / n if n else math.nan,
        "eps_p_zone": g("solid_fraction_mean"),
        "l_alpha_mean": g("l_alpha_mean"), "l_alpha_max": g("l_alpha_max"),
        "velocity_mean": g("velocity_mean"), "velocity_max": g("velocity_max"),
        "velocity_outside_mean": g("velocity_outside_mean"),
        "weibull_a": g("weibull_a"), "weibull_b": g("weibull_b"),
        "n_passes": int(stats.get("n_passes") or 0), "duration": g("duration"),
        # batch-means standard errors over the window (granulab.analysis.batch_standard_errors)
        "tau_alpha_se": g("tau_alpha_se"), "alpha_se": g("alpha_se"),
        "batches": int(stats.get("batches") or 0), "batch_length": g("batch_length"),
        "tau_alpha_batch_lag1": g("tau_alpha_batch_lag1"), "alpha_batch_lag1": g("alpha_batch_lag1"),
    }


def relative(ours: float, ref: float) -> float:
    """``(ours - ref) / ref`` [-] (NaN if either is missing)."""
    return (ours - ref) / ref if math.isfinite(ours) and math.isfinite(ref) and ref != 0 else math.nan


def table5(measured: dict[str, dict]) -> list[dict]:
    """Rows of 004 table 5 for the velocities in ``measured`` ({"2umf": measured_row, ...}):
    velocity, parameter, ours with its batch-means standard error, 004's simulation, the
    experiment, ``(ours - exp)/exp`` (its standard error se/exp),
    ``|ours - exp|/ours`` (004's "Diff." convention), 004's printed Diff. and
    ``(ours - sim_004)/sim_004``."""
    rows = []
    for vel in ("2umf", "3umf"):
        if vel not in measured:
            continue
        for key, se_key in (("tau_alpha_mean", "tau_alpha_se"), ("alpha", "alpha_se")):
            ours, sim, exp = measured[vel][key], PAPER_TABLE4[vel][key], EXPERIMENT[vel][key]
            se = measured[vel].get(se_key, math.nan)
            rows.append({"velocity": vel, "param": key, "ours": ours, "ours_se": se,
                         "diff_to_exp_se": se / exp, "paper_sim": sim,
                         "experiment": exp, "diff_to_exp": relative(ours, exp),
                         "diff_004_convention": abs(ours - exp) / ours if math.isfinite(ours) and ours else math.nan,
                         "paper_diff": PAPER_DIFF[vel][key], "diff_to_paper_sim": relative(ours, sim)})
    return rows


def table4(measured: dict[str, dict]) -> list[dict]:
    """Rows of 004 table 4: for each row key and velocity, ours, the paper's and
    ``(ours - paper)/paper`` (drying_time: the paper's tau_re - tau_alpha)."""
    rows = []
    for key, label, unit, _ in TABLE4_ROWS:
        row = {"key": key, "label": label, "unit": unit}
        for vel in ("2umf", "3umf"):
            if vel not in measured:
                continue
            p = PAPER_TABLE4[vel]
            paper = p["recirculation_time"] - p["tau_alpha_mean"] if key == "drying_time" else p[key]
            row[vel] = {"ours": measured[vel][key], "paper": paper,
                        "diff": relative(measured[vel][key], paper)}
        rows.append(row)
    return rows


def _fmt(v: float, pct: bool = False, signed: bool = True) -> str:
    if v is None or not math.isfinite(v):
        return "–"
    if pct:
        return f"{100 * v:+.1f} %" if signed else f"{100 * v:.1f} %"
    return f"{v:.4g}"


def _strict(obj):
    """NaN -> None, recursively (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def markdown(measured: dict[str, dict], window: dict) -> str:
    """Both tables as markdown."""
    out = [f"Window {window}.", "",
           "| velocity | parameter | ours ± s.e. | 004 sim. | experiment | ours vs exp. ± s.e. | "
           "\\|ours−exp\\|/ours (004's Diff.) | 004 Diff. | ours vs 004 sim. |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in table5(measured):
        out.append(f"| {r['velocity']} | {r['param']} | {_fmt(r['ours'])} ± {_fmt(r['ours_se'])} | "
                   f"{_fmt(r['paper_sim'])} | {_fmt(r['experiment'])} | {_fmt(r['diff_to_exp'], True)} "
                   f"± {_fmt(r['diff_to_exp_se'], True, False)} | "
                   f"{_fmt(r['diff_004_convention'], True, False)} | {_fmt(r['paper_diff'], True, False)} | "
                   f"{_fmt(r['diff_to_paper_sim'], True)} |")
    vels = [v for v in ("2umf", "3umf") if v in measured]
    out += ["", "| table 4 | unit | " + " | ".join(f"ours {v} | 004 {v} | diff" for v in vels) + " |",
            "|---|---|" + "---|---|---|" * len(vels)]
    for r in table4(measured):
        cells = " | ".join(f"{_fmt(r[v]['ours'])} | {_fmt(r[v]['paper'])} | {_fmt(r[v]['diff'], True)}"
                           for v in vels)
        out.append(f"| {r['label']} | {r['unit']} | {cells} |")
    out += ["", "| also | " + " | ".join(vels) + " |", "|---|" + "---|" * len(vels)]
    for key, label in (("alpha_count", "time-mean particles in the zone / N_p"),
                       ("eps_p_zone", "volumetric solid fraction in the zone ΣV_p/V_zone"),
                       ("n_passes", "completed passes in the window"), ("duration", "window [s]"),
                       ("batches", "batches of the standard errors"), ("batch_length", "batch length [s]"),
                       ("tau_alpha_batch_lag1", "lag-1 correlation of the batch means of τ_α"),
                       ("alpha_batch_lag1", "lag-1 correlation of the batch means of α")):
        out.append(f"| {label} | " + " | ".join(_fmt(float(measured[v][key])) for v in vels) + " |")
    return "\n".join(out)


def results_statistics(results_dir: Path, t_from: float, t_to: float | None) -> dict:
    """:func:`spray_zone_statistics` of one results directory over [t_from, t_to] (t_to
    None: its last stats row)."""
    from granulab.results import Results

    res = Results(results_dir)
    series = res.series_arrays("dem")
    times = np.asarray(series["time"], float)
    t1 = float(times[-1]) if t_to is None else min(float(t_to), float(times[-1]))
    if not t1 > t_from:
        raise SystemExit(f"{results_dir}: the window [{t_from}, {t1}] s is empty (run reaches {times[-1]:.4g} s)")
    passes = res.events("spray_passes") if "spray_passes" in res.events_names() else {}
    n = int(series["particles"][-1])
    return spray_zone_statistics(passes, series, float(t_from), t1, n)


def run_case(vel: str, out_root: Path, end_time: float | None) -> Path:
    """Run (or continue) the shipped case of one velocity into out_root/<case name>."""
    from granulab.simulation import Simulation

    out = out_root / CASES[vel].stem
    sim = Simulation(CASES[vel], out_dir=out, device="cpu")
    sim.run(until=end_time)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dir", action="append", default=[], metavar="VEL=DIR",
                    help="finished results directory of a velocity (2umf or 3umf)")
    ap.add_argument("--run", action="store_true", help="run both shipped cases first")
    ap.add_argument("--end-time", type=float, default=None, help="with --run: simulated time [s] (default the case's 15 s)")
    ap.add_argument("--out-root", type=Path, default=Path("results"))
    ap.add_argument("--t-from", type=float, default=0.0, help="statistics window start [s] (004: the whole run)")
    ap.add_argument("--t-to", type=float, default=None, help="statistics window end [s] (default the run's end)")
    ap.add_argument("--json", type=Path, default=Path("seed004_top_spray.json"))
    a = ap.parse_args(argv)
    dirs = {}
    for item in a.dir:
        vel, _, d = item.partition("=")
        if vel not in CASES or not d:
            raise SystemExit(f"--dir {item!r}: expected 2umf=DIR or 3umf=DIR")
        dirs[vel] = Path(d)
    if a.run:
        for vel in CASES:
            dirs.setdefault(vel, run_case(vel, a.out_root, a.end_time))
    if not dirs:
        raise SystemExit("give --dir VEL=DIR (2umf / 3umf) or --run")
    stats = {v: results_statistics(d, a.t_from, a.t_to) for v, d in dirs.items()}
    measured = {v: measured_row(s) for v, s in stats.items()}
    window = {"t_from": a.t_from, "t_to": {v: s["t_to"] for v, s in stats.items()}}
    sys.stdout.write(markdown(measured, window) + "\n")
    doc = {"window": window, "results": {v: str(d) for v, d in dirs.items()}, "measured": measured,
           "table5": table5(measured), "table4": table4(measured), "paper_table4": PAPER_TABLE4,
           "experiment": EXPERIMENT}
    atomic_write_text(a.json, json.dumps(_strict(doc), indent=1, allow_nan=False) + "\n")


if __name__ == "__main__":
    main()
