"""Shared fixtures: the compiled library of the paper's circle (built once per
session), the same functions on CasADi's VM, and a seeded RNG; and the order in
which the test files are handed out."""

from __future__ import annotations

import numpy as np
import pytest

from tiers import SLOW_FIXTURES, slow
from wmrgen.codegen import load_library

#: The files that take longest (per-file sums of pytest --junitxml times), longest first.
#: `make test` hands whole files to its workers in collection order (xdist's
#: --no-loadscope-reorder: by default it orders files by their number of tests, which
#: put the few long tests of test_faults and test_install last), so these go first:
#: each worker then ends on short files, and neither waits long on the other's last.
LONGEST_FIRST = ("test_faults.py", "test_export.py", "test_cache.py", "test_install.py",
                 "test_report.py", "test_sweep_dask.py", "test_verify.py", "test_sweep.py",
                 "test_fmu_interfaces.py", "test_mujoco.py", "test_plots.py", "test_fmu.py",
                 "test_cli.py",
                 "test_export_probe.py", "test_closed_loop.py", "test_extension.py",
                 "test_point_law.py", "test_export_achieved.py", "test_hostile.py",
                 "test_tune.py", "test_plugin_mistakes.py", "test_atomic_outputs.py",
                 "test_fmu_sequence.py", "test_wrong_reference.py")


def pytest_configure(config):
    """CasADi's warning that a numpy function met a casadi value (it prints 19 lines to
    a user of every command that does it) fails the test that does it."""
    config.addinivalue_line("filterwarnings", r"error::FutureWarning:casadi\..*")


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects by the marks added here
def pytest_collection_modifyitems(config, items):
    """The tests that need a fixture of :data:`tiers.SLOW_FIXTURES` in the slow tier; the
    files of :data:`LONGEST_FIRST` first, the others after them in their order."""
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(slow)
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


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
