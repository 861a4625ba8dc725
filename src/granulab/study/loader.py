"""Read a study file (TOML -> :class:`~.schema.StudySpec`).

Errors name the file, the key, the value and what is allowed; they are
:class:`~granulab.errors.CaseError` (exit code 2 in the CLI).
"""
from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from ..config.loader import read_toml
from ..errors import CaseError
from .schema import ClusterSection, StudySpec

__all__ = ["load_study", "study_from_dict"]


def _allowed(loc: tuple) -> str:
    cls = ClusterSection if loc and loc[0] == "cluster" else StudySpec
    return ", ".join(k for k in cls.model_fields if k != "source")


def _format(err: ValidationError, file: str | None) -> CaseError:
    lines = []
    for e in err.errors():
        loc = tuple(p for p in e["loc"] if not str(p).startswith("function-"))
        key = ".".join(str(p) for p in loc) or "(top level)"
        val = e.get("input")
        shown = "" if isinstance(val, (dict, list)) and len(str(val)) > 60 else f" (got {val!r})"
        if e["type"] == "extra_forbidden":
            lines.append(f"[{key}] unknown key; allowed here: {_allowed(loc)} (see docs/studies.md)")
        elif e["type"] == "missing":
            lines.append(f"[{key}] required key is missing")
        else:
            lines.append(f"[{key}] {e['msg'].removeprefix('Value error, ')}{shown}")
    where = f"{file}: " if file else ""
    return CaseError(where + "invalid study:\n  " + "\n  ".join(lines))


def study_from_dict(data: dict, file: str | None = None) -> StudySpec:
    """A :class:`StudySpec` from a parsed TOML dict (errors name ``file``, key and value)."""
    try:
        spec = StudySpec.model_validate(data)
    except ValidationError as err:
        raise _format(err, file) from None
    except ValueError as err:  # raised by the 'before' validator (flattening)
        raise CaseError(f"{file + ': ' if file else ''}invalid study:\n  {err}") from None
    spec.source = file
    return spec


def load_study(path: str | Path) -> StudySpec:
    """Parse a study TOML file; raises CaseError naming file, key and value."""
    return study_from_dict(read_toml(path, "study"), str(path))
