"""The subsystem protocol: the parts of a run (DEM, gas, coupling, spray, probes, ...).

A run is an ordered list of subsystems (:data:`SUBSYSTEMS`, name -> class).  Each one

* **declares its fields** (:class:`FieldSpec`: name, location, trailing shape, dtype,
  unit, description, whether it goes to ``results.h5`` and the ``.vtp`` series, whether it
  is checkpointed).  A declared per-particle field is allocated on the
  :class:`~granulab.dem.state.ParticleState` (and from then on re-sorted, resized at
  pour/outlets and restored with the others), written to every checkpoint, to the
  ``particles`` snapshots of ``results.h5`` (``results=True``), to the ``.vtp`` series
  (``vtk``), read back by :meth:`granulab.Results.particles` and listed in
  ``docs/fields.md`` (:mod:`granulab.subsystems.reference`) without further code;
* **builds itself** from its case section: ``cls.build(case, ctx)`` returns the instance,
  or None when the case does not use it (a DEM-only case has no gas);
* **receives the scheduled hooks** of the run loop (:class:`~granulab.simulation.Simulation`),
  each called on every subsystem in list order:

  ======================== ===========================================================
  ``at_open(out)``          results directory opened (fresh run or resume)
  ``at_start()``            fresh run only, before the first output: initial forces
  ``before_dem_step(k)``    before DEM step k (k = steps done); returns True when it
                            advanced the gas (the coupling's exchange)
  ``after_gas_step(k)``     after a gas step, still before DEM step k
  (the DEM step)            the ``dem`` subsystem's :meth:`advance`; clock t = k dt
  ``after_dem_step(k, t)``  after DEM step k (k now counts it), t = k dt [s]
  ``stats()``               columns of the stats row (stats.csv, series ``dem``)
  ``at_output(out, t, i)``  every ``run.output_interval``: events, attributes, own
                            snapshot groups (the particle snapshot is the loop's)
  ``at_checkpoint()``       (arrays, meta) to save; meta keys are top-level keys of the
                            checkpoint's meta, arrays names must be unique over the run
  ``restore(arrays, meta)`` from a checkpoint (after the particle state is loaded)
  ``at_end()``              once, after the last step and the final checkpoint
  ======================== ===========================================================

The loop keeps today's order of operations exactly (one gas step every ``substeps``
DEM steps before the DEM step; spray, particle flow, probes after it; output, then
checkpoint), so the refactor changes no result (benchmarks/bitwise_compare.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, Mapping, Protocol, runtime_checkable

import numpy as np

from ..ledger import Ledger

__all__ = ["FieldSpec", "LOCATIONS", "Outputs", "RunContext", "Subsystem", "SubsystemProtocol",
           "SUBSYSTEMS", "register_subsystem", "HOOKS"]

Location = Literal["per_particle", "per_cell", "per_wall_cell", "per_pair", "global"]
#: where a field lives: one row per particle, gas cell, wall-adjacent gas cell, contact
#: pair, or one value for the run
LOCATIONS: tuple[str, ...] = ("per_particle", "per_cell", "per_wall_cell", "per_pair", "global")


@dataclass(frozen=True)
class FieldSpec:
    """One declared field of a subsystem.

    ``shape`` is the trailing shape (after the location's leading axis); entries may be
    names (``"KW"``) where the size depends on the case, for the documentation only --
    the framework allocates fields with integer shapes.  ``vtk``: False (not in the
    ``.vtp`` series), True (under its own name), a name, or ``{vtk name: column}`` for
    columns of a 2-D field.  ``fill``: value of new particles (pour) and of particles
    restored from a checkpoint that predates the field.
    """

    name: str
    location: Location
    shape: tuple[int | str, ...] = ()
    dtype: Any = np.float64
    unit: str = "-"
    description: str = ""
    results: bool = False
    vtk: bool | str | Mapping[str, int] = False
    checkpointed: bool = True
    fill: float = 0.0

    def __post_init__(self):
        if self.location not in LOCATIONS:
            raise ValueError(f"field {self.name!r}: location {self.location!r} is not one of {LOCATIONS}")
        if not self.name.isidentifier():
            raise ValueError(f"field name {self.name!r} must be a Python identifier")
        object.__setattr__(self, "shape", tuple(self.shape))

    @property
    def concrete(self) -> bool:
        """True when every entry of ``shape`` is an integer (allocatable)."""
        return all(isinstance(s, (int, np.integer)) for s in self.shape)

    def vtk_arrays(self, host: np.ndarray) -> dict[str, np.ndarray]:
        """The point arrays this field contributes to a ``.vtp`` file."""
        if self.vtk is False:
            return {}
        if self.vtk is True:
            return {self.name: host}
        if isinstance(self.vtk, str):
            return {self.vtk: host}
        return {name: host[:, col] for name, col in self.vtk.items()}

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (results.h5 attribute ``fields``, docs)."""
        return {"name": self.name, "location": self.location,
                "shape": [s if isinstance(s, str) else int(s) for s in self.shape],
                "dtype": np.dtype(self.dtype).name, "unit": self.unit,
                "description": self.description, "results": self.results,
                "vtk": (sorted(self.vtk_arrays(np.zeros((1, 64)))) if not isinstance(self.vtk, bool)
                        else ([self.name] if self.vtk else [])),
                "checkpointed": self.checkpointed}


@dataclass
class Outputs:
    """What ``at_open``/``at_output`` get: the results directory, the open
    :class:`~granulab.io.ResultsStore` (None with ``output.hdf5 = false``), whether the
    ``.vtp``/``.vtr`` series are written, and for a resumed run the restart time [s]."""

    out_dir: Path
    store: Any = None
    vtk: bool = False
    restart_time: float | None = None

    @property
    def resuming(self) -> bool:
        return self.restart_time is not None


class RunContext:
    """Shared by the subsystems of one run: the case, the backend, the DEM time step and
    the subsystems built so far (by name, in build order)."""

    def __init__(self, case, backend, dt: float):
        self.case = case
        self.backend = backend
        self.dt = float(dt)
        self.subsystems: dict[str, Subsystem] = {}
        self.outputs: Outputs | None = None
        self.ledgers: dict[str, Ledger] = {}

    def ledger(self, name: str, unit: str) -> Ledger:
        """The run's conservation ledger ``name`` [``unit``], created on first use
        (:mod:`granulab.ledger`); the ``ledgers`` subsystem writes and checkpoints it."""
        led = self.ledgers.get(name)
        if led is None:
            led = self.ledgers[name] = Ledger(name, unit)
        elif led.unit != unit:
            raise ValueError(f"ledger {name!r} is in {led.unit!r}, not {unit!r}")
        return led

    def get(self, name: str):
        """The built subsystem ``name`` (None when inactive or not built yet)."""
        return self.subsystems.get(name)

    @property
    def state(self):
        """The particle state (of the ``dem`` subsystem)."""
        return self.subsystems["dem"].state


@runtime_checkable
class SubsystemProtocol(Protocol):
    """The structural type the run loop relies on (see the module docstring)."""

    name: ClassVar[str]

    def fields(self) -> list[FieldSpec]: ...
    def at_open(self, out: Outputs) -> None: ...
    def at_start(self) -> None: ...
    def before_dem_step(self, step: int) -> bool | None: ...
    def after_gas_step(self, step: int) -> None: ...
    def after_dem_step(self, step: int, time: float) -> None: ...
    def stats(self) -> dict[str, float]: ...
    def at_output(self, out: Outputs, time: float, index: int) -> None: ...
    def at_checkpoint(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]: ...
    def restore(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None: ...
    def at_end(self) -> None: ...


#: the scheduled hooks, in the order of a run (see the module docstring)
HOOKS = ("at_open", "at_start", "before_dem_step", "after_gas_step", "after_dem_step", "stats",
         "at_output", "at_checkpoint", "restore", "at_end")


class Subsystem:
    """Base class with no-op hooks: a subsystem overrides only what it needs; the loop
    calls a hook only on the subsystems that override it (no per-step cost otherwise).

    Class attributes: ``name`` (registry key, also the prefix convention for its
    checkpoint arrays) and ``FIELDS`` (its declarations; :meth:`fields` may narrow them
    to what the case uses, :meth:`declared_fields` lists them all for the docs)."""

    name: ClassVar[str] = ""
    FIELDS: ClassVar[tuple[FieldSpec, ...]] = ()

    @classmethod
    def build(cls, case, ctx: RunContext) -> "Subsystem | None":
        """The instance for ``case`` or None when the case does not use it."""
        raise NotImplementedError

    @classmethod
    def declared_fields(cls) -> tuple[FieldSpec, ...]:
        return cls.FIELDS

    def fields(self) -> list[FieldSpec]:
        return list(self.FIELDS)

    def at_open(self, out: Outputs) -> None:
        return None

    def at_start(self) -> None:
        return None

    def before_dem_step(self, step: int) -> bool | None:
        return None

    def after_gas_step(self, step: int) -> None:
        return None

    def after_dem_step(self, step: int, time: float) -> None:
        return None

    def stats(self) -> dict[str, float]:
        return {}

    def at_output(self, out: Outputs, time: float, index: int) -> None:
        return None

    def at_checkpoint(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return {}, {}

    def restore(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
        return None

    def at_end(self) -> None:
        return None

    def overrides(self, hook: str) -> bool:
        """Whether this subsystem implements ``hook`` (not the base class's no-op)."""
        return getattr(type(self), hook) is not getattr(Subsystem, hook)


#: name -> subsystem class, in run order (the loop drives them in this order)
SUBSYSTEMS: dict[str, type[Subsystem]] = {}
#: the subsystem that stays last in the run order (registered without ``before``, a
#: subsystem goes just before it)
LAST = "ledgers"


def register_subsystem(cls: type[Subsystem] | None = None, *, before: str | None = None):
    """Class decorator: add ``cls`` to :data:`SUBSYSTEMS` under ``cls.name``, at the end
    (before :data:`LAST`, the ledgers) or just before the subsystem ``before`` (e.g. ``before="probes"``: the probes then
    see what the new subsystem did in the same step)."""

    def add(c: type[Subsystem]) -> type[Subsystem]:
        if not c.name:
            raise ValueError(f"{c.__name__}: a subsystem needs a class attribute `name`")
        items = [(k, v) for k, v in SUBSYSTEMS.items() if k != c.name]
        if before is None and c.name != LAST and LAST in SUBSYSTEMS:
            before_ = LAST  # the ledgers stay last: they read what every other subsystem moved
        else:
            before_ = before
        if before_ is None:
            items.append((c.name, c))
        else:
            names = [k for k, _ in items]
            if before_ not in names:
                raise ValueError(f"register_subsystem({c.name!r}, before={before!r}): no such "
                                 f"subsystem; registered: {names}")
            items.insert(names.index(before_), (c.name, c))
        SUBSYSTEMS.clear()
        SUBSYSTEMS.update(items)
        return c

    return add if cls is None else add(cls)


@dataclass
class HookLists:
    """The subsystems that implement each hook, in run order (built once per run)."""

    by_hook: dict[str, list[Subsystem]] = field(default_factory=dict)

    @classmethod
    def of(cls, subsystems: list[Subsystem]) -> "HookLists":
        return cls({h: [s for s in subsystems if s.overrides(h)] for h in HOOKS})

    def __getitem__(self, hook: str) -> list[Subsystem]:
        return self.by_hook[hook]
