"""Gas-solver benchmark: prints ONE JSON line.

    python benchmarks/bench_cfd.py --cells 262144 --device cpu [--steps 10] [--threads N]
"""
from __future__ import annotations

import argparse
import json

from granulab.cfd.bench import run_cfd_benchmark


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cells", type=int, default=64**3, help="about this many cells (cube)")
    ap.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda", "cudasim"))
    ap.add_argument("--steps", type=int, default=10, help="timed steps after 2 warm-up steps")
    ap.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    args = ap.parse_args()
    print(json.dumps(run_cfd_benchmark(args.cells, args.steps, args.device, args.threads)))


if __name__ == "__main__":
    main()
