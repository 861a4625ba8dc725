"""Device selection and the array namespace (DESIGN.md §1).

Three targets share one source:

* ``cpu``     -- Numba, ``prange`` over all cores, arrays are NumPy;
* ``cuda``    -- numba-cuda kernels, arrays are CuPy (extra ``granulab[cuda]``);
* ``cudasim`` -- numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1`` must be set before
  numba is imported); arrays are NumPy.  Used by the tests for CPU/GPU parity.
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

DEVICES = ("auto", "cpu", "cuda", "cudasim")


class DeviceError(RuntimeError):
    """The requested device cannot be used on this machine."""


SMALL_SYSTEM = 10_000  #: particles below which OpenMP's cheap thread wake-up wins
_layer_chosen = False


def prefer_threading_layer(n_particles: int) -> None:
    """Choose numba's CPU threading layer for a system of ``n_particles`` (first call
    wins; an explicit NUMBA_THREADING_LAYER(_PRIORITY) in the environment always wins).

    Measured on 2 vCPUs, numba 0.68: OpenMP wakes its threads for a parallel loop in ~3 us,
    TBB in ~20 us, so small, launch-bound systems run faster on OpenMP (the 3000-particle
    default case: 62 vs 77-90 s per simulated second); TBB balances the uneven particle
    work of large systems better (20 000-particle bed: 3.0 vs 2.8 M particle-steps/s).
    Must happen before the first parallel loop (``numba.set_num_threads`` starts the pool).
    """
    global _layer_chosen
    if _layer_chosen or os.environ.get("NUMBA_THREADING_LAYER") or \
            os.environ.get("NUMBA_THREADING_LAYER_PRIORITY"):
        return
    import numba

    small = ["omp", "tbb", "workqueue"]
    large = ["tbb", "omp", "workqueue"]
    numba.config.THREADING_LAYER_PRIORITY = small if n_particles < SMALL_SYSTEM else large
    _layer_chosen = True


def cudasim_enabled() -> bool:
    """True when numba's CUDA simulator is switched on for this process."""
    return os.environ.get("NUMBA_ENABLE_CUDASIM", "0") == "1"


def cuda_available() -> bool:
    """True when a real CUDA device and CuPy are usable."""
    if cudasim_enabled():
        return False
    try:
        from numba import cuda

        if not cuda.is_available():
            return False
        import cupy  # noqa: F401
    except Exception:  # pragma: no cover - depends on the machine
        return False
    return True


@dataclass
class Backend:
    """One execution target: its name, array module and thread count.

    Attributes
    ----------
    name : 'cpu' | 'cuda' | 'cudasim'
    xp : numpy or cupy module used for every state array
    threads : CPU threads used by ``prange`` (1 for GPU targets' host side)
    """

    name: str
    xp: ModuleType
    threads: int = 1
    _info: dict = field(default_factory=dict)

    @property
    def is_gpu_target(self) -> bool:
        """True for the CUDA kernels (real or simulated)."""
        return self.name in ("cuda", "cudasim")

    def zeros(self, shape: Any, dtype: Any = np.float64):
        return self.xp.zeros(shape, dtype=dtype)

    def asarray(self, a: Any, dtype: Any = None):
        """Host (NumPy) array -> device array (copy on GPU)."""
        return self.xp.asarray(a, dtype=dtype)

    def to_host(self, a: Any) -> np.ndarray:
        """Device array -> NumPy array (copy from GPU; no copy on CPU)."""
        if self.name == "cuda":
            return a.get()
        return np.asarray(a)

    def synchronize(self) -> None:
        if self.name == "cuda":
            import cupy

            cupy.cuda.get_current_stream().synchronize()

    def describe(self) -> dict:
        """Machine-readable description for logs and benchmark JSON."""
        d = {"device": self.name, "threads": self.threads}
        d.update(self._info)
        return d


_BACKENDS: dict[str, Backend] = {}


#: environment variables the MPI launchers set to the number of ranks on this node
#: (Open MPI, MPICH/Hydra, PMI)
LOCAL_RANK_VARIABLES = ("OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "PMI_LOCAL_SIZE")


def local_ranks() -> int:
    """MPI ranks on this node, from the launcher's environment (1 outside one)."""
    for name in LOCAL_RANK_VARIABLES:
        v = os.environ.get(name, "")
        if v.isdigit() and int(v) > 0:
            return int(v)
    return 1


def default_threads() -> int:
    """The CPU backend's thread count when the caller names none: ``GRANULAB_THREADS``
    from the environment if set (1 .. NUMBA_NUM_THREADS), else numba's
    ``NUMBA_NUM_THREADS`` (all cores) shared by the MPI ranks on this node (the
    launcher's local rank count: ranks x threads = cores).  The test suite sets it to 1:
    its pytest-xdist workers already take one core each."""
    import numba

    most = int(numba.config.NUMBA_NUM_THREADS)
    raw = os.environ.get("GRANULAB_THREADS", "").strip()
    if not raw:
        return max(1, most // local_ranks())
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if not 1 <= n <= most:
        raise DeviceError(f"environment variable GRANULAB_THREADS = {raw!r}: allowed a whole "
                          f"number from 1 to {most} (NUMBA_NUM_THREADS)")
    return n


def get_backend(device: str = "auto", threads: int | None = None) -> Backend:
    """Return the backend for ``device`` ('auto' | 'cpu' | 'cuda' | 'cudasim').

    'auto' picks 'cuda' when a GPU and CuPy are present, else 'cpu' (or 'cudasim'
    when the simulator is switched on for this process).
    """
    if device not in DEVICES:
        raise DeviceError(f"unknown device {device!r}; allowed: {', '.join(DEVICES)}")
    if device == "auto":
        device = "cudasim" if cudasim_enabled() else ("cuda" if cuda_available() else "cpu")
    if device == "cudasim" and not cudasim_enabled():
        raise DeviceError(
            "device 'cudasim' needs NUMBA_ENABLE_CUDASIM=1 in the environment before start-up"
        )
    if device == "cuda" and not cuda_available():
        raise DeviceError(
            "device 'cuda' requested but no CUDA GPU with CuPy is usable here "
            "(install granulab[cuda] on a machine with an NVIDIA driver), or use --device cpu"
        )
    if device == "cpu" and cudasim_enabled():
        raise DeviceError("device 'cpu' is unavailable while NUMBA_ENABLE_CUDASIM=1 "
                          "(the CUDA simulator process runs every kernel as Python)")
    key = f"{device}:{threads}"
    if key in _BACKENDS:
        return _BACKENDS[key]
    if device == "cpu":
        import numba

        prefer_threading_layer(0)  # unless a caller chose for its system size already
        n = threads or default_threads()
        numba.set_num_threads(int(n))
        # the kernels' parallel wrappers loop over chunks of indices (backend.launcher,
        # GRANULAB_PRANGE_CHUNK): the threads take them one at a time.  Results are
        # unchanged: every index is computed independently.
        numba.set_parallel_chunksize(1)
        be = Backend("cpu", np, int(n))
    elif device == "cudasim":
        be = Backend("cudasim", np, 1)
    else:  # pragma: no cover - needs a GPU
        import cupy
        from numba import cuda

        dev = cuda.get_current_device()
        be = Backend("cuda", cupy, 1, {"gpu": dev.name.decode() if isinstance(dev.name, bytes) else str(dev.name)})
    _BACKENDS[key] = be
    log.debug("backend %s", be.describe())
    return be
