"""Wall seconds per simulated second of shipped cases, two builds alternating (issue 16).

For every case and every round, the *old* build's ``benchmarks/apparatus_timings.py`` and
then the *new* one's run the same number of coupled DEM steps (each build with its own
shipped case file, so a case's own numerics -- e.g. the new ``time_scheme`` -- are part
of the build), each in a fresh process with its own source tree on ``PYTHONPATH``.  The
order old/new alternates per round, so that the VM's drift (up to 3x within an hour)
hits both alike; the table takes the best of the rounds and also reports the load
average before and after each run, and the process CPU seconds.

    python benchmarks/compare_builds.py --old /work/wt-old --new . --rounds 2 \\
        --steps 300 [--small] [--out results.jsonl] [CASE ...]

Prints one JSON line per run, then a markdown table (best of rounds: s per simulated s
old, new, ratio old/new, gas steps, load average).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

SEED_SIZE = ("top_spray/borner_top_spray", "top_spray/gpcg1_conical", "wurster/fries_wurster",
             "spouted_bed/prismatic_spouted", "bottom_spray/xps_bottom_spray",
             "rotor/grohn_rotor", "flat_bed/borner_pseudo2d")
SMALL = ("top_spray/top_spray_small", "wurster/wurster_small", "spouted_bed/spouted_small",
         "bottom_spray/bottom_spray_small", "rotor/rotor_small", "flat_bed/flat_bed_small")


def load() -> float:
    return os.getloadavg()[0]


def run_one(tree: Path, case: str, steps: int, threads: int | None) -> dict:
    """One case of one build in a fresh interpreter; its JSON line plus load and CPU s."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    env.setdefault("GRANULAB_KERNEL_CACHE", str(Path.home() / ".cache" / "granulab" / "kernels"))
    cmd = [sys.executable, str(tree / "benchmarks" / "apparatus_timings.py"), "--steps", str(steps)]
    cmd += ["--threads", str(threads)] if threads else []
    cmd.append(case)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    l0 = load()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    rec = json.loads(lines[-1]) if lines else {"error": out.stderr[-2000:]}
    rec.update(load_before=round(l0, 2), load_after=round(load(), 2),
               cpu_s=round((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime), 1))
    return rec


def table(records: list[dict]) -> str:
    """Markdown table, best (lowest s per simulated s) of the rounds per case and build."""
    best: dict[tuple[str, str], dict] = {}
    for r in records:
        if "seconds_per_simulated_second" not in r:
            continue
        key = (r["case"], r["build"])
        if key not in best or r["seconds_per_simulated_second"] < best[key]["seconds_per_simulated_second"]:
            best[key] = r
    rows = ["| case | particles | gas cells | old [s per sim. s] | new [s per sim. s] | old/new "
            "| gas steps old → new | time scheme new | load (old; new) |", "|---" * 9 + "|"]
    for case in dict.fromkeys(r["case"] for r in records):
        o, n = best.get((case, "old")), best.get((case, "new"))
        if not (o and n):
            rows.append(f"| {case} | | | {'—' if not o else round(o['seconds_per_simulated_second'])} "
                        f"| {'—' if not n else round(n['seconds_per_simulated_second'])} | | | | |")
            continue
        so, sn = o["seconds_per_simulated_second"], n["seconds_per_simulated_second"]
        rows.append(f"| {case} | {n['particles']} | {n['gas_cells']} | {so:.0f} | {sn:.0f} | "
                    f"{so / sn:.2f} | {o['gas_steps']} → {n['gas_steps']} | {n.get('time_scheme', '')} | "
                    f"{o['load_before']}–{o['load_after']}; {n['load_before']}–{n['load_after']} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", type=Path, required=True, help="source tree of the old build")
    ap.add_argument("--new", type=Path, default=Path(__file__).resolve().parents[1])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--small", action="store_true", help="the laptop (*_small) cases")
    ap.add_argument("--out", type=Path, default=None, help="append the JSON lines here too")
    ap.add_argument("cases", nargs="*")
    a = ap.parse_args()
    cases = a.cases or (SMALL if a.small else SEED_SIZE)
    records = []
    for case in cases:
        for rnd in range(a.rounds):
            order = (("old", a.old), ("new", a.new)) if rnd % 2 == 0 else (("new", a.new), ("old", a.old))
            for build, tree in order:
                rec = run_one(tree.resolve(), case, a.steps, a.threads)
                rec.update(build=build, round=rnd, case=case)
                records.append(rec)
                line = json.dumps(rec)
                print(line, flush=True)
                if a.out:
                    with a.out.open("a") as fh:
                        fh.write(line + "\n")
    print(table(records))


if __name__ == "__main__":
    main()
