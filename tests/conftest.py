"""Shared fixtures: the compiled library (built once per session) and a seeded RNG."""

from __future__ import annotations

import numpy as np
import pytest

from wmrgen.runtime import load_library


@pytest.fixture(scope="session")
def library():
    """The compiled generated library (compiled backend; fails if no compiler)."""
    lib = load_library()
    assert lib.backend == "compiled", "the test machine needs a C compiler"
    return lib


@pytest.fixture(scope="session")
def vm_library():
    """The same functions on CasADi's virtual machine."""
    return load_library("casadi-vm")


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
