"""Compile-time constants of generated kernels (issue 16 item 6): ``@kernel(constants=)``
arguments are written into the generated source as literals, one wrapper per value."""
from __future__ import annotations

import numpy as np
import pytest

from granulab.backend import get_backend, kernel, launcher


@kernel(constants=("c",))
def _affine_body(i, c, x, out):
    out[i] = c[0] * x[i] + c[1]


def case(be):
    """out = c0 x + c1 for two constant values on backend ``be`` (CPU or simulator)."""
    xp = be.xp
    x = xp.asarray(np.arange(6.0))
    res = {}
    for c in ((2, 3), (5, -1)):
        out = xp.zeros(6)
        _affine_body(be, 6, c=c, x=x, out=out)
        res[str(c)] = be.to_host(out).tolist()
    return res


def test_each_value_is_its_own_generated_kernel(monkeypatch):
    monkeypatch.setattr(launcher, "BAKE_ABOVE", 0)  # bake even these 6 indices on the CPU
    be = get_backend("cpu")
    res = case(be)
    assert res["(2, 3)"] == (2.0 * np.arange(6.0) + 3.0).tolist()
    assert res["(5, -1)"] == (5.0 * np.arange(6.0) - 1.0).tolist()
    mods = {k: m for k, m in _affine_body._wrappers.items() if k[0] == "cpu"}
    # keyed by (target, the constants' values in body order)
    assert set(mods) == {("cpu", ((2, 3),)), ("cpu", ((5, -1),))}
    src = {k[1][0]: open(m.__file__).read() for k, m in mods.items()}
    assert "c = (2, 3)" in src[(2, 3)] and "c = (5, -1)" in src[(5, -1)]
    # the constant is no parameter of the wrapper
    assert all("def launch_range(_lo, _hi, x, out)" in s and "def launch(_n_items, _chunk, x, out)" in s
               for s in src.values())


def test_below_the_size_threshold_the_constants_are_arguments(monkeypatch):
    # small CPU launches pass the values at run time: one wrapper for all, same results
    monkeypatch.setattr(launcher, "BAKE_ABOVE", 10 ** 9)
    res = case(get_backend("cpu"))
    assert res["(5, -1)"] == (5.0 * np.arange(6.0) - 1.0).tolist()
    assert ("cpu", None) in _affine_body._wrappers
    src = open(_affine_body._wrappers[("cpu", None)].__file__).read()
    assert "def launch_range(_lo, _hi, c, x, out)" in src and "def launch(_n_items, _chunk, c, x, out)" in src


def test_a_constant_must_be_ints_and_an_argument():
    be = get_backend("cpu")
    with pytest.raises(TypeError, match="compile-time constant c"):
        _affine_body(be, 3, c=(1.5, 2), x=np.zeros(3), out=np.zeros(3))
    with pytest.raises(TypeError, match="no argument q"):
        kernel(constants=("q",))(lambda i, x: None)


def test_the_force_kernel_takes_the_model_ids_as_constants():
    from granulab.dem.forces import dem_force_body

    assert dem_force_body.constants == ("models",)
    assert "models" not in dem_force_body.runtime_names


@pytest.mark.cudasim
def test_constants_on_the_cuda_simulator(on_backends):
    cpu, sim = on_backends(case)
    assert cpu == sim
