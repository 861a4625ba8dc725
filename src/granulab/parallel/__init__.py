"""One simulation over several MPI processes: spatial domain decomposition of the
particles (:mod:`.decomposition`, :mod:`.domain`), a replicated gas with rank-summed
coupling sources (:mod:`.gas`) and a run loop that gathers the output on rank 0
(:mod:`.simulation`); or the gas cells split over the ranks too (``[parallel] gas =
"slabs"``): slabs of cells and their halos (:mod:`.cells`), the distributed pressure solve
(:mod:`.pressure`), the gas step on slabs (:mod:`.slabgas`) and the coupling on them
(:mod:`.slabcoupling`).  docs/parallel.md describes what is split and what is not yet.

``mpirun -n N granulab run CASE`` routes here when :func:`world_size` is above 1; mpi4py
is imported only then, so single-process runs never touch MPI.
"""
from __future__ import annotations

import os

#: environment variables the MPI launchers set to the number of ranks (Open MPI, PMIx,
#: MPICH/Hydra and Intel MPI)
SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS")


#: the BLAS libraries' thread-count variables (OpenBLAS, numpy's and scipy's; MKL)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread_per_rank() -> None:
    """Under an MPI launcher, one BLAS thread per rank unless the user set one: the ranks
    already take the cores, and a multithreaded BLAS in every rank oversubscribes them (its
    threads spin while the ranks wait in MPI calls: the distributed pressure solve's dense
    coarse factorisation took 0.25 s a gas step on 2 ranks of a 2-core machine, 4x the
    run's whole gas step with one thread).  Called before numpy is imported (granulab's
    ``__init__``); a one-process run is left alone."""
    if world_size() > 1:
        for name in BLAS_THREAD_VARIABLES:
            os.environ.setdefault(name, "1")


def world_size() -> int:
    """Number of MPI ranks this process was launched with (1 outside mpirun/mpiexec),
    read from the launcher's environment without initialising MPI."""
    for name in SIZE_VARIABLES:
        v = os.environ.get(name)
        if v and v.isdigit():
            return int(v)
    return 1
