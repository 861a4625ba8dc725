"""The study-file schema: pydantic models that a ``STUDY.toml`` maps onto one-to-one.

A study is a base case and the points to run it at::

    name = "default_design_space"
    description = "two gas velocities x three spray rates"
    base = "default"                  # a case file (relative to this file) or a shipped case name
    outputs = ["stats.liquid_sprayed.final", "stats.bed_pressure_drop.mean",
               "summary.bed_height_mean", "analysis.spray_zone.particles_in_zone_mean"]
    # out = "results/studies/mine"    # default results/studies/<name>, relative to the current directory

    [common]                          # overrides applied to every run
    "run.end_time" = 0.05

    [grid]                            # cartesian product of the lists
    "apparatus.params.velocity" = [1.12, 1.4]
    "spray.mass_flow" = [1.0e-5, 1.64e-5, 2.5e-5]

    [[runs]]                          # explicit points (appended after the grid points)
    name = "wet"                      # optional, part of the run's id
    "spray.mass_flow" = 5.0e-5

    [cluster]
    threads_per_worker = 1            # numba threads of each run
    workers = 2                       # default cores // threads_per_worker
    # scheduler = "tcp://10.0.0.1:8786"
    retries = 1
    memory_limit = "auto"

Override keys are dotted case keys (``docs/case-reference.md``): ``run.end_time``,
``apparatus.params.velocity``; list items by index or by name: ``materials.0.density`` =
``materials.alumina.density``, ``domain.hi.2``.  TOML's own dotted keys (unquoted) are
read the same as quoted ones; a table value is merged key by key.  The keys are checked
against the case schema by :func:`granulab.study.plan.plan_runs` before any run starts.

``outputs`` (the columns of summary.csv), three forms:

* ``stats.<column>[.<statistic>]``: a column of the run's stats.csv; statistic ``final``
  (default: the last row), ``initial`` (the first row), ``mean`` (over the second half of
  the run, t >= t_0 + (t_end - t_0)/2, the convention of ``Results.summary``), ``min``,
  ``max``;
* ``summary.<key>``: a key of :meth:`granulab.results.Results.summary` (e.g.
  ``bed_height_mean``, ``bed_pressure_drop_mean``, ``particles``);
* ``analysis.<dotted.path>``: a number in the run's analysis.json (e.g.
  ``analysis.spray_zone.particles_in_zone_mean``; list items by index, ``-1`` the last).

Unknown keys are errors (``extra='forbid'``); :mod:`granulab.study.loader` reports them
with file, key, value and what is allowed.
"""
from __future__ import annotations

import re
from typing import Any

from pydantic import Field, field_validator, model_validator

from ..config.base import Strict

OUTPUT_SOURCES = ("stats", "summary", "analysis")
STATISTICS = ("final", "initial", "mean", "min", "max")


def flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}, "c.d": 2}`` -> ``{"a.b": 1, "c.d": 2}`` (TOML's unquoted dotted
    keys arrive as nested tables; a table value is merged key by key)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            if not v:
                raise ValueError(f"{key}: an empty table sets nothing")
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def parse_output(spec: str) -> tuple[str, str, str]:
    """``"stats.bed_height.mean"`` -> ``("stats", "bed_height", "mean")``,
    ``"summary.particles"`` -> ``("summary", "particles", "")``; ValueError when malformed."""
    source, _, rest = spec.partition(".")
    if source not in OUTPUT_SOURCES or not rest:
        raise ValueError(f"output {spec!r}: use stats.<column>[.final|initial|mean|min|max], "
                         "summary.<key> or analysis.<dotted.path>")
    if source == "stats":
        col, _, stat = rest.rpartition(".")
        if not col or stat not in STATISTICS:
            col, stat = rest, "final"
        return source, col, stat
    return source, rest, ""


