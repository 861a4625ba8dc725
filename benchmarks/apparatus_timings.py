"""Wall time per simulated second of every shipped apparatus case (issue 5).

For each case: build it (insertion included, timed separately), then run ``--steps`` DEM
steps with their gas steps via ``granulab bench coupled`` and print one JSON line per
case: particles, gas cells, build seconds, particle-steps/s and wall seconds per
simulated second.  The first steps start from the inserted packing (not a developed
fluidised state), so the figure is indicative: a fluidised bed has fewer contacts and
the gas CFL may cut the coupling interval.

    python benchmarks/apparatus_timings.py [--steps 400] [--small] [--device cuda] [CASE ...]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from granulab.bench.coupled import run_coupled_benchmark
from granulab.cli import CASES_DIR

APPARATUS = ("top_spray", "wurster", "spouted_bed", "bottom_spray", "rotor", "flat_bed")


def cases(small: bool) -> list[Path]:
    out = []
    for kind in APPARATUS:
        for p in sorted((CASES_DIR / kind).glob("*.toml")):
            if p.stem.endswith("_small") == small:
                out.append(p)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--small", action="store_true", help="the *_small cases instead of the seed-size ones")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--device", default="cpu", help="cpu | cuda | auto")
    ap.add_argument("--time-scheme", default=None,
                    help="gas numerics.time_scheme instead of the case's (e.g. semi_implicit)")
    ap.add_argument("names", nargs="*", help="case paths relative to the cases folder")
    a = ap.parse_args()
    paths = [CASES_DIR / f"{n}.toml" for n in a.names] if a.names else cases(a.small)
    for p in paths:
        t0 = time.perf_counter()
        try:
            r = run_coupled_benchmark(p, steps=a.steps, device=a.device, threads=a.threads, warmup=20,
                                      time_scheme=a.time_scheme)
        except Exception as err:  # noqa: BLE001 - report and go on with the next case
            r = {"error": f"{type(err).__name__}: {err}"}
        r["case"] = p.relative_to(CASES_DIR).with_suffix("").as_posix()
        r["total_wall_s"] = round(time.perf_counter() - t0, 1)
        print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()
