"""One body function, two compiled wrappers (DESIGN.md §1, principle 1).

A *body* is a plain Python function of one index, ``def body(i, a, b, ...)``, that only
loads, calls pure physics functions and stores.  ``@kernel`` turns it into a
:class:`Kernel`; ``k(backend, n, a, b, ...)`` runs ``body(i, ...)`` for ``i in range(n)``:

* cpu:     ``launch_range(lo, hi, ...)``, an ``@njit(cache=True)`` loop over the indices
           ``lo..hi-1`` whose body is the body function's own statements (pasted, not
           called: see :func:`_inline_body_source`; a body with ``return`` is called
           instead), run directly for a serial launch; and ``launch``, an
           ``@njit(parallel=True, cache=True)`` ``prange`` over chunks of indices, one call
           of ``launch_range`` per chunk of :data:`PRANGE_CHUNK` indices
           (:data:`_CPU_PARALLEL`).  The body is compiled
           once for both, and numba's parfor passes see a loop of one call: over the
           pasted body they had cost several times the body's own compile (a cold test
           run: 177 s for the force kernel's parallel wrapper, about 40 s for its serial
           one; the DEM kernels of a small case 203 s for both wrappers, 106 s as
           chunks).  The wrappers run without numba's reference counting
           (``_nrt=False``): a kernel
           only reads and writes the arrays its caller holds, and with counting on,
           every inlined physics function that takes an array increments and
           decrements that array's shared counter once per call -- an atomic on one
           cache line that all threads hit (the contact pass: two per contact);
* cuda:    a ``@cuda.jit(cache=True)`` wrapper, one thread per index;
* cudasim: the same CUDA wrapper under numba's simulator, calling the Python body.

The wrappers are generated as real source files (numba can only cache functions that
live in a file) under a folder keyed by a hash of the granulab sources, so that editing
any physics function recompiles every kernel that may inline it.  Only the wrappers are
cached: numba's cache checks a function's own file only, and the wrapper's cached
machine code already contains every callee.

Processes that share a kernel cache (the ranks of ``mpiexec -n N granulab run``, the
workers of a study) take turns at each wrapper's compile (a lock file per wrapper in
the cache folder around numba's compile path for new argument types,
:func:`_compiles_in_turn`): the first compiles and saves, the others then load the
machine code from the cache instead of compiling it too.  Without the turns, N ranks
on a cold cache compiled every kernel N times over on shared cores (issue 17: a
200-step thermal case on 2 ranks, 189 s against 98 s on one process; back to back,
241 s without the turns and 134 s with them).  ``GRANULAB_COMPILE_LOCK=0`` turns them
off.

Compile-time constants (``@kernel(constants=("models",))``): the named arguments are not
passed at launch but written into the generated source as literals (``models = (1, 1, 2,
0)`` as the body's first statement), one wrapper per value, the file name keyed on it.
LLVM (CPU) and NVVM (CUDA) then see the model ids as constants and drop the branches of
the models not chosen -- on the GPU, fewer registers and no per-contact branch on them.
The value must be a tuple of ints (or an int, float or bool); the body reads it unchanged
(``models[M_NORMAL]``).  On the CUDA targets the constants go into a generated copy of the
body (``_body_spec``) that the wrapper calls.  Where they are not baked
(:data:`CONSTANT_TARGETS`, :data:`BAKE_ABOVE`) they are ordinary run-time arguments.
"""
from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib.util
import inspect
import os
import py_compile
import textwrap
import sys
import threading
from pathlib import Path
from typing import Callable

import numba

from .device import Backend, cudasim_enabled

