"""Layouts: a record's fields declared once, and everything derived from them.

A compiled kernel reads its parameters and state from flat float arrays and writes its new state and
outputs back (MuJoCo's ``mjData`` is such an array, its offsets derived from ``mjModel``'s sizes). A
:class:`Layout` declares the fields of one such array, in order, each with its shape:

- ``()`` a float, ``"bool"`` a flag (stored 0.0 or 1.0), ``"int"`` a small integer, ``"tuple3"`` three
  floats that the Python side keeps as a tuple;
- an integer ``k``: a vector of ``k`` floats; ``(3, 3)``: a matrix, row-major;
- ``"n"`` and ``("n", "n")``: a vector or matrix whose size is a run-time count (the arm's joints);
- ``"optional3"``, ``"optional_n"``: a vector that may be None (a presence flag, then the entries, zeros
  when absent).

From it come the sizes, the offsets (also as attributes: ``layout.f_B``), the slices, the log names, a
Python :meth:`Layout.pack` / :meth:`Layout.unpack` and, for a layout tied to a ``NamedTuple``, the two
functions the kernels call, generated once from the declaration (:meth:`Layout.reader`,
:meth:`Layout.writer`), so that no offset is ever counted or written by hand.
"""

from __future__ import annotations

import math

import numpy as np

from . import _jit

_SCALARS = ((), "bool", "int")


def _terms(shape) -> tuple[int, int, int]:
    """The size of one field as ``(constant, per n, per n^2)``."""
    if shape in _SCALARS:
        return 1, 0, 0
    if shape == "tuple3":
        return 3, 0, 0
    if shape == "optional3":
        return 4, 0, 0
    if shape == "optional_n":
        return 1, 1, 0
    if shape == "n":
        return 0, 1, 0
    if shape == ("n", "n"):
        return 0, 0, 1
    if isinstance(shape, int) and shape > 0:
        return shape, 0, 0
    if isinstance(shape, tuple) and all(isinstance(d, int) and d > 0 for d in shape):
        return math.prod(shape), 0, 0
    raise ValueError(f"Layout: shape {shape!r}, expected (), 'bool', 'int', 'tuple3', k, (r, c), 'n', ('n', 'n'), "
                     "'optional3' or 'optional_n'")


def _expr(c: int, a: int, b: int) -> str:
    """``c + a n + b n n`` as Python source (for the generated readers and writers)."""
    parts = [str(c)] if c or not (a or b) else []
    if a:
        parts.append(f"{a} * n")
    if b:
        parts.append(f"{b} * nn")
    return " + ".join(parts)


