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

