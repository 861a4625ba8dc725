"""The runs of a study: each point's overrides applied to the base case and validated
before any run starts.

A point is the study's ``[common]`` overrides plus one grid combination (or one
``[[runs]]`` table).  Its dotted keys are first checked against the case schema
(:class:`granulab.config.Case`: an unknown key names the nearest keys), then set in the
base case's TOML dict, which is validated as a case file is (types, ranges, cross
references) and by the builders (:func:`granulab.preflight.check_case`: model and
apparatus names, apparatus parameters).  Every failure is a
:class:`~granulab.errors.CaseError` naming the study file, the run, the key and the value.

Run ids are ``<index>-<slug>`` (``003-velocity-1.4_mass_flow-1e-05``; an explicit run's
``name`` is its slug): the index is the point's place in the study (grid points in
row-major order of the ``[grid]`` keys, then the ``[[runs]]``), so the same study file
maps to the same directories when it is run again.
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from ..clikit import CASES_DIR
from ..config import Case, case_from_dict, dump_case
from ..config.loader import read_toml
from ..errors import CaseError
from ..preflight import check_case
from .schema import StudySpec

__all__ = ["PlannedRun", "plan_runs", "resolve_base", "varied_keys"]


@dataclass
class PlannedRun:
    """One point of a study: its id, overrides (the keys that vary across the study) and
    the validated case."""

    index: int
    id: str
    overrides: dict[str, Any]
    case: Case = field(repr=False)
    case_toml: str = field(repr=False)

    @property
    def case_sha256(self) -> str:
        return hashlib.sha256(self.case_toml.encode()).hexdigest()


def resolve_base(base: str, study_file: str | None) -> Path:
    """The base case file: a path relative to the study file (or absolute), else a shipped
    case name as ``granulab run`` takes it (``top_spray/gpcg1_conical``)."""
    p = Path(base)
    here = Path(study_file).parent if study_file else Path(".")
    for cand in ((p,) if p.is_absolute() else (here / p, here / f"{base}.toml")):
        if cand.is_file():
            return cand
    for cand in (CASES_DIR / base, CASES_DIR / f"{base}.toml"):
        if cand.is_file() and cand.resolve().is_relative_to(CASES_DIR.resolve()):
            return cand
    where = f"{study_file}: " if study_file else ""
    raise CaseError(f"{where}[base] case {base!r} not found: neither a file relative to the study file "
                    "nor a shipped case name (`granulab cases` lists them)")


# ---------------------------------------------------------------- dotted keys vs the schema
def _unwrap(ann):
    """Strip Annotated / Optional; a union of several types stays a tuple of them."""
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        return _unwrap(args[0]) if len(args) == 1 else tuple(_unwrap(a) for a in args)
    return ann


def _is_model(t) -> bool:
    return isinstance(t, type) and issubclass(t, BaseModel)


def _fields(t) -> list[str]:
    if _is_model(t):
        return [k for k in t.model_fields if k != "source"]
    if isinstance(t, tuple):
        return sorted({k for a in t for k in _fields(a)})
    return []


def _schema_error(parts: list[str], ann, depth: int = 0) -> tuple[int, list[str]] | None:
    """None when ``parts`` is a key path of the type ``ann``; else (index of the first bad
    part, the names allowed there)."""
    if not parts:
        return None
    head, rest = parts[0], parts[1:]
    t = _unwrap(ann)
    if isinstance(t, tuple):  # a union: a path of any member will do
        models = [a for a in t if _is_model(a)]
        errs = [_schema_error(parts, a, depth) for a in t]
        if any(e is None for e in errs):
            return None
        deepest = max(e[0] for e in errs)
        return (deepest, _fields(tuple(models))) if deepest == depth else max(errs, key=lambda e: e[0])
    if _is_model(t):
        if head not in _fields(t):
            return depth, _fields(t)
        return _schema_error(rest, t.model_fields[head].annotation, depth + 1)
    origin = typing.get_origin(t)
    if origin is list:
        (elem,) = typing.get_args(t) or (Any,)
        if not re.fullmatch(r"-?\d+", head) and not _fields(_unwrap(elem)):
            return depth, ["<index>"]
        return _schema_error(rest, elem, depth + 1)
    if origin is dict:
        args = typing.get_args(t)
        return _schema_error(rest, args[1] if len(args) == 2 else Any, depth + 1)
    return depth, []  # a value: no sub-keys


def _leaf_keys(data, prefix: str = "") -> list[str]:
    out = []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _leaf_keys(v, f"{prefix}{k}.")
    elif isinstance(data, list) and data and isinstance(data[0], dict):
        for k, v in enumerate(data):
            out += _leaf_keys(v, f"{prefix}{k}.")
    else:
        out.append(prefix[:-1])
    return out


def _check_key(key: str, base: Case, file: str | None) -> None:
    parts = key.split(".")
    err = _schema_error(parts, Case)
    if err is None:
        return
    at, allowed = err
    prefix = ".".join(parts[:at])
    known = [f"{prefix}.{a}" if prefix else a for a in allowed]
    near = difflib.get_close_matches(key, list(dict.fromkeys(known + _leaf_keys(base.model_dump()))), n=5, cutoff=0.6)
    where = f"{file}: " if file else ""
    what = (f"{parts[at]!r} is not a key of [{prefix}]" if prefix else f"{parts[at]!r} is not a case section")
    if not allowed:
        what = f"[{prefix}] is a value and has no sub-key {parts[at]!r}"
    msg = f"{where}[{key}] unknown case key: {what}"
    if near:
        msg += f"; nearby keys: {', '.join(near)}"
    elif allowed:
        msg += f"; allowed there: {', '.join(allowed)}"
    raise CaseError(msg + " (see docs/case-reference.md)")


# ---------------------------------------------------------------- overrides on the TOML dict
def _child(node, part: str, key: str, create: bool):
    """``node[part]`` of a TOML dict or list (list items by index or by their ``name``)."""
    if isinstance(node, dict):
        if part not in node:
            if not create:
                raise KeyError(part)
            node[part] = {}
        return node[part]
    if isinstance(node, list):
        return node[_list_index(node, part, key)]
    raise CaseError(f"[{key}] {part!r}: the base case's value there is {node!r}, not a table")


def _list_index(node: list, part: str, key: str) -> int:
    if re.fullmatch(r"-?\d+", part):
        i = int(part)
        if not -len(node) <= i < len(node):
            raise CaseError(f"[{key}] index {i} is out of range: the base case has {len(node)} item(s) there")
        return i
    names = [item.get("name") for item in node if isinstance(item, dict)]
    if part not in names:
        raise CaseError(f"[{key}] no item named {part!r}; the base case has: "
                        f"{', '.join(str(n) for n in names if n is not None) or '(no named items)'}")
    return names.index(part)


def apply_overrides(data: dict, overrides: dict[str, Any]) -> dict:
    """A deep copy of the TOML dict ``data`` with each dotted key set (tables created where
    missing, list items by index or name)."""
    out = copy.deepcopy(data)
    for key, value in overrides.items():
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = _child(node, p, key, create=True)
        last = parts[-1]
        if isinstance(node, list):
            node[_list_index(node, last, key)] = copy.deepcopy(value)
        elif isinstance(node, dict):
            node[last] = copy.deepcopy(value)
        else:
            raise CaseError(f"[{key}] the base case's value above {last!r} is {node!r}, not a table")
    return out


# ---------------------------------------------------------------- the points
def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "x".join(_fmt(x) for x in v)
    return str(v)


def _slug(overrides: dict[str, Any]) -> str:
    lasts = [k.split(".")[-1] for k in overrides]
    parts = []
    for k, v in overrides.items():
        short = k.split(".")[-1]
        label = short if lasts.count(short) == 1 else k.replace(".", "_")
        parts.append(f"{label}-{_fmt(v)}")
    s = re.sub(r"[^A-Za-z0-9.+=-]+", "_", "_".join(parts)).strip("_") or "run"
    if len(s) > 60:
        s = s[:51] + "-" + hashlib.sha1(s.encode()).hexdigest()[:8]
    return s


def _points(spec: StudySpec) -> list[tuple[str | None, dict[str, Any]]]:
    pts: list[tuple[str | None, dict[str, Any]]] = []
    if spec.grid:
        keys = list(spec.grid)
        for combo in itertools.product(*(spec.grid[k] for k in keys)):
            pts.append((None, dict(zip(keys, combo))))
    for r in spec.runs:
        pts.append((r.get("name"), {k: v for k, v in r.items() if k != "name"}))
    return pts


def varied_keys(spec: StudySpec) -> list[str]:
    """The case keys that vary across the study: the grid keys, then those of [[runs]]."""
    keys = list(spec.grid)
    for r in spec.runs:
        keys += [k for k in r if k != "name" and k not in keys]
    return keys


def plan_runs(spec: StudySpec) -> list[PlannedRun]:
    """Every run of ``spec`` with its validated case; raises :class:`CaseError` (file,
    run, key, value) on the first bad point, before anything runs or is written."""
    file = spec.source
    where = f"{file}: " if file else ""
    base_path = resolve_base(spec.base, file)
    raw = read_toml(base_path)
    base = case_from_dict(raw, str(base_path))
    all_keys = list(spec.common) + varied_keys(spec)
    for key in all_keys:
        _check_key(key, base, file)
    runs = []
    seen: dict[str, int] = {}
    for index, (name, point) in enumerate(_points(spec)):
        slug = re.sub(r"[^A-Za-z0-9.+=-]+", "_", name) if name else _slug(point)
        rid = f"{index:03d}-{slug}"
        overrides = {**spec.common, **point}
        label = f"run {rid} ({', '.join(f'{k} = {v!r}' for k, v in point.items())})"
        try:
            data = apply_overrides(raw, overrides)
            case = case_from_dict(data, str(base_path))
            check_case(case)
        except CaseError as err:
            raise CaseError(f"{where}{label}: {err}") from None
        if name is not None and name in seen:
            raise CaseError(f"{where}[runs] two runs are named {name!r}; give each its own name")
        seen[name or rid] = index
        runs.append(PlannedRun(index, rid, point, case, dump_case(case)))
    return runs
