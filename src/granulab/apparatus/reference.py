"""``docs/apparatus.md``, generated from the builders (their signatures, the ``name :
text [unit]`` lines of their docstrings and the regions each builds at its defaults).

    python -m granulab.apparatus.reference > docs/apparatus.md
"""
from __future__ import annotations

import inspect
import re
from pathlib import Path

from .registry import APPARATUS, parameters

_SOURCE = re.compile(r"\(((?:seed|assumed)[^)]*)\)")
_CASES = Path(__file__).resolve().parents[1] / "cases"
_DEFAULT_ONLY_WITH_FILES = {"stl_vessel"}


def _summary(fn) -> str:
    """The docstring up to the Parameters section, as one paragraph per blank line."""
    doc = inspect.getdoc(fn) or ""
    head = doc.split("\nParameters\n")[0].strip()
    return head


def _tail(fn) -> str:
    """What the docstring says after the parameter list (gas, regions, seeds)."""
    doc = inspect.getdoc(fn) or ""
    if "\nParameters\n" not in doc:
        return ""
    rest = doc.split("\nParameters\n", 1)[1].splitlines()
    out, started = [], False
    for line in rest:
        if line.startswith("---"):
            continue
        if not started and (not line.strip() or line.startswith((" ", "\t")) or " : " in line):
            continue  # the parameter lines and their continuations
        started = True
        out.append(line)
    return "\n".join(out).strip()


def _fmt_default(d) -> str:
    if d is inspect.Parameter.empty:
        return "(required)"
    if d is None:
        return "none"
    if isinstance(d, float):
        return f"{d:.6g}"
    return repr(list(d) if isinstance(d, tuple) else d)


def apparatus_reference_markdown() -> str:
    parts = ["# Apparatus reference", "",
             "Generated from the builders in `granulab.apparatus` (regenerate with "
             "`python -m granulab.apparatus.reference > docs/apparatus.md`). "
             "A case uses one with `[apparatus] type = \"...\"` and `params = { ... }`; "
             "particles fill a named region with `region = { type = \"named\", name = \"bed\" }`; "
             "`[spray] zone` defaults to the region `spray_zone`, and the compartment "
             "statistics use the apparatus's compartments (see the user guide). SI units.", ""]
    for name, fn in APPARATUS.items():
        parts += [f"## `{name}`", "", _summary(fn), ""]
        parts += ["| parameter | default | unit | meaning | source |", "|---|---|---|---|---|"]
        for p in parameters(name):
            text = p.text.split("[", 1)[0].rstrip(" ;,") if p.text else ""
            src = _SOURCE.search(p.text.split("]", 1)[-1]) if p.text else None
            parts.append(f"| `{p.name}` | {_fmt_default(p.default)} | {p.unit} | {text} | "
                         f"{src.group(1) if src else ''} |")
        parts.append("")
        tail = _tail(fn)
        if tail:
            parts += [tail, ""]
        if name not in _DEFAULT_ONLY_WITH_FILES:
            app = fn()
            regs = ", ".join(f"`{r}`" for r in app.regions)
            parts += [f"Regions at the defaults: {regs}.", ""]
            flows = app.inlet_mass_flows()
            if flows:
                parts += ["Inlet mass flows at the defaults: " + ", ".join(
                    f"`{k}` {v:.4g} kg/s" for k, v in flows.items()) + ".", ""]
        cases = sorted((_CASES / name).glob("*.toml")) if (_CASES / name).is_dir() else []
        if cases:
            parts += ["Shipped cases: " + ", ".join(f"`{c.parent.name}/{c.stem}`" for c in cases)
                      + " (`granulab cases` lists them).", ""]
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(apparatus_reference_markdown(), end="")
