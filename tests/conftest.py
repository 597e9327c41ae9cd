"""Shared fixtures. Importing jaxtraj enables float64 before any test builds arrays."""

import numpy as np
import pytest

import jaxtraj  # noqa: F401


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
