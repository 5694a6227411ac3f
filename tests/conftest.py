import numpy as np
import pytest

from aeroarm.models.platform import Platform


@pytest.fixture(scope="session")
def hexa() -> Platform:
    return Platform.from_file("hexa")


@pytest.fixture(scope="session")
def octo() -> Platform:
    return Platform.from_file("octo")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def interpret_laws(monkeypatch, module) -> None:
    """Replace the module's compiled laws (Numba dispatchers) by their Python sources, so that a
    monkeypatched law is seen by its callers (a compiled caller has its callees bound at compile
    time). No-op when the laws are not compiled (``AEROARM_JIT=0``)."""
    for name in dir(module):
        f = getattr(module, name)
        if hasattr(f, "py_func"):
            monkeypatch.setattr(module, name, f.py_func)
