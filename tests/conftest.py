"""Shared fixtures: the compiled library of the paper's circle (built once per
session), the same functions on CasADi's VM, and a seeded RNG."""

from __future__ import annotations

import numpy as np
import pytest

from wmrgen.codegen import load_library


@pytest.fixture(scope="session")
def library():
    """The compiled library of the default structure (bflbc+ndob, circle, continuous)."""
    lib = load_library()
    assert lib.backend == "compiled", "the test machine needs a C compiler"
    return lib


@pytest.fixture(scope="session")
def vm_library():
    """The same functions on CasADi's virtual machine."""
    return load_library(backend="casadi-vm")


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
