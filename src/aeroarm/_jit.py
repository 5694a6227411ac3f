"""Compiled per-step kernels with Numba, and the switch that turns them off.

The per-step laws (:mod:`~aeroarm.controllers.laws_ndob`, :mod:`~aeroarm.controllers.laws_asmc`) are
written once, in Python on floats and tuples. A *kernel* is a thin function around a law that takes
its parameters and state packed in float arrays, calls the law and writes the new state and the
outputs back into arrays. Numba compiles the kernel together with the law it calls (the law's
helpers are registered with :func:`jitable`, which leaves them plain Python functions outside the
kernel), so the compiled path runs the same source as the Python path; the tests check that both
give the same bits, step after step.

``AEROARM_JIT=0`` in the environment (or Numba missing) selects the Python path everywhere:
:data:`ENABLED` is then False, :func:`jitable` returns its function unchanged and a
:class:`Kernel` gives its Python function.

Compiled kernels are cached on disk (Numba's ``cache=True``) in a folder named after a hash of the
kernels' sources (:func:`kernel_sources`: the modules that define jitable code and everything they import
from the package), under ``$AEROARM_CACHE_DIR`` or ``$XDG_CACHE_HOME/aeroarm`` (default
``~/.cache/aeroarm``): a change to any of them gives a new folder, so a cached kernel never outlives the
laws it was compiled from (Numba itself only checks the kernel's own file), while a change to the CLI,
the reports or the reproduction keeps the kernels. The first
run after a change compiles what it uses (the whole-loop kernel of :mod:`aeroarm.simulation.compiled`
alone one to two minutes, the others about 25 s together); loading them from the cache takes well under
a second. ``python -m aeroarm._jit`` compiles every kernel into the cache ahead of time (the
Makefile does it after installing), over two processes.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import math
import os
import sys
import tempfile
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

#: The environment variable that turns the compiled kernels off (``0``, ``off``, ``false``, ``no``).
ENV_SWITCH = "AEROARM_JIT"
#: The environment variable that moves the kernel cache (default ``$XDG_CACHE_HOME/aeroarm``).
ENV_CACHE = "AEROARM_CACHE_DIR"


def _wanted() -> bool:
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "off", "false", "no")


numba = None
if _wanted():
    try:
        import numba
        from numba import types
        from numba.core import cgutils as _cgutils
        from numba.core.imputils import impl_ret_borrowed as _impl_ret_borrowed
        from numba.extending import intrinsic as _intrinsic
        from numba.extending import overload
        from numba.extending import register_jitable as _register_jitable
    except ImportError:  # the Python path still works; only slower
        numba = None

#: True when the controllers run their compiled kernels.
ENABLED = numba is not None


#: The simulation engines (``sim.engine``): the compiled one runs the plant's whole step in one kernel
#: on the flat model (:mod:`aeroarm.dynamics`); the Python one is the readable reference on Pinocchio.
ENGINES = ("compiled", "python")


def resolve_engine(engine: str | None) -> str:
    """``engine`` checked, or the default: ``compiled`` when the kernels are on, else ``python``."""
    if engine is None:
        return "compiled" if ENABLED else "python"
    if engine not in ENGINES:
        raise ValueError(f"engine: got {engine!r}, expected one of {', '.join(ENGINES)}")
    if engine == "compiled" and not ENABLED:
        raise ValueError(f"engine: got 'compiled', but the compiled kernels are off ({ENV_SWITCH}=0 or "
                         "Numba missing); 'python' runs without them")
    return engine


def resolve(compiled: bool | None) -> bool:
    """Whether a controller runs its kernel: ``compiled`` if given, else :data:`ENABLED` (read now, so
    that a test can turn the kernels off for the controllers it resets)."""
    return ENABLED if compiled is None else bool(compiled)


def _module_files(root: Path) -> dict[str, Path]:
    """The package's modules: dotted name -> file."""
    out = {}
    for path in root.rglob("*.py"):
        parts = (root.name,) + path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports anywhere in its source (inside functions too)."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                head = pkg.split(".")[:len(pkg.split(".")) - (node.level - 1)]
                base = ".".join(head + ([node.module] if node.module else []))
            found.update(m for m in [base] + [f"{base}.{a.name}" for a in node.names] if m in modules)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in modules)
    return found


def kernel_sources() -> list[Path]:
    """The sources a compiled kernel can depend on: every module that uses this one (``jitable``,
    ``kernel``), everything they import from the package, transitively, and the ``__init__`` of each
    package on the way; not the rest (the CLI, the reports, the reproduction, the sweeps), so that a
    change there keeps the compiled kernels."""
    root = Path(__file__).resolve().parent
    modules = _module_files(root)
    todo = [m for m, path in modules.items() if m != __name__.rpartition(".")[0] + "._jit"
            and ("jitable" in (text := path.read_text(encoding="utf-8")) or "kernel(" in text)]
    todo.append(root.name + "._jit")
    seen: set[str] = set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(_imports(m, modules[m], modules) - seen)
        head = m.rpartition(".")[0]
        while head:  # (importing a module runs its packages' __init__ first)
            if head not in seen:
                todo.append(head)
            head = head.rpartition(".")[0]
    return sorted(modules[m] for m in seen)


