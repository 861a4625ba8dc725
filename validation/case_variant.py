"""A shipped case with other gas numerics, for the validation scripts' ``--time-scheme``
and ``--pressure-tolerance``.

The variant is the case file's text with a ``[gas.numerics]`` table appended (the shipped
validation cases have none), written next to the results directory, so that the run's
own ``case.toml`` records what ran.
"""
from __future__ import annotations

import argparse
import subprocess
from pathlib import Path


def case_with_numerics(case: Path, out: Path, **numerics) -> Path:
    """Write ``case`` with ``[gas.numerics]`` ``numerics`` to ``out``'s parent; its path."""
    text = case.read_text()
    if "[gas.numerics]" in text:
        raise SystemExit(f"{case}: already has [gas.numerics]; edit it instead")
    lines = ["", "[gas.numerics]"] + [f"{k} = {v!r}".replace("'", '"') for k, v in numerics.items()]
    tag = "-".join(str(v) for v in numerics.values())
    path = out.parent / f"{case.stem}-{tag}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.rstrip("\n") + "\n" + "\n".join(lines) + "\n")
    return path


def add_numerics_options(ap: argparse.ArgumentParser) -> None:
    """The scripts' gas numerics options (each None: the case's own)."""
    ap.add_argument("--time-scheme", default=None, help="run with this gas numerics.time_scheme "
                    "(e.g. semi_implicit) instead of the case's")
    ap.add_argument("--pressure-tolerance", type=float, default=None,
                    help="run with this gas numerics.pressure_tolerance instead of the case's "
                         "(default 1e-6)")


def run_variant(case: str, out_stem: str, args: argparse.Namespace) -> Path:
    """Run the shipped case ``case`` (relative to ``cases/``) with the numerics options
    of ``args`` into ``results/<out_stem>[-<option values>]``; the results directory."""
    numerics = {k: v for k, v in (("time_scheme", args.time_scheme),
                                  ("pressure_tolerance", args.pressure_tolerance)) if v is not None}
    out = Path("results/" + out_stem + "".join(f"-{v}" for v in numerics.values()))
    path = Path(__file__).resolve().parents[1] / "cases" / case
    if numerics:
        path = case_with_numerics(path, out, **numerics)
    subprocess.run(["granulab", "run", str(path), "--out", str(out), "--overwrite"], check=True)
    return out
