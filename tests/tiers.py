"""The slow tier: tests marked ``slow`` run in ``make test`` (and CI), not in
``make test-fast``, the edit loop. A test is slow when it starts processes it
then kills or races (kills, concurrent builds), installs a wheel, starts a Dask
cluster, builds under sanitizers or valgrind, or repeats a cross-check that one
representative case already makes in the fast tier (:func:`exhaustive`), or needs
a fixture of :data:`SLOW_FIXTURES` (tests/conftest.py marks those)."""

from __future__ import annotations

import pytest

slow = pytest.mark.slow

#: Fixtures that run every bundled scenario whole (the report's reproduction, the CLI's
#: ``sim`` of the paper): a test that needs one is in the slow tier; the fast tier
#: checks the same code on made-up or short runs.
SLOW_FIXTURES = frozenset({"reproduction", "paper_run"})


def exhaustive(cases, fast, unpack: bool = False) -> list:
    """``cases`` (a dict id -> value, or a list of values, their ids from ``str``) as
    pytest params: those whose id is in ``fast`` run in every tier, the others in the
    slow tier only. With ``unpack`` each value is a tuple of several arguments."""
    items = cases.items() if isinstance(cases, dict) else ((str(c), c) for c in cases)
    items = list(items)
    unknown = set(fast) - {i for i, _ in items}
    if unknown:
        raise ValueError(f"exhaustive: no case named {sorted(unknown)}")
    return [pytest.param(*(value if unpack else (value,)), id=i, marks=() if i in fast else slow)
            for i, value in items]
