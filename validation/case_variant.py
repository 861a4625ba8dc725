"""A shipped case with other gas numerics, for the validation scripts' ``--time-scheme``.

The variant is the case file's text with a ``[gas.numerics]`` table appended (the shipped
validation cases have none), written next to the results directory, so that the run's
own ``case.toml`` records what ran.
"""
from __future__ import annotations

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
