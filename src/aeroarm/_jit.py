"""Compilation of the per-step laws with Numba (the compiled core of the control loop).

The controllers' laws are pure functions of floats, tuples and small arrays; :func:`jit` compiles
them with ``numba.njit`` (cached on disk next to the sources, so a process compiles a law once per
machine and later processes load it). The same source runs as plain Python with
``AEROARM_JIT=0`` in the environment (for debugging and for the tests that compare both).
"""

from __future__ import annotations

import os

try:  # pragma: no cover - numba is a dependency; the guard keeps a source checkout usable without it
    import numba
except ImportError:  # pragma: no cover
    numba = None

#: Whether the laws are compiled (Numba importable and ``AEROARM_JIT`` not ``0``).
ENABLED = numba is not None and os.environ.get("AEROARM_JIT", "1") != "0"


def jit(fn):
    """``numba.njit(cache=True)`` when :data:`ENABLED`, else ``fn`` itself."""
    if not ENABLED:
        return fn
    return numba.njit(cache=True)(fn)