_THREADS_PER_BLOCK = 128
# below this many indices the CPU wrapper runs serially: a parallel region costs tens of
# microseconds of thread hand-off (milliseconds on a loaded machine), more than the work.
# Results are identical either way (every index is computed independently).
SERIAL_BELOW = int(os.environ.get("GRANULAB_SERIAL_BELOW", "2048"))
# the same for *light* kernels (a few loads and stores per index, e.g. the integrator's
# kicks): measured on 2 vCPUs, a 20 000-particle kick takes 0.12 ms serially and
# 0.15 ms (OpenMP) to 0.30 ms (TBB) as a parallel loop
LIGHT_SERIAL_BELOW = int(os.environ.get("GRANULAB_LIGHT_SERIAL_BELOW", "65536"))
#: the targets on which ``@kernel(constants=...)`` arguments are baked into the generated
#: source (elsewhere they are run-time arguments: one compile serves every value).  On the
#: GPU always: there the dead branches cost registers (occupancy) and divergence.  On the
#: CPU for launches of at least :data:`BAKE_ABOVE` indices: the baked force pass is 4-15 %
#: faster there (benchmarks/README.md, issue 16), while each model combination costs its
#: own first compile of the force kernel, which the many small systems of the tests would
#: pay for nothing.  Results are bit-identical either way.  ``GRANULAB_CONSTANT_TARGETS``:
#: a comma list of targets, or ``none`` (the GPU's before/after in benchmarks/gpu_check.sh)
CONSTANT_TARGETS = frozenset(t for t in os.environ.get(
    "GRANULAB_CONSTANT_TARGETS", "cpu,cuda,cudasim").replace(" ", "").split(",") if t and t != "none")
BAKE_ABOVE = int(os.environ.get("GRANULAB_BAKE_ABOVE", "10000"))
#: indices per chunk of a parallel CPU launch (the threads take chunks one at a time:
#: particle work is very uneven, a dense bottom bed next to a dilute freeboard, and a
#: static split leaves threads idle); ``GRANULAB_PRANGE_CHUNK``
PRANGE_CHUNK = max(1, int(os.environ.get("GRANULAB_PRANGE_CHUNK", "128")))
_lock = threading.Lock()
_source_hash: str | None = None


_INLINE = os.environ.get("GRANULAB_INLINE_PHYSICS", "1") != "0"


def physics(fn: Callable | None = None, *, inline: bool = False):
    """Mark a pure scalar physics function: compiled for CPU and callable from kernels.

    Numba's CUDA target compiles ``@njit`` functions called from kernels as device
    functions; no cache (see module doc).  Under numba's CUDA simulator the kernels run
    as Python and receive simulator arrays, so physics functions stay plain Python there
    (the CPU backend is then unavailable in that process: the simulator is test-only).

    ``@physics(inline=True)`` inlines the function at every call site at numba-IR level
    (``inline="always"``).  Use it for a function that takes an array and sits in a hot
    loop (the contact law reading the pair table): LLVM does not inline such a call, so
    it stays a real call per contact.  Functions of scalars are inlined by LLVM anyway;
    IR inlining everything would multiply the first-compile time (measured: 31 s -> 155 s
    for the DEM kernels).  ``GRANULAB_INLINE_PHYSICS=0`` turns it off (debugging).
    """
    if fn is None:
        return lambda f: physics(f, inline=inline)
    if cudasim_enabled():
        return fn
    if inline and _INLINE:
        return numba.njit(inline="always")(fn)
    return numba.njit(fn)


def _package_source_hash() -> str:
    global _source_hash
    if _source_hash is None:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha1()
        for p in sorted(root.rglob("*.py")):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
        h.update(numba.__version__.encode())
        h.update(b"inline" if _INLINE else b"no-inline")
        _source_hash = h.hexdigest()[:16]
    return _source_hash


def _cache_root() -> Path:
    env = os.environ.get("GRANULAB_KERNEL_CACHE")
    base = Path(env) if env else Path.home() / ".cache" / "granulab" / "kernels"
    return base / _package_source_hash()


_turn = threading.local()
#: ``GRANULAB_COMPILE_LOCK=0``: every process compiles on its own (the lock off)
_COMPILE_LOCK = os.environ.get("GRANULAB_COMPILE_LOCK", "1") != "0"