class Layout:
    """The fields of one flat float array, in order (see the module docstring).

    ``Layout(f_B=3, R_d=(3, 3), started="bool")``; with ``record=SomeNamedTuple`` the fields must be
    exactly the record's, in its order, and :meth:`reader` builds that record.
    """

    _RESERVED = {"fields", "record", "size", "offset", "slice", "names", "pack", "unpack", "reader", "writer",
                 "sized", "name", "indices"}

    def __init__(self, record=None, *, name: str | None = None, **fields):
        if record is not None and tuple(fields) != tuple(record._fields):
            raise ValueError(f"Layout of {record.__name__}: fields {tuple(fields)} != the record's {record._fields}")
        self.record = record
        self.name = name or (record.__name__ if record is not None else "layout")
        self.fields = tuple(fields.items())
        self._shapes = dict(fields)
        self._slices: dict = {}  # (key, n) -> slice, made once
        self._start: dict[str, tuple[int, int, int]] = {}
        c = a = b = 0
        for key, shape in self.fields:
            if key in self._RESERVED or key.startswith("_"):
                raise ValueError(f"Layout: field name {key!r} is reserved")
            self._start[key] = (c, a, b)
            dc, da, db = _terms(shape)
            c, a, b = c + dc, a + da, b + db
        self._size = (c, a, b)
        self.sized = a == 0 and b == 0  # no run-time count: offsets are plain numbers
        if self.sized:
            for key in self._start:
                setattr(self, key, self._start[key][0])
        self._reader = None
        self._writers: dict = {}

    # -- sizes and places -------------------------------------------------------------------------
    def size(self, n: int = 0) -> int:
        c, a, b = self._size
        return c + a * n + b * n * n

    def offset(self, key: str, n: int = 0) -> int:
        c, a, b = self._start[key]
        return c + a * n + b * n * n

    def slice(self, key: str, n: int = 0) -> slice:
        got = self._slices.get((key, n))
        if got is None:
            start = self.offset(key, n)
            c, a, b = _terms(self._shapes[key])
            got = self._slices[(key, n)] = slice(start, start + c + a * n + b * n * n)
        return got

    def names(self, n: int = 0) -> list[str]:
        """One name per entry: ``key`` for a one-entry field, ``key_1 .. key_k`` otherwise."""
        out = []
        for key, _ in self.fields:
            k = self.slice(key, n).stop - self.offset(key, n)
            out += [key] if k == 1 else [f"{key}_{i + 1}" for i in range(k)]
        return out

    # -- Python side ------------------------------------------------------------------------------
    def pack(self, value, n: int = 0) -> np.ndarray:
        """The record (or a sequence of field values) as one float array, its size checked."""
        value = tuple(value)
        parts = []
        for (_, shape), v in zip(self.fields, value):
            if shape in ("optional3", "optional_n"):
                k = 3 if shape == "optional3" else n
                parts.append(np.zeros(1 + k) if v is None else np.r_[1.0, np.ravel(np.asarray(v, dtype=float))])
            else:
                parts.append(np.ravel(np.asarray(v, dtype=float)))
        a = np.concatenate(parts) if parts else np.zeros(0)
        if a.size != self.size(n) or len(value) != len(self.fields):
            label = self.record.__name__ if self.record is not None else self.name
            raise ValueError(f"{label} packs to {a.size} floats in {len(value)} fields, expected "
                             f"{self.size(n)} in {len(self.fields)}")
        return a

    def unpack(self, a, n: int = 0):
        """The record of a packed array (copies; matrices as 2-D arrays)."""
        a = np.asarray(a, dtype=float)
        values = []
        for key, shape in self.fields:
            s = self.slice(key, n)
            if shape == ():
                values.append(float(a[s.start]))
            elif shape == "bool":
                values.append(bool(a[s.start]))
            elif shape == "int":
                values.append(int(a[s.start]))
            elif shape == "tuple3":
                values.append(tuple(a[s].tolist()))
            elif shape == ("n", "n"):
                values.append(a[s].reshape(n, n).copy())
            elif shape in ("optional3", "optional_n"):
                values.append(a[s.start + 1:s.stop].copy() if a[s.start] != 0.0 else None)
            elif isinstance(shape, tuple):
                values.append(a[s].reshape(shape).copy())
            else:
                values.append(a[s].copy())
        return self.record(*values) if self.record is not None else tuple(values)

    # -- kernel side: generated once from the declaration -------------------------------------------
    def reader(self):
        """A compiled-callable ``read(a, n)`` giving the record of a packed array: floats, flags and
        integers as scalars, 3-vectors and 3 x 3 matrices as tuples (as the laws take them), run-time
        sized fields as views of ``a`` (no copy, no allocation in a kernel's step). A law that writes into
        such a view writes into ``a`` (the allocation-free laws, e.g. ``ndob_arm_into``, update their state
        so)."""
        if self._reader is None:
            if self.record is None:
                raise ValueError(f"{self.name}: a reader needs a record type")
            args = []
            for key, shape in self.fields:
                o = _expr(*self._start[key])
                if shape == ():
                    args.append(f"a[{o}]")
                elif shape == "bool":
                    args.append(f"a[{o}] != 0.0")
                elif shape == "int":
                    args.append(f"int(a[{o}])")
                elif shape in ("tuple3", 3):
                    args.append(f"get3(a, {o})")
                elif shape == (3, 3):
                    args.append(f"get33(a, {o})")
                elif shape == "n":
                    args.append(f"a[{o}:{o} + n]")
                elif shape == ("n", "n"):
                    args.append(f"a[{o}:{o} + nn].reshape((n, n))")
                elif shape == "optional3":
                    args.append(f"(get3(a, {o} + 1) if a[{o}] != 0.0 else None)")
                elif shape == "optional_n":
                    args.append(f"(a[{o} + 1:{o} + 1 + n] if a[{o}] != 0.0 else None)")
                else:
                    raise ValueError(f"{self.name}.{key}: no kernel reader for shape {shape!r}")
            src = (f"def read_{self.name}(a, n):\n    nn = n * n\n"
                   f"    return Record({', '.join(args)})\n")
            self._reader = self._compile(src, f"read_{self.name}")
        return self._reader

    def indices(self, *keys: str, n: int = 0) -> np.ndarray:
        """The entries of the fields ``keys``, in that order (an index array)."""
        return np.concatenate([np.arange(self.slice(k, n).start, self.slice(k, n).stop) for k in keys])

    def writer(self, keys: tuple[str, ...] | None = None):
        """A compiled-callable ``write(a, value, n)`` that stores ``value`` (the record, or a tuple of
        the fields ``keys`` in their order) into ``a`` (flags as 1.0 or 0.0)."""
        keys = tuple(k for k, _ in self.fields) if keys is None else tuple(keys)
        if keys not in self._writers:
            shapes = self._shapes
            fname = f"write_{self.name}_{len(self._writers)}"
            lines = [f"def {fname}(a, value, n):", "    nn = n * n"]
            for i, key in enumerate(keys):
                shape = shapes[key]
                o = _expr(*self._start[key])
                v = f"value[{i}]"
                if shape in ((), "int"):
                    lines.append(f"    a[{o}] = {v}")
                elif shape == "bool":
                    lines.append(f"    a[{o}] = 1.0 if {v} else 0.0")
                elif shape in ("tuple3", 3):
                    lines.append(f"    put3(a, {o}, {v})")
                elif shape == (3, 3):
                    lines.append(f"    put33(a, {o}, {v})")
                elif shape == "n":
                    lines.append(f"    a[{o}:{o} + n] = {v}")
                elif shape == ("n", "n"):
                    lines.append(f"    a[{o}:{o} + nn] = {v}.ravel()")
                elif isinstance(shape, int):
                    lines += [f"    for k in range({shape}):", f"        a[{o} + k] = {v}[k]"]
                elif shape in ("optional3", "optional_n"):  # flag, then the entries (zeros when absent)
                    k = "3" if shape == "optional3" else "n"
                    lines += [f"    if {v} is None:", f"        for k in range({k} + 1):", f"            a[{o} + k] = 0.0",
                              "    else:", f"        a[{o}] = 1.0", f"        x = some({v})",
                              f"        for k in range({k}):", f"            a[{o} + 1 + k] = x[k]"]
                else:
                    raise ValueError(f"{self.name}.{key}: no kernel writer for shape {shape!r}")
            self._writers[keys] = self._compile("\n".join(lines) + "\n", fname)
        return self._writers[keys]

    def _compile(self, src: str, fname: str):
        scope = {"Record": self.record, "get3": _jit.get3, "get33": _jit.get33, "put3": _jit.put3,
                 "put33": _jit.put33, "some": _jit.some}
        exec(compile(src, f"<aeroarm.layout {self.name}>", "exec"), scope)  # noqa: S102 (source built above)
        return _jit.jitable(scope[fname])