_HASH: list[str] = []
_HASH_LOCK = threading.Lock()


def _source_hash() -> str:
    """A hash of the kernels' sources (:func:`kernel_sources`: names and bytes), in a fixed order; computed
    once per process, by one thread (CPython 3.11's ``ast.parse`` is not safe from several threads at once)."""
    with _HASH_LOCK:
        if not _HASH:
            root = Path(__file__).resolve().parent
            h = hashlib.sha256()
            for path in kernel_sources():
                h.update(str(path.relative_to(root)).encode())
                h.update(path.read_bytes())
            _HASH.append(h.hexdigest()[:16])
        return _HASH[0]


def cache_dir() -> Path:
    """The folder of this source tree's compiled kernels (created; a temporary folder if the cache
    folder cannot be written)."""
    base = os.environ.get(ENV_CACHE) or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "aeroarm")
    # The sources' folder is in the name too: Numba's index holds each source file's time stamp, so two
    # checkouts of the same sources (a clone beside a working copy) would overwrite each other's kernels and
    # recompile at each switch.
    where = hashlib.sha256(str(Path(__file__).resolve().parent).encode()).hexdigest()[:8]
    tag = f"numba-{numba.__version__ if numba else 'none'}-{where}-{_source_hash()}"
    path = Path(base) / tag
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}-{threading.get_ident()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        path = Path(tempfile.gettempdir()) / f"aeroarm-{os.getuid() if hasattr(os, 'getuid') else 0}" / tag
        path.mkdir(parents=True, exist_ok=True)
    return path


_CACHE_DIR: Path | None = None
_GET_LOCK = threading.RLock()  # (Kernel.get)


def jitable(fn):
    """``fn`` unchanged, also made callable from compiled kernels (Numba's ``register_jitable``)."""
    return _register_jitable(fn) if ENABLED else fn


#: The Numba options of a :func:`unit`: a float division by zero gives ``inf`` or ``NaN`` as in NumPy
#: (and Pinocchio) instead of raising, so that no division carries a test and a branch; a product and a
#: sum may fuse into one multiply-add (one rounding instead of two).
UNIT_OPTIONS = {"error_model": "numpy", "fastmath": {"contract"}}


def unit(fn=None, *, allocates: bool = True):
    """``fn`` compiled as a unit of its own with :data:`UNIT_OPTIONS` (a Numba dispatcher, compiled for
    each argument type at its first call, from Python or from a kernel, which calls it and carries its
    code in its cache), or ``fn`` unchanged when the kernels are off. For the rigid-body algorithms and the
    integrators, whose degenerate states give non-finite numbers (as Pinocchio's do) that the loop's
    state checks catch; the controllers' laws stay :func:`jitable` (a division by zero there raises,
    on both engines).

    ``allocates=False``: a unit that makes no array (it works in the arrays it is given, and views of
    them), compiled without Numba's runtime (its ``_nrt`` option), so that it keeps no reference counts on
    those arrays: an atomic increment and decrement per array at every call and view, which made a third
    of the articulated-body algorithm's time (``bench/bench_step_parts.py``). Its caller keeps the arrays
    alive. Numba refuses, when it compiles, a unit so marked that allocates."""
    def wrap(f):
        if not ENABLED:
            return f
        return numba.njit(**(UNIT_OPTIONS if allocates else {**UNIT_OPTIONS, "_nrt": False}))(f)
    return wrap if fn is None else wrap(fn)


#: Argument kinds of a kernel signature -> (the Numba type, the conversion of a refused argument): a
#: float; an integer; an input float array of any layout, writable or not (1-D, 2-D); an input bool array (1-D);
#: a contiguous float buffer (parameters, state and outputs, written in place); a writable 2-D float
#: array of any layout; input int64 arrays (1-D, 2-D: the tables of a flat model).
_KINDS = {
    "f": (lambda t: t.float64, float),
    "n": (lambda t: t.int64, int),
    "v": (lambda t: t.Array(t.float64, 1, "A", readonly=True), lambda x: np.asarray(x, dtype=float)),
    "m": (lambda t: t.Array(t.float64, 2, "A", readonly=True), lambda x: np.asarray(x, dtype=float)),
    "s": (lambda t: t.Array(t.boolean, 1, "A", readonly=True), lambda x: np.asarray(x, dtype=bool)),
    "b": (lambda t: t.float64[::1], lambda x: x),
    "w": (lambda t: t.Array(t.float64, 2, "A"), lambda x: x),
    "i": (lambda t: t.Array(t.int64, 1, "A", readonly=True), lambda x: np.asarray(x, dtype=np.int64)),
    "I": (lambda t: t.Array(t.int64, 2, "A", readonly=True), lambda x: np.asarray(x, dtype=np.int64)),
}


class Kernel:
    """A kernel: ``fn`` and its argument kinds (a string of :data:`_KINDS` keys, one per argument).

    :meth:`get` gives the function to call: compiled in nopython mode for exactly that signature
    (one compilation per process at most, loaded from :func:`cache_dir` when cached), or ``fn``
    itself when the kernels are off. The kernel returns nothing; it writes into its buffers.
    """

    def __init__(self, fn, kinds: str, nogil: bool = False):
        self.nogil = bool(nogil)  # release the GIL while it runs (threads run kernels in parallel)
        if set(kinds) - set(_KINDS):
            raise ValueError(f"kernel {fn.__name__}: kinds {kinds!r}, expected letters of {sorted(_KINDS)}")
        self.py_func = fn
        self.kinds = kinds
        self._compiled = None
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__
        _REGISTRY[f"{fn.__module__}.{fn.__name__}"] = self

    def get(self):
        if not ENABLED:
            return self.py_func
        if self._compiled is None:
            # One thread at a time (the batch and the reproduction load kernels from worker threads): the
            # cache folder is found once, and Numba's CACHE_DIR is a process-wide setting changed here.
            with _GET_LOCK:
                if self._compiled is None:
                    global _CACHE_DIR
                    if _CACHE_DIR is None:
                        _CACHE_DIR = cache_dir()
                    sig = types.void(*[_KINDS[k][0](types) for k in self.kinds])
                    old = numba.config.CACHE_DIR
                    numba.config.CACHE_DIR = str(_CACHE_DIR)  # read when the dispatcher sets up its cache
                    try:
                        with warnings.catch_warnings():  # '@' on arrays of any layout: a 3 x 3 product
                            warnings.simplefilter("ignore", numba.NumbaPerformanceWarning)
                            self._compiled = numba.njit(sig, cache=True, nogil=self.nogil)(self.py_func)
                    finally:
                        numba.config.CACHE_DIR = old
        return self._compiled

    def __call__(self, *args):
        return self.get()(*args)

    def convert(self, args):
        """``args`` as the kernel takes them (floats, float or bool arrays; buffers as they are): for
        a caller whose inputs are lists or integers, after the compiled function refused them."""
        if len(args) != len(self.kinds):
            raise TypeError(f"kernel {self.__name__}: {len(args)} arguments, expected {len(self.kinds)}")
        return [_KINDS[k][1](a) for k, a in zip(self.kinds, args)]

    def call(self, fn, args) -> None:
        """``fn(*args)``, ``fn`` from :meth:`get` (a caller keeps it); arguments it refuses (lists,
        integers) are converted with :meth:`convert` and the call made again."""
        try:
            fn(*args)
        except TypeError:
            fn(*self.convert(args))


#: Every kernel defined so far: "module.name" -> Kernel.
_REGISTRY: dict[str, Kernel] = {}
#: The modules that define kernels (imported by :func:`compile_all`).
KERNEL_MODULES = ("aeroarm.controllers.laws_ndob", "aeroarm.controllers.laws_asmc", "aeroarm.plants.integrators",
                  "aeroarm.simulation.loop", "aeroarm.disturbances.models", "aeroarm.references.library",
                  "aeroarm.dynamics.algorithms", "aeroarm.controllers.allocation",
                  "aeroarm.controllers.actuators", "aeroarm.controllers.pid", "aeroarm.controllers.open_loop",
                  "aeroarm.simulation.compiled")


def kernels() -> dict[str, Kernel]:
    """Every kernel of the package: "module.name" -> :class:`Kernel` (its modules imported)."""
    for mod in KERNEL_MODULES:
        importlib.import_module(mod)
    return dict(_REGISTRY)


def _compile_one(name: str) -> float:
    t0 = time.perf_counter()
    kernels()[name].get()
    return time.perf_counter() - t0


def compile_all(processes: int = 2) -> dict[str, float]:
    """Compile every kernel into :func:`cache_dir` (or load it from there): name -> seconds. The
    kernels are shared over ``processes`` worker processes, the largest first; the caller's own
    kernels then load from the cache at their first use."""
    if not ENABLED:
        return {}
    names = sorted(kernels(), key=lambda n: -len(kernels()[n].kinds))  # (more arguments: a larger law)
    with ProcessPoolExecutor(max_workers=max(1, int(processes))) as pool:
        return dict(zip(names, pool.map(_compile_one, names)))


def kernel(kinds: str, *, nogil: bool = False):
    """Decorator: ``@kernel("bbvvf...")`` makes a :class:`Kernel` of the function (``nogil``: it releases
    the GIL while it runs)."""
    return lambda fn: Kernel(fn, kinds, nogil)


def some(x):
    """``x``, known not to be None (a law calls it under ``if x is not None``): the identity in Python;
    in a kernel it turns an optional value into its value, which Numba does not do by itself."""
    return x


if ENABLED:
    @_intrinsic
    def _unwrap_optional(typingctx, x):
        if isinstance(x, types.Optional):
            def codegen(context, builder, signature, args):
                value = context.cast(builder, args[0], x, x.type)  # raises if None
                return _impl_ret_borrowed(context, builder, x.type, value)  # a new reference (arrays)

            return x.type(x), codegen
        return None

    @overload(some)
    def _some_compiled(x):
        if isinstance(x, types.Optional):
            return lambda x: _unwrap_optional(x)
        return lambda x: x

    @overload(math.fmod)
    def _fmod_compiled(x, y):  # Numba has NumPy's fmod (C's fmod, as math.fmod) but not math.fmod
        if isinstance(x, types.Float) and isinstance(y, types.Float):
            return lambda x, y: np.fmod(x, y)
        return None


def borrow(x):
    """``x`` (an array, or a tuple of arrays and tuples), for a kernel to use without reference counting:
    the identity in Python. In a kernel the result is the same arrays (the same memory, shapes and strides)
    with no owner attached, so that neither they nor any view sliced from them takes and drops a reference
    at each use: Numba pays an atomic increment and decrement for each, which its pruning pass leaves
    wherever a view crosses a call. The caller must keep ``x`` alive while the result is in use (a kernel
    borrows its arguments, which its own caller holds)."""
    return x


if ENABLED:
    def _borrowed_value(context, builder, ty, value):
        if isinstance(ty, types.Array):
            ary = context.make_array(ty)(context, builder, value=value)
            ary.meminfo = _cgutils.get_null_value(ary.meminfo.type)
            ary.parent = _cgutils.get_null_value(ary.parent.type)
            return ary._getvalue()
        if isinstance(ty, types.BaseTuple):
            out = value
            for i, t in enumerate(ty):
                item = _borrowed_value(context, builder, t, builder.extract_value(value, i))
                out = builder.insert_value(out, item, i)
            return out
        return value

    @_intrinsic
    def _borrowed(typingctx, x):
        def codegen(context, builder, signature, args):
            return _borrowed_value(context, builder, x, args[0])

        return x(x), codegen

    @overload(borrow)
    def _borrow_compiled(x):
        return lambda x: _borrowed(x)


# -- small linear algebra, the same arithmetic in Python and in a kernel ------------------------------
@jitable
def matvec(A, x):
    """``A @ x`` for a small matrix, as a plain loop: in a kernel, a BLAS call costs more than the
    product of a 3 x 3 or 6 x 8 matrix, and the loop gives the same bits in Python and compiled."""
    out = np.empty(A.shape[0])
    for r in range(A.shape[0]):
        s = 0.0
        for c in range(A.shape[1]):
            s += A[r, c] * x[c]
        out[r] = s
    return out


# -- packing: fixed-size pieces of a float array, as the laws' tuples ---------------------------------
@jitable
def get3(a, i):
    """``a[i:i+3]`` as a 3-tuple."""
    return (a[i], a[i + 1], a[i + 2])


@jitable
def get33(a, i):
    """``a[i:i+9]`` as three rows (row-major)."""
    return ((a[i], a[i + 1], a[i + 2]), (a[i + 3], a[i + 4], a[i + 5]), (a[i + 6], a[i + 7], a[i + 8]))


@jitable
def put3(a, i, x):
    """``a[i:i+3] = x`` for a 3-tuple or array ``x``."""
    a[i] = x[0]
    a[i + 1] = x[1]
    a[i + 2] = x[2]


@jitable
def put33(a, i, M):
    """``a[i:i+9] = M`` (row-major) for three rows or a (3, 3) array."""
    put3(a, i, M[0])
    put3(a, i + 3, M[1])
    put3(a, i + 6, M[2])


def main() -> int:
    """``python -m aeroarm._jit``: compile every kernel into the cache; prints one line."""
    from aeroarm import _jit as this  # (run as __main__: the kernels register with the package's module)

    if not this.ENABLED:
        print(f"aeroarm._jit: the compiled kernels are off ({ENV_SWITCH}=0 or Numba missing): nothing to compile")
        return 0
    t0 = time.perf_counter()
    done = this.compile_all()
    print(f"aeroarm._jit: {len(done)} kernels in {this.cache_dir()} ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