@contextlib.contextmanager
def _compile_turn(name: str):
    """Hold the lock file of the wrapper module ``name`` in the kernel cache (``flock``;
    a no-op where there is none, and inside a turn this thread holds already) while
    this process writes, compiles or loads that wrapper: another process sharing the
    cache waits for it, then loads what this one saved (module doc); other wrappers
    compile meanwhile.  Held around one compile only, never across communication: no
    deadlock between MPI ranks."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        fcntl = None
    if fcntl is None or not _COMPILE_LOCK or getattr(_turn, "held", False):
        yield
        return
    folder = _cache_root() / "locks"
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{name}.lock", "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX)
        except OSError:  # pragma: no cover - a file system without locks: compile anyway
            yield
            return
        _turn.held = True
        try:
            yield
        finally:
            _turn.held = False
            fcntl.flock(f, fcntl.LOCK_UN)


def _compiles_in_turn(dispatcher, name: str) -> None:
    """Route a numba dispatcher's compile path -- ``_compile_for_args``, which numba
    calls only for argument types it holds no machine code for (it then loads the
    cache or compiles) -- through :func:`_compile_turn`; the calls of known types do
    not touch the lock."""
    compile_for_args = getattr(dispatcher, "_compile_for_args", None)
    if compile_for_args is None:  # pragma: no cover - another numba
        return

    def in_turn(*args, **kws):
        with _compile_turn(name):
            return compile_for_args(*args, **kws)

    dispatcher._compile_for_args = in_turn


_CPU_TEMPLATE = '''"""generated by granulab.backend.launcher -- do not edit"""
import numba
from numba import prange
import {module} as _source_module
globals().update({{k: v for k, v in vars(_source_module).items() if not k.startswith("__")}})

_int64 = numba.int64

@numba.njit(cache=True, _nrt=False)
def launch_range(_lo, _hi, {args}):
    # not range(_lo, _hi): with _lo >= 0 known and an unsigned trip count from 0, LLVM
    # proves every index non-negative, drops numba's wrap-around select on each access
    # and vectorises the loop as it did range(n) (p = z + b p, 76 464 elements, one
    # thread: 0.05 ms as range(n), 0.11-0.17 ms as range(_lo, _hi); benchmarks/README.md)
    if _lo < 0:
        return
    for _k in range(numba.uint64(max(_hi - _lo, 0))):
        {index} = _int64(_k) + _lo
{body}

{parallel}'''

_CPU_CALL_TEMPLATE = '''"""generated by granulab.backend.launcher -- do not edit"""
import numba
from numba import prange
from {module} import {name} as _kernel
{body_def}

@numba.njit(cache=True, _nrt=False)
def launch_range(_lo, _hi, {args}):
    if _lo < 0:  # as in _CPU_TEMPLATE
        return
    for _k in range(numba.uint64(max(_hi - _lo, 0))):
        _body(numba.int64(_k) + _lo, {args})

{parallel}'''

# the parallel wrapper: a prange over chunks of ``_chunk`` indices (:data:`PRANGE_CHUNK`,
# or the launch's ``chunk=``), each chunk one call of the serial ``launch_range``
# (compiled once for both wrappers).  numba's parfor passes then see a loop of one call
# instead of the whole body (module doc).  The backend hands the chunks out one at a time
# (``numba.set_parallel_chunksize(1)``, backend.device).  The chunk size is an argument:
# numba's chunk-size functions inside the wrapper would make it uncacheable (they are
# ctypes pointers, "dynamic globals").
_CPU_PARALLEL = '''
@numba.njit(parallel=True, cache=True, _nrt=False)
def launch(_n_items, _chunk, {args}):
    _n_chunks = (_n_items + _chunk - 1) // _chunk
    for _c in prange(_n_chunks):
        _lo = numba.int64(_c) * _chunk  # prange indices may be unsigned
        launch_range(_lo, min(_lo + _chunk, _n_items), {args})
'''


def _inline_body_source(body: Callable) -> tuple[str, str] | None:
    """(index name, statements) of a body function, for pasting into the loop, or None
    when it cannot be pasted (a ``return`` inside a loop: it is then called per index).

    The CPU wrappers paste the body's statements into the ``prange`` loop instead of
    calling it: a call with many array arguments costs microseconds per index (CPython
    passes > 30 positional arguments as ``*args``, which numba cannot inline, so every
    call marshals every array), far more than the physics in it.
    """
    src = textwrap.dedent(inspect.getsource(body))
    fn = ast.parse(src).body[0]
    if not isinstance(fn, ast.FunctionDef):
        raise TypeError(f"kernel body {body.__name__} must be a plain function")
    stmts = fn.body
    if stmts and isinstance(stmts[0], ast.Expr) and isinstance(getattr(stmts[0], "value", None), ast.Constant) \
            and isinstance(stmts[0].value.value, str):
        stmts = stmts[1:]  # docstring
    returns = _early_returns(fn)
    if returns is None:
        return None  # a return inside a loop or with a value: called (_CPU_CALL_TEMPLATE)
    if returns:
        # bare early returns outside loops: run the statements in a one-pass loop and
        # turn each 'return' into 'break'
        class _ToBreak(ast.NodeTransformer):
            def visit_Return(self, node):
                return ast.copy_location(ast.Break(), node)

        once = ast.For(target=ast.Name("_once", ast.Store()),
                       iter=ast.Call(ast.Name("range", ast.Load()), [ast.Constant(1)], []),
                       body=[_ToBreak().visit(st) for st in stmts], orelse=[])
        stmts = [ast.fix_missing_locations(once)]
    code = "\n".join(ast.unparse(st) for st in stmts) or "pass"
    return fn.args.args[0].arg, textwrap.indent(code, " " * 8)


def _early_returns(fn: ast.FunctionDef) -> list | None:
    """The body's bare ``return`` statements, or None if one is inside a loop or
    returns a value (those bodies cannot be pasted)."""
    found = []

    def walk(node, in_loop):
        for ch in ast.iter_child_nodes(node):
            if isinstance(ch, ast.Return):
                if in_loop or ch.value is not None:
                    return False
                found.append(ch)
            elif isinstance(ch, (ast.FunctionDef, ast.Lambda)):
                return False
            if walk(ch, in_loop or isinstance(ch, (ast.For, ast.While))) is False:
                return False
        return True

    return found if walk(fn, False) else None

_CUDA_TEMPLATE = '''"""generated by granulab.backend.launcher -- do not edit"""
import numba
from numba import cuda
from {module} import {name} as _kernel
{body_def}

@cuda.jit(cache={cache})
def launch(_n_items, {args}):
    _index = cuda.grid(1)
    if _index < _n_items:
        _body(_index, {args})
'''


# a copy of the body with its compile-time constants as literals (CUDA targets and the
# CPU call path): the source module's names are this module's globals
_SPEC_BODY = '''import {module} as _source_module
globals().update({{k: v for k, v in vars(_source_module).items() if not k.startswith("__")}})


def _body_spec({params}):
{consts}{body}

_body = {wrap}
'''


def _constant_literal(name: str, value) -> str:
    """The literal a compile-time constant is written as (a tuple of ints, an int, a float
    or a bool); anything else is a TypeError naming the argument."""
    if isinstance(value, bool) or isinstance(value, (int, float)):
        return repr(value)
    try:
        items = tuple(int(v) for v in value)
    except TypeError:
        items = None
    if items is None or any(int(v) != v for v in value):
        raise TypeError(f"compile-time constant {name} must be a tuple of ints, an int, a "
                        f"float or a bool, got {value!r}")
    return repr(items)


def _body_statements(body: Callable) -> tuple[ast.FunctionDef, list]:
    """The body's function node and its statements without the docstring."""
    fn = ast.parse(textwrap.dedent(inspect.getsource(body))).body[0]
    stmts = fn.body
    if stmts and isinstance(stmts[0], ast.Expr) and isinstance(getattr(stmts[0], "value", None), ast.Constant) \
            and isinstance(stmts[0].value.value, str):
        stmts = stmts[1:]
    return fn, stmts


