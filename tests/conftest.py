"""Shared fixtures, and the test processes' CPU thread count."""
import os

import pytest

from cudasim_setup import run_on_backends

# one numba thread per test process (the CPU backend's default, backend/device.py
# default_threads): the pytest-xdist workers take one core each, so a second thread
# only oversubscribes the machine (a parallel region waits for a descheduled thread),
# and the kernels' parallel (prange) wrappers are compiled only by the tests that ask
# for threads (tests/test_launcher.py, tests/test_gas_kernels_layout.py).  Subprocesses
# (CUDA-simulator parity, CLI runs, MPI ranks) inherit it.
os.environ.setdefault("GRANULAB_THREADS", "1")
# model constants are baked into the CPU kernels only by tests/test_kernel_constants.py
# (which sets the threshold itself and checks baked == run-time arguments bit for bit):
# elsewhere each large grid's model combination would cost its own first compile of the
# momentum predictor (15-40 s each on a cold cache) for no extra coverage
os.environ.setdefault("GRANULAB_BAKE_ABOVE", str(2 ** 62))


#: the longest test files (cold cache, 2 workers: 540 ... 40 s), handed out first: pytest-xdist
#: ``--dist loadfile`` gives a free worker the next file in collection order, so a long file
#: collected late (alphabetically) left one core idle at the end while it ran alone
SLOW_FIRST = ("test_cli_run.py", "test_study.py", "test_fluidisation_sweep.py", "test_apparatus.py",
              "test_parallel_wet.py", "test_parallel_spray.py", "test_parallel.py", "test_coupling.py",
              "test_parallel_flow.py", "test_parallel_droplets.py", "test_liquid_bridge.py",
              "test_parallel_thermal.py", "test_geometry_wall_distance.py", "test_cfd_cudasim.py",
              "test_thermal_run.py")


def pytest_collection_modifyitems(config, items):
    """The files of :data:`SLOW_FIRST` first, in that order; the rest as collected (a
    stable sort: tests keep their order within a file)."""
    rank = {name: k for k, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture
def on_backends():
    """``on_backends(fn, *args)`` -> (CPU result, CUDA-simulator result) of the test
    module's function ``fn(be, *args)`` (see tests/cudasim_setup.py)."""
    return run_on_backends
