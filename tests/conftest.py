"""Shared fixtures. Importing jaxtraj enables float64 before any test builds arrays."""

import jaxtraj  # noqa: F401, I001  (first: it pins the BLAS kernels and threads before NumPy loads them)

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
