"""Shared fixtures, and the test processes' CPU thread count."""
import os

import pytest

from cudasim_setup import run_on_backends

# one numba thread per test process (the CPU backend's default, backend/device.py
# default_threads): the pytest-xdist workers take one core each, so a second thread
# only oversubscribes the machine, and the kernels' parallel (prange) wrappers, whose
# first compile costs 4-7x the serial one's, are compiled only by the tests that ask for
# them (tests/test_launcher.py, tests/test_gas_kernels_layout.py).  Subprocesses
# (CUDA-simulator parity, CLI runs, MPI ranks) inherit it.
os.environ.setdefault("GRANULAB_THREADS", "1")


@pytest.fixture
def on_backends():
    """``on_backends(fn, *args)`` -> (CPU result, CUDA-simulator result) of the test
    module's function ``fn(be, *args)`` (see tests/cudasim_setup.py)."""
    return run_on_backends
