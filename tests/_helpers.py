"""Helpers shared by the controller tests."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from aeroarm import _jit


def lti_response(A, x0, n, dt=1e-3):
    """``x_k = expm(A k dt) x0`` for ``k = 0..n-1`` (exact for an LTI system)."""
    Phi = expm(np.asarray(A, float) * dt)
    out = np.empty((n, len(x0)))
    x = np.array(x0, float)
    for k in range(n):
        out[k] = x
        x = Phi @ x
    return out


def flip_argument(module, monkeypatch, name, index):
    """Make law ``module.name`` use minus its argument ``index`` (e.g. ``-Delta_hat``): a wrong-signed
    observer, for the tests that show the sign matters. The controllers reset after this run the
    Python laws (a compiled kernel would not see the patched function)."""
    orig = getattr(module, name)
    monkeypatch.setattr(_jit, "ENABLED", False)

    def wrong(*args):
        args = list(args)
        args[index] = -np.asarray(args[index], dtype=float)  # (the laws take arrays or lists of floats)
        return orig(*args)

    monkeypatch.setattr(module, name, wrong)


def set_at(path, value):
    """An edit of a nested mapping: ``d[path[0]]...[path[-1]] = value`` (for mutated platform files)."""
    def edit(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return edit
