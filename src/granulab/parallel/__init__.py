"""One simulation over several MPI processes: spatial domain decomposition of the
particles (:mod:`.decomposition`, :mod:`.domain`), a replicated gas with rank-summed
coupling sources (:mod:`.gas`) and a run loop that gathers the output on rank 0
(:mod:`.simulation`); the first pieces of the gas cells split over the ranks, not used by
runs yet: slabs of cells and their halos (:mod:`.cells`), the distributed pressure solve
(:mod:`.pressure`), the gas step on slabs (:mod:`.slabgas`).  docs/parallel.md describes what is split and what is not yet.

``mpirun -n N granulab run CASE`` routes here when :func:`world_size` is above 1; mpi4py
is imported only then, so single-process runs never touch MPI.
"""
from __future__ import annotations

import os

#: environment variables the MPI launchers set to the number of ranks (Open MPI, PMIx,
#: MPICH/Hydra and Intel MPI)
SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS")


def world_size() -> int:
    """Number of MPI ranks this process was launched with (1 outside mpirun/mpiexec),
    read from the launcher's environment without initialising MPI."""
    for name in SIZE_VARIABLES:
        v = os.environ.get(name)
        if v and v.isdigit():
            return int(v)
    return 1
