"""Generate the case-file reference (docs/case-reference.md) from the pydantic schema."""
from __future__ import annotations

import typing

from pydantic import BaseModel

from . import apparatus_schema, gas_schema, schema, spray_schema, thermal_schema, wet_schema


def _type_name(ann) -> str:
    origin = typing.get_origin(ann)
    if origin is typing.Literal:
        return " / ".join(repr(a) for a in typing.get_args(ann))
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return " or ".join(_type_name(a) for a in typing.get_args(ann) if a is not type(None))
    if origin is list:
        args = typing.get_args(ann)
        return f"list of {_type_name(args[0])}" if args else "list"
    if origin is typing.Annotated:
        return _type_name(typing.get_args(ann)[0])
    return getattr(ann, "__name__", str(ann))


def _constraints(field) -> str:
    out = []
    for m in field.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="),
                          ("min_length", "min length"), ("max_length", "max length")):
            v = getattr(m, attr, None)
            if v is not None:
                out.append(f"{sym} {v}")
    return ", ".join(out)


def model_table(model: type[BaseModel]) -> str:
    rows = ["| key | type | default | allowed | description |", "|---|---|---|---|---|"]
    for name, f in model.model_fields.items():
        if f.exclude:
            continue
        default = "required" if f.is_required() else repr(f.get_default(call_default_factory=True))
        if len(default) > 40:
            default = default[:37] + "..."
        rows.append(f"| `{name}` | {_type_name(f.annotation)} | {default} | {_constraints(f)} | "
                    f"{(f.description or '').replace('|', '/')} |")
    return "\n".join(rows)


SECTIONS = [
    ("[case]", schema.CaseInfo), ("[run]", schema.RunSettings), ("[domain]", schema.Domain),
    ("[dem]", schema.DEMSettings), ("[[materials]]", schema.MaterialSpec),
    ("[[interactions]]", schema.InteractionSpec),
    ("[[walls]] type = \"plane\"", schema.PlaneWall), ("[[walls]] type = \"cylinder\"", schema.CylinderWall),
    ("[[walls]] type = \"frustum\" / \"cone\"", schema.FrustumWall), ("[[walls]] type = \"disk\"", schema.DiskWall),
    ("[[walls]] type = \"box\"", schema.BoxWall), ("[[walls]] type = \"mesh\"", schema.MeshWall),
    ("walls: motion = { ... }", schema.Motion), ("[[particles]]", schema.ParticleBlock),
    ("size = { ... }", schema.SizeSpec), ("region = { ... }", schema.RegionSpec),
    ("particles: transform = { ... }", schema.TransformSpec), ("[from_run]", schema.FromRunSpec),
    ("[[pour]]", schema.PourSpec), ("[[outlets]]", schema.OutletSpec), ("[output]", schema.OutputSettings),
    ("[gas]", gas_schema.GasSection), ("[gas.numerics]", gas_schema.GasNumerics),
    ("[[gas.boundaries]] type = \"inlet\"", gas_schema.InletSpec),
    ("[[gas.boundaries]] type = \"outlet\"", gas_schema.GasOutletSpec),
    ("[[gas.boundaries]] type = \"wall\"", gas_schema.GasWallSpec),
    ("[[gas.boundaries]] type = \"moving_wall\"", gas_schema.MovingWallSpec),
    ("gas.boundaries: region = { ... }", gas_schema.FaceRegion), ("[[gas.jets]]", gas_schema.JetSpec),
    ("[coupling]", gas_schema.CouplingSection),
    ("[apparatus]", apparatus_schema.ApparatusSection),
    ("[spray]", spray_schema.SpraySection), ("spray.zone = { ... }", spray_schema.ZoneSpec),
    ("[[spray.nozzles]]", spray_schema.NozzleSpec), ("[spray.droplets]", spray_schema.DropletSpec),
    ("[analysis]", spray_schema.AnalysisSection),
    ("[[analysis.compartments]]", spray_schema.CompartmentSpec),
    ("[parallel]", schema.ParallelSettings),
    ("[thermal]", thermal_schema.ThermalSection),
    ("[wet]", wet_schema.WetSection),
]


def case_reference_markdown() -> str:
    parts = ["# Case-file reference", "",
             "Generated from the schema (`granulab.config.schema`; regenerate with "
             "`python -m granulab.config.reference > docs/case-reference.md`). SI units throughout. "
             "Unknown keys are errors; every error names the file, the key, the value and what is allowed.", ""]
    for title, model in SECTIONS:
        parts += [f"## {title}", "", (model.__doc__ or "").strip().splitlines()[0] if model.__doc__ else "", "",
                  model_table(model), ""]
    return "\n".join(parts)


if __name__ == "__main__":  # pragma: no cover
    print(case_reference_markdown())
