"""Layouts (aeroarm.layout): fields declared once; sizes, offsets, names, packing and the kernels'
readers and writers derived from them."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from aeroarm import _jit
from aeroarm.layout import Layout


class Rec(NamedTuple):
    started: bool
    mode: int
    x: float
    v: np.ndarray
    R: np.ndarray
    b: tuple
    opt: np.ndarray | None
    q: np.ndarray
    H: np.ndarray
    k: np.ndarray | None


REC = Layout(Rec, name="test_rec", started="bool", mode="int", x=(), v=3, R=(3, 3), b="tuple3", opt="optional3",
             q="n", H=("n", "n"), k="optional_n")


def sample(n, rng, with_optional=True):
    return Rec(True, 2, 1.5, rng.normal(size=3), rng.normal(size=(3, 3)), tuple(rng.normal(size=3).tolist()),
               rng.normal(size=3) if with_optional else None, rng.normal(size=n), rng.normal(size=(n, n)),
               rng.normal(size=n) if with_optional else None)


def test_sizes_offsets_and_names_follow_the_declaration():
    n = 4
    assert REC.size(n) == 1 + 1 + 1 + 3 + 9 + 3 + 4 + n + n * n + 1 + n
    assert REC.offset("v") == 3 and REC.offset("R") == 6 and REC.offset("q", n) == 22
    assert REC.offset("H", n) == 22 + n and REC.offset("k", n) == 22 + n + n * n
    assert REC.slice("H", n) == slice(26, 42)
    names = REC.names(2)
    assert names[:4] == ["started", "mode", "x", "v_1"] and len(names) == REC.size(2)
    sized = Layout(name="s", a=3, b=(3, 3), c=())
    assert (sized.a, sized.b, sized.c, sized.size()) == (0, 3, 12, 13)
    assert list(sized.indices("c", "a")) == [12, 0, 1, 2]


@pytest.mark.parametrize("with_optional", [True, False])
def test_pack_unpack_round_trip(rng, with_optional):
    n = 3
    r = sample(n, rng, with_optional)
    a = REC.pack(r, n)
    assert a.size == REC.size(n)
    back = REC.unpack(a, n)
    assert back.started is True and back.mode == 2 and back.x == 1.5 and isinstance(back.b, tuple)
    for f in ("v", "R", "q", "H"):
        assert np.array_equal(getattr(back, f), getattr(r, f))
    assert (back.opt is None) == (not with_optional) and (back.k is None) == (not with_optional)
    if with_optional:
        assert np.array_equal(back.opt, r.opt) and np.array_equal(back.k, r.k)
    assert np.array_equal(REC.pack(back, n), a)


def test_a_wrong_size_or_declaration_is_refused(rng):
    r = sample(3, rng)
    with pytest.raises(ValueError, match="Rec packs to .* floats in 10 fields, expected"):
        REC.pack(r._replace(v=np.zeros(2)), 3)
    with pytest.raises(ValueError, match="fields .* != the record's"):
        Layout(Rec, started="bool")
    with pytest.raises(ValueError, match="shape"):
        Layout(name="bad", a=(2, "n"))
    with pytest.raises(ValueError, match="reserved"):
        Layout(name="bad", size=3)


@pytest.mark.skipif(not _jit.ENABLED, reason="the compiled readers and writers need Numba (a dependency)")
@pytest.mark.parametrize("with_optional", [True, False])
def test_generated_reader_and_writer_round_trip_in_a_kernel(rng, with_optional):
    import numba

    read, write = REC.reader(), REC.writer()

    @numba.njit
    def copy_through(a, out, n):
        r = read(a, n)
        write(out, r, n)
        return r.mode, r.x, r.opt is None

    n = 3
    a = REC.pack(sample(n, rng, with_optional), n)
    out = np.full_like(a, np.nan)
    mode, x, no_opt = copy_through(a, out, n)
    assert np.array_equal(out, a) and (mode, x, no_opt) == (2, 1.5, not with_optional)
