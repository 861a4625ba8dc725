"""Apparatus registry (config keyword -> builder), parameter checks and
:func:`resolve_apparatus` (a case's ``[apparatus]`` section -> :class:`Apparatus`).

Unknown names are errors listing the valid ones (DESIGN.md principle 3); an unknown
parameter lists the builder's parameters with their defaults and units, read from its
signature and from the ``name : text [unit]`` lines of its docstring.
"""
from __future__ import annotations

import inspect
import math
import re
import weakref
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import CaseError
from .base import Apparatus
from .beds import flat_bed, spouted_bed, top_spray
from .coaters import bottom_spray, rotor, wurster
from .stl import resolve_path, stl_vessel

APPARATUS: dict[str, Callable[..., Apparatus]] = {
    "flat_bed": flat_bed,
    "top_spray": top_spray,
    "wurster": wurster,
    "spouted_bed": spouted_bed,
    "bottom_spray": bottom_spray,
    "rotor": rotor,
    "stl_vessel": stl_vessel,
}

# builders that read files named by their parameters: checked when the case is resolved
# (the case file's folder is known then), not while the [apparatus] section is parsed
READS_FILES = {"stl_vessel"}

_PARAM_LINE = re.compile(r"^\s+(\w+) : (.*)$")
_UNIT = re.compile(r"\[([^\]]*)\]")


@dataclass(frozen=True)
class Parameter:
    """One builder parameter: name, default, unit and the docstring text."""

    name: str
    default: Any
    unit: str
    text: str

    def __str__(self) -> str:
        d = self.default
        shown = "none" if d is None else repr(list(d) if isinstance(d, tuple) else d)
        return f"{self.name} = {shown} [{self.unit}]"


def get_builder(name: str) -> Callable[..., Apparatus]:
    """The builder registered as ``name``; unknown names list the valid ones."""
    if name not in APPARATUS:
        raise CaseError(f"unknown apparatus {name!r}; allowed: {', '.join(sorted(APPARATUS))}",
                        key="apparatus.type")
    return APPARATUS[name]


def parameters(name: str) -> list[Parameter]:
    """The parameters of apparatus ``name`` in signature order."""
    fn = get_builder(name)
    docs = {}
    for line in (fn.__doc__ or "").splitlines():
        m = _PARAM_LINE.match(line)
        if m:
            u = _UNIT.search(m.group(2))
            docs[m.group(1)] = (u.group(1) if u else "-", m.group(2))
    out = []
    for p in inspect.signature(fn).parameters.values():
        unit, text = docs.get(p.name, ("-", ""))
        out.append(Parameter(p.name, p.default, unit, text))
    return out


def describe_parameters(name: str) -> str:
    """'name = default [unit], ...' of apparatus ``name``."""
    return ", ".join(str(p) for p in parameters(name))


def check_parameter_names(name: str, params: dict) -> None:
    """Refuse a parameter the builder does not take, listing those it does."""
    known = {p.name for p in parameters(name)}
    for k in params:
        if k not in known:
            raise CaseError(f"unknown parameter apparatus.params.{k} of apparatus {name!r}; "
                            f"its parameters (default [unit]): {describe_parameters(name)}",
                            key=f"apparatus.params.{k}")


def build_apparatus(name: str, params: dict | None = None) -> Apparatus:
    """``APPARATUS[name](**params)`` after checking the names."""
    params = dict(params or {})
    check_parameter_names(name, params)
    return get_builder(name)(**params)


def raw_message(err: CaseError) -> str:
    """The message of a CaseError without its 'file: [key] ' prefix."""
    text = str(err)
    if err.file:
        text = text.removeprefix(f"{err.file}: ")
    if err.key:
        text = text.removeprefix(f"[{err.key}] ")
    return text


# --------------------------------------------------------------------------- cases
_CACHE: dict[int, tuple[weakref.ref, tuple, Apparatus]] = {}


