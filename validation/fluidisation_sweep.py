"""U_mf and the pressure-drop plateau from a velocity sweep (issue 4 validation).

Runs ``cases/fluidisation/umf_sweep.toml`` (or reads an existing results directory) and
evaluates, per velocity step, the mean bed pressure drop over the second half of the
step (over a hold of >= 0.25 s: from 0.1 s after its start).  The plateau is the mean
over the steps held for >= 0.25 s (the case holds two
velocities well above U_mf that long, to average over the bubbles); U_mf is where the
fixed-bed branch (a fit dp = a U + b U^2 through the origin over the steps below 0.8 of
the plateau) reaches the plateau.  Reference: bed weight minus buoyancy over the column
area, and Wen & Yu (1966) U_mf for the particles (coupling/drag/fluidization.py).

    python validation/fluidisation_sweep.py [RESULTS_DIR]      # prints one JSON line
    python validation/fluidisation_sweep.py --time-scheme semi_implicit
    python validation/fluidisation_sweep.py --pressure-tolerance 1e-6
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from case_variant import add_numerics_options, run_variant
from granulab.analysis.fluidisation import analyse_umf_sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("results", nargs="?", help="an existing results directory to analyse (no run)")
    add_numerics_options(ap)
    a = ap.parse_args()
    out = Path(a.results) if a.results else run_variant("fluidisation/umf_sweep.toml",
                                                        "validation-umf_sweep", a)
    print(json.dumps(analyse_umf_sweep(out, support_walls=("column[4]",))))


if __name__ == "__main__":
    main()