class Kernel:
    """A body function with lazily generated CPU and CUDA wrappers."""

    def __init__(self, body: Callable, light: bool = False, constants: tuple = ()):
        self.py_func = body
        self.__name__ = body.__name__
        self.__doc__ = body.__doc__
        self.__module__ = body.__module__
        params = list(inspect.signature(body).parameters)
        if not params:
            raise TypeError(f"kernel body {body.__name__} must take the index as first argument")
        self.arg_names = params[1:]
        unknown = [c for c in constants if c not in self.arg_names]
        if unknown:
            raise TypeError(f"kernel body {body.__name__} has no argument {', '.join(unknown)}")
        #: arguments baked into the generated source (see module doc), in body order
        self.constants = tuple(a for a in self.arg_names if a in constants)
        self.runtime_names = [a for a in self.arg_names if a not in self.constants]
        self.cpu_body = numba.njit(body)  # called by CUDA (device function) and by bodies with 'return'
        self.light = light
        self._wrappers: dict[tuple, object] = {}

    def _generate(self, target: str, const_values: tuple | None = ()):
        """The wrapper module for ``target``; ``const_values`` None: the constants are
        ordinary run-time arguments (a target not in :data:`CONSTANT_TARGETS`)."""
        name = self.py_func.__name__
        module = self.py_func.__module__
        baked = self.constants if const_values is not None else ()
        const_values = const_values or ()
        args = ", ".join(a for a in self.arg_names if a not in baked)
        consts = "".join(f"{c} = {_constant_literal(c, v)}\n" for c, v in zip(baked, const_values))
        if target == "cpu":
            pasted = _inline_body_source(self.py_func)
            if pasted is None:
                src = _CPU_CALL_TEMPLATE.format(module=module, name=name, args=args,
                                                body_def=self._body_def("cpu", consts),
                                                parallel=_CPU_PARALLEL.format(args=args))
            else:
                # the baked constants are literal assignments at the top of the loop body
                # (numba types them as literals; LLVM folds them into the code that reads
                # them), as in the CUDA body; launch_range has no prange to outline them
                src = _CPU_TEMPLATE.format(module=module, args=args, index=pasted[0],
                                           body=textwrap.indent(consts, " " * 8) + pasted[1],
                                           parallel=_CPU_PARALLEL.format(args=args))
        else:
            sim = target == "cudasim"
            src = _CUDA_TEMPLATE.format(module=module, name=name, args=args, cache=not sim,
                                        body_def=self._body_def(target, consts))
        modname = f"granulab_kernel_{target}_{module.replace('.', '_')}_{name}"
        if baked:
            modname += "_c" + hashlib.sha1(consts.encode()).hexdigest()[:12]
        folder = _cache_root()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{modname}.py"
        with _compile_turn(modname):  # written once: a rewrite would void the cache's stamps
            if not path.exists() or path.read_text() != src:
                tmp = path.with_suffix(f".tmp{os.getpid()}")
                tmp.write_text(src)
                os.replace(tmp, path)
            if sys.dont_write_bytecode:
                _write_bytecode(path)
            spec = importlib.util.spec_from_file_location(modname, path)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[modname] = mod
            spec.loader.exec_module(mod)
        if target != "cudasim":
            for name in ("launch", "launch_range"):
                if hasattr(mod, name):
                    _compiles_in_turn(getattr(mod, name), modname)
        return mod

    def _body_def(self, target: str, consts: str) -> str:
        """Source defining ``_body`` for the call templates: the body itself without
        constants, else a generated copy with them as its first statements."""
        if not consts:
            attr = "py_func" if target == "cudasim" else "cpu_body"
            return f"_body = _kernel.{attr}"
        fn, stmts = _body_statements(self.py_func)
        code = "\n".join(ast.unparse(st) for st in stmts) or "pass"
        params = ", ".join([fn.args.args[0].arg] + self.runtime_names)
        return _SPEC_BODY.format(module=self.py_func.__module__, params=params,
                                 consts=textwrap.indent(consts, " " * 4),
                                 body=textwrap.indent(code, " " * 4),
                                 wrap="_body_spec" if target == "cudasim" else "numba.njit(_body_spec)")

    def wrapper(self, target: str, const_values: tuple | None = ()):
        key = (target, const_values)
        if key not in self._wrappers:
            with _lock:
                if key not in self._wrappers:
                    if target == "cudasim" and not cudasim_enabled():
                        raise RuntimeError("cudasim target needs NUMBA_ENABLE_CUDASIM=1")
                    self._wrappers[key] = self._generate(target, const_values)
        return self._wrappers[key]

    def bind(self, named: dict) -> tuple:
        """The arguments in the body's order from ``named`` (name -> array or scalar).

        A missing or unknown name is a :class:`KernelArgumentError` naming them: two
        arrays of the same type can no longer be swapped silently by position."""
        if len(named) == len(self.arg_names):
            try:
                return tuple([named[a] for a in self.arg_names])
            except KeyError:
                pass
        missing = [a for a in self.arg_names if a not in named]
        unknown = sorted(set(named) - set(self.arg_names))
        if missing or unknown:
            parts = []
            if missing:
                parts.append("missing " + ", ".join(missing))
            if unknown:
                parts.append("unknown " + ", ".join(unknown))
            raise KernelArgumentError(
                f"kernel {self.__name__}: {'; '.join(parts)} (it takes {', '.join(self.arg_names)})")
        return tuple(named[a] for a in self.arg_names)

    def __call__(self, backend: Backend, n: int, /, *positional, serial: bool | None = None,
                 chunk: int | None = None, **named) -> None:
        """Run ``body(i, ...)`` for every ``i < n`` on ``backend``, the body's arguments
        given by name (``k(be, n, x=state.x, v=state.v, ...)``; see :meth:`bind`).

        On the CPU, ``serial=None`` picks a serial loop below :data:`SERIAL_BELOW` indices
        (or with one thread) and the ``prange`` loop otherwise, over chunks of ``chunk``
        indices (default :data:`PRANGE_CHUNK`).
        """
        if positional:
            raise KernelArgumentError(
                f"kernel {self.__name__}: pass its arguments by name "
                f"({', '.join(self.arg_names)}), not by position")
        args = self.bind(named)
        if n <= 0:
            return
        const_values = ()
        if self.constants:
            const_values = tuple(_hashable(c, named[c]) for c in self.constants)
            if backend.name in CONSTANT_TARGETS and (backend.name != "cpu" or n >= BAKE_ABOVE):
                args = tuple(a for a, nm in zip(args, self.arg_names) if nm not in self.constants)
            else:  # passed at run time, as before (one wrapper for every value)
                args = tuple(const_values[self.constants.index(nm)] if nm in self.constants else a
                             for a, nm in zip(args, self.arg_names))
                const_values = None
        mod = self.wrapper(backend.name, const_values)
        if backend.name == "cpu":
            if serial is None:
                serial = n < (LIGHT_SERIAL_BELOW if self.light else SERIAL_BELOW) \
                    or backend.threads == 1
            if serial:
                mod.launch_range(0, n, *args)
            else:
                mod.launch(n, int(chunk or PRANGE_CHUNK), *args)
        else:
            # fewer indices than a block: one block of n threads (no kernel depends on
            # the block size; numba's CUDA simulator runs every thread as a Python
            # thread, so the CG scalars' one-index launches no longer start 128 of them)
            tpb = min(_THREADS_PER_BLOCK, n)
            mod.launch[(n + tpb - 1) // tpb, tpb](n, *args)


def _write_bytecode(path: Path) -> None:
    """The generated module's bytecode next to it in the kernel cache, where Python would
    not write it (PYTHONDONTWRITEBYTECODE): every process that loads the kernel then
    skips compiling its source (a few ms a wrapper, ~0.3 s a run start)."""
    pyc = importlib.util.cache_from_source(str(path))
    if not os.path.exists(pyc) or os.path.getmtime(pyc) < os.path.getmtime(path):
        py_compile.compile(str(path), cfile=pyc, doraise=False)


def _hashable(name: str, value):
    """A compile-time constant's value as a dictionary key (checked by
    :func:`_constant_literal`: a tuple of ints, an int, a float or a bool)."""
    _constant_literal(name, value)
    if isinstance(value, (bool, int, float)):
        return value
    return tuple(int(v) for v in value)


class KernelArgumentError(TypeError):
    """A kernel launched with a missing, unknown or positional argument."""


def kernel(body: Callable | None = None, *, light: bool = False, constants: tuple = ()):
    """Decorator: make ``body(i, ...)`` a :class:`Kernel` (see module docstring).

    ``@kernel(light=True)``: a memory-light body that runs serially on the CPU below
    :data:`LIGHT_SERIAL_BELOW` indices (a parallel loop costs more than it saves there).
    ``@kernel(constants=("models",))``: those arguments are compile-time constants, one
    wrapper per value (module doc).
    """
    if body is None:
        return lambda b: Kernel(b, light=light, constants=tuple(constants))
    return Kernel(body, light=light, constants=tuple(constants))