def _params_for(case) -> dict:
    """The builder arguments of ``case.apparatus``: its params, the case's gas density
    (the inlet mass flows rho U A must use the solver's rho) and paths from the case
    file's folder."""
    sec = case.apparatus
    params = dict(sec.params)
    names = {p.name for p in parameters(sec.type)}
    if "gas_density" in names and case.gas is not None:
        rho = float(case.gas.density)
        given = params.get("gas_density")
        if given is not None and not math.isclose(float(given), rho, rel_tol=1e-12):
            raise CaseError(f"apparatus.params.gas_density = {given!r} kg/m^3 differs from "
                            f"gas.density = {rho!r} kg/m^3; the inlet mass flows rho U A are "
                            "computed with gas.density, so leave gas_density out",
                            key="apparatus.params.gas_density", file=case.source)
        params["gas_density"] = rho
    if "path" in names:
        params = resolve_path(params, case.source)
    return params


def _check_domain(app: Apparatus, case) -> None:
    lo, hi = np.asarray(case.domain.lo, float), np.asarray(case.domain.hi, float)
    tol = 1e-9 * float(np.max(app.domain_hi - app.domain_lo))
    need = (f"x, y: from <= {app.domain_lo[:2].tolist()} to >= {app.domain_hi[:2].tolist()} m")
    bad = np.any(lo[:2] > app.domain_lo[:2] + tol) or np.any(hi[:2] < app.domain_hi[:2] - tol)
    if case.gas is not None:
        need += (f"; z exactly {app.domain_lo[2]:g} .. {app.domain_hi[2]:g} m (gas inlets on the "
                 "z- face at the distributor, the outlet on the z+ face at the vessel top)")
        bad = bad or abs(lo[2] - app.domain_lo[2]) > tol or abs(hi[2] - app.domain_hi[2]) > tol
    else:
        need += f"; z: from <= {app.domain_lo[2]:g} to >= {app.domain_hi[2]:g} m"
        bad = bad or lo[2] > app.domain_lo[2] + tol or hi[2] < app.domain_hi[2] - tol
    if bad:
        raise CaseError(f"domain lo = {lo.tolist()}, hi = {hi.tolist()} does not fit apparatus "
                        f"{app.name!r}; it needs {need}", key="domain", file=case.source)


def _check_materials(app: Apparatus, case) -> None:
    names = [m.name for m in case.materials]
    pairs = {frozenset(it.materials) for it in case.interactions}
    used = sorted({p.material for p in case.particles} | {p.material for p in case.pour})
    for w in app.walls:
        if w.material not in names:
            raise CaseError(f"wall material {w.material!r} of apparatus {app.name!r} is not "
                            f"defined; materials: {', '.join(names)}",
                            key="apparatus.params.wall_material", file=case.source)
        for a in used:
            if frozenset((a, w.material)) not in pairs:
                raise CaseError(f"missing material pair [{a!r}, {w.material!r}]: the apparatus "
                                "walls need an [[interactions]] entry with every particle "
                                "material", key="interactions", file=case.source)


def resolve_apparatus(case) -> Apparatus | None:
    """The :class:`Apparatus` of ``case.apparatus`` (None without one), checked against the
    case (domain, wall material, interactions) and cached per case object (rebuilt when
    the section or the gas density changes).  Raises :class:`CaseError` naming the file
    and key."""
    sec = getattr(case, "apparatus", None)
    if sec is None:
        return None
    params = _params_for(case)
    key = (sec.type, repr(sorted(params.items())), repr(case.domain), repr(case.materials),
           repr(case.interactions))
    hit = _CACHE.get(id(case))
    if hit is not None and hit[0]() is case and hit[1] == key:
        return hit[2]
    try:
        app = build_apparatus(sec.type, params)
    except CaseError as err:
        raise CaseError(raw_message(err), key=err.key or "apparatus", file=case.source) from None
    except (TypeError, ValueError) as err:
        raise CaseError(f"invalid parameters of apparatus {sec.type!r}: {err}",
                        key="apparatus.params", file=case.source) from None
    _check_domain(app, case)
    _check_materials(app, case)
    cid = id(case)

    def _drop(ref, cid=cid):
        if _CACHE.get(cid, (None,))[0] is ref:
            del _CACHE[cid]

    _CACHE[cid] = (weakref.ref(case, _drop), key, app)
    return app
