"""Kernel launches bind their arguments by name: a missing, unknown or positional
argument is an error at launch, before anything compiles or runs.  Compiles take turns
between the processes sharing a kernel cache."""
from __future__ import annotations

import contextlib

import numpy as np
import pytest

from granulab.backend import get_backend, kernel
from granulab.backend.launcher import KernelArgumentError


@kernel
def _axpy_body(i, a, x, y, out):
    out[i] = a * x[i] + y[i]


BE = get_backend("cpu")


def test_named_arguments_are_bound_in_the_body_order():
    x, y, out = np.arange(5.0), np.ones(5), np.zeros(5)
    # keyword order differs from the body's: binding is by name
    _axpy_body(BE, 5, out=out, y=y, x=x, a=2.0, serial=True)
    np.testing.assert_array_equal(out, 2.0 * x + 1.0)
    assert _axpy_body.bind({"out": out, "y": y, "x": x, "a": 2.0}) == (2.0, x, y, out)


@pytest.mark.parametrize("named, words", [
    ({"a": 1.0, "x": None, "y": None}, ["missing out"]),
    ({"a": 1.0, "x": None, "y": None, "out": None, "z": None}, ["unknown z"]),
    ({"a": 1.0, "xs": None, "y": None, "out": None}, ["missing x", "unknown xs"]),
])
def test_a_name_mismatch_is_an_error_naming_it(named, words):
    with pytest.raises(KernelArgumentError) as ei:
        _axpy_body(BE, 5, **named)
    msg = str(ei.value)
    assert "_axpy_body" in msg and "it takes a, x, y, out" in msg
    for w in words:
        assert w in msg, msg


def test_positional_arguments_are_refused():
    x = np.zeros(3)
    with pytest.raises(KernelArgumentError, match="by name"):
        _axpy_body(BE, 3, *(1.0, x, x, x))


def test_every_launch_in_the_package_names_its_arguments():
    # the whole package is written this way: no kernel call passes arrays by position
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "src" / "granulab"
    kernels, calls = set(), []
    trees = {p: ast.parse(p.read_text()) for p in root.rglob("*.py")}
    for tree in trees.values():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any(
                    (d.func if isinstance(d, ast.Call) else d).__dict__.get("id") == "kernel"
                    for d in node.decorator_list):
                kernels.add(node.name)
    assert {"dem_force_body", "dem_gather_body", "momentum_predictor"} <= kernels
    for p, tree in trees.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                if name in kernels and len(node.args) > 2:
                    calls.append(f"{p.name}:{node.lineno} {name}")
    assert not calls, calls


def test_compiles_take_turns_through_the_cache_lock(monkeypatch):
    """Processes sharing a kernel cache (the MPI ranks) compile in turn: numba's compile
    path -- argument types without machine code yet: a compile or a cache load -- runs
    holding the wrapper's lock file in the cache folder, so the other ranks then load
    what the first saved; a call of known types does not touch the lock.  (Issue 17: 2 ranks compiling
    every kernel at once took 189 s on a cold cache, one process 98 s.)"""
    from granulab.backend import launcher

    turns = []
    real = launcher._compile_turn

    @contextlib.contextmanager
    def counted(name):
        turns.append(launcher._cache_root() / "locks" / f"{name}.lock")
        with real(name):
            yield

    monkeypatch.setattr(launcher, "_compile_turn", counted)
    x, y, out = np.arange(4.0), np.ones(4), np.zeros(4)
    _axpy_body(BE, 4, a=1.0, x=x, y=y, out=out, serial=True)
    n = len(turns)
    _axpy_body(BE, 4, a=1.0, x=x, y=y, out=out, serial=True)
    assert len(turns) == n  # known types: no lock
    xi = np.arange(4, dtype=np.int32)
    _axpy_body(BE, 4, a=1.0, x=xi, y=y, out=out, serial=True)  # new types: in turn
    assert len(turns) == n + 1 and turns[-1].is_file() and "_axpy_body" in turns[-1].name
    np.testing.assert_array_equal(out, xi + 1.0)


@kernel
def _square_body(i, x, out):
    out[i] = x[i] * x[i]


def test_parallel_and_serial_wrappers_agree_and_both_are_cached():
    # the parallel wrapper is a prange over chunks calling the serial loop: every index
    # once for any chunk size, the same numbers as the serial launch; and both wrappers
    # are saved in the kernel cache (numba refuses to cache a function that uses dynamic
    # globals, e.g. its chunk-size functions, with only a warning: every process would
    # compile it again)
    import glob
    import os
    import warnings

    from numba.core.errors import NumbaWarning

    be = get_backend("cpu", 2)
    x = np.arange(1000.0)
    ref = np.zeros_like(x)
    _square_body(be, 1000, serial=True, x=x, out=ref)
    assert np.array_equal(ref, x * x)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NumbaWarning)
        for n, chunk in ((1000, None), (1000, 1), (1000, 7), (999, 128), (3, 1000)):
            out = np.full_like(x, -1.0)
            _square_body(be, n, serial=False, chunk=chunk, x=x, out=out)
            assert np.array_equal(out[:n], ref[:n]) and np.all(out[n:] == -1.0), (n, chunk)
    mod = _square_body.wrapper("cpu")
    cached = glob.glob(os.path.join(os.path.dirname(mod.__file__), "__pycache__",
                                    os.path.basename(mod.__file__)[:-3] + ".launch*.nbi"))
    names = {os.path.basename(p).split(".")[1].split("-")[0] for p in cached}
    assert names == {"launch", "launch_range"}, cached


def test_granulab_threads_sets_the_default_thread_count(monkeypatch):
    import numba

    from granulab.backend.device import DeviceError, default_threads

    most = int(numba.config.NUMBA_NUM_THREADS)
    monkeypatch.delenv("GRANULAB_THREADS", raising=False)
    assert default_threads() == most
    monkeypatch.setenv("GRANULAB_THREADS", "1")
    assert default_threads() == 1
    for bad in ("0", str(most + 1), "two", "1.5"):
        monkeypatch.setenv("GRANULAB_THREADS", bad)
        with pytest.raises(DeviceError, match=f"GRANULAB_THREADS = '{bad}'.*1 to {most}"):
            default_threads()


def test_an_unusable_device_is_a_bad_input_error_and_writes_nothing(tmp_path):
    # exit 2 with the reason, no traceback, no results: 'cudasim' without
    # NUMBA_ENABLE_CUDASIM=1 is unusable on every machine; 'cuda' on one without a GPU (CI)
    import os
    import subprocess
    import sys

    from granulab.backend import cuda_available

    env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
    for device, reason in [("cudasim", "NUMBA_ENABLE_CUDASIM=1")] + \
            ([] if cuda_available() else [("cuda", "no CUDA GPU")]):
        out = tmp_path / device
        p = subprocess.run([sys.executable, "-c", "from granulab.cli import main; main()", "run",
                            "--device", device, "--out", str(out)], capture_output=True, text=True,
                           env=env)
        text = p.stdout + p.stderr
        assert p.returncode == 2, (device, text)
        assert reason in text and "Traceback" not in text, (device, text)
        assert not out.exists(), device
