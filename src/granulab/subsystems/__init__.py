"""Subsystems: the parts of a run behind one protocol (:mod:`.base`), today's ones in
:mod:`.core`; declared fields to storage in :mod:`.fields`; ``docs/fields.md`` from
:mod:`.reference`.

Importing this package registers the built-in subsystems in :data:`SUBSYSTEMS` (run
order: ``dem``, ``agglomerates``, ``gas``, ``coupling``, ``spray``, ``particle_flow``,
``wet``, ``probes``, ``thermal``, then ``ledgers``).  A new
subsystem is a module with a :class:`Subsystem` subclass decorated with
:func:`register_subsystem` plus its import line below.
"""
from __future__ import annotations

from .base import (HOOKS, LOCATIONS, SUBSYSTEMS, FieldSpec, Outputs, RunContext, Subsystem,
                   SubsystemProtocol, register_subsystem)
from .build import build_subsystems
from . import core  # noqa: F401  (registers dem, gas, coupling, spray, particle_flow, probes)
from . import wet  # noqa: F401,E402  (registers wet, before probes)
from . import ledgers  # noqa: F401,E402  (registers ledgers, last)
from . import thermal  # noqa: F401,E402  (registers thermal, before the ledgers)

__all__ = ["HOOKS", "LOCATIONS", "SUBSYSTEMS", "FieldSpec", "Outputs", "RunContext", "Subsystem",
           "SubsystemProtocol", "build_subsystems", "register_subsystem"]