class ClusterSection(Strict):
    """Where the runs execute (dask.distributed)."""

    scheduler: str | None = Field(
        None, description="address of a running dask scheduler, e.g. tcp://host:8786 (dask-jobqueue, "
                          "dask-scheduler); default: a LocalCluster on this machine [-]")
    threads_per_worker: int = Field(
        1, ge=1, le=1024, description="numba threads of each run (NUMBA_NUM_THREADS of each LocalCluster "
                                      "worker); every worker runs one simulation at a time [-]")
    workers: int | None = Field(
        None, ge=1, le=4096, description="LocalCluster worker processes [-]; default "
                                         "max(1, cores // threads_per_worker), so that runs do not oversubscribe")
    retries: int = Field(
        1, ge=0, le=20, description="times a run is started again after its worker died (scheduler "
                                    "allowed-failures) or it raised (dask retries) [-]")
    memory_limit: str | int = Field(
        "auto", description="memory limit of each LocalCluster worker: 'auto' (memory / workers), bytes, or "
                            "a size such as '4GiB'; a worker past it is restarted and its run retried [-]")


class StudySpec(Strict):
    """A parameter study: a base case, its run points, the outputs to tabulate."""

    name: str = Field("study", pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$",
                      description="short name: letters, digits, . _ - (results/studies/<name>, the report)")
    description: str = Field("", description="free text")
    base: str = Field(..., min_length=1, description="base case: a TOML file relative to the study file, "
                                                     "or a shipped case name (granulab cases)")
    out: str | None = Field(None, description="output directory, relative to the current directory "
                                              "(default results/studies/<name>)")
    outputs: list[str] = Field(..., min_length=1, description="quantities of summary.csv: stats.<column>"
                               "[.final|initial|mean|min|max], summary.<key>, analysis.<dotted.path>")
    common: dict[str, Any] = Field(default_factory=dict, description="overrides applied to every run "
                                   "(dotted case key -> value)")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="dotted case key -> list of values; "
                                       "the runs are their cartesian product")
    runs: list[dict[str, Any]] = Field(default_factory=list, description="explicit runs: dotted case key "
                                       "-> value, optional name; appended after the grid points")
    cluster: ClusterSection = Field(default_factory=ClusterSection, description="where the runs execute: see [cluster]")

    source: str | None = Field(None, exclude=True, description="file the study was read from")

    @model_validator(mode="before")
    @classmethod
    def _flatten_tables(cls, data):
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for key in ("common", "grid"):
            if isinstance(data.get(key), dict):
                data[key] = flatten(data[key])
        if isinstance(data.get("runs"), list):
            data["runs"] = [flatten(r) if isinstance(r, dict) else r for r in data["runs"]]
        return data

    @field_validator("grid")
    @classmethod
    def _grid_lists(cls, grid: dict[str, list[Any]]):
        for k, v in grid.items():
            if not v:
                raise ValueError(f"grid key {k!r} has an empty list of values; give at least one value")
        return grid

    @field_validator("runs")
    @classmethod
    def _run_names(cls, runs: list[dict[str, Any]]):
        for k, r in enumerate(runs):
            name = r.get("name")
            if name is not None and (not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name)):
                raise ValueError(f"runs.{k}.name must be letters, digits, '.', '_' or '-' (got {name!r}): "
                                 "it names the run's directory")
            if not any(key != "name" for key in r):
                raise ValueError(f"runs.{k} sets no case key; give at least one dotted key = value")
        return runs

    @field_validator("outputs")
    @classmethod
    def _outputs(cls, outputs: list[str]):
        for o in outputs:
            parse_output(o)
        if len(set(outputs)) != len(outputs):
            raise ValueError(f"outputs: duplicate entries in {outputs}")
        return outputs

    @model_validator(mode="after")
    def _some_runs(self):
        if not self.grid and not self.runs:
            raise ValueError("the study has no runs: give a [grid] (dotted case key = [values]) "
                             "and/or [[runs]] tables")
        clash = set(self.common) & (set(self.grid) | {k for r in self.runs for k in r})
        if clash:
            raise ValueError(f"common: keys {sorted(clash)} are also set by [grid] or [[runs]]; set each key in one place")
        return self

    def point_count(self) -> int:
        n = 1
        for v in self.grid.values():
            n *= len(v)
        return (n if self.grid else 0) + len(self.runs)
