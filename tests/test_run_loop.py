"""The run's C loop (``wmrgen_simulate`` over ``step_core``): the parts of the loop that
depend on time alone carried from step to step (two evaluations of the reference per
RK4 step, not three), bit-identical to stepping the plain ``step`` function."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen.errors import ArgumentError
from wmrgen.model import Structure, library_functions

#: Steps compared; enough for every RK4 stage time to have been carried many times.
N_STEPS = 300
CONTINUOUS, ZOH = Structure(), Structure(control="zoh")


def _stepped(library, X0, p, n):
    """Signals of n grid points by calling the plain step n times from Python."""
    step = library.function("step")
    y, X = np.empty((n, library.function("step").shapes_out[1][0])), X0
    for k in range(n):
        X_next, signals = step(X, np.array([float(k)]), p)
        y[k], X = signals.ravel(), X_next.ravel()
    return y, X


@pytest.mark.parametrize("structure", [CONTINUOUS, ZOH], ids=lambda s: s.control)
def test_the_loop_is_bit_identical_to_the_plain_step(structure):
    scenario = wmrgen.Scenario(values=structure.as_dict())
    library = wmrgen.load_library(scenario)
    p = scenario.parameter_vector()
    (X0,) = library.function("initial_state")(np.array(scenario.initial_pose), p)
    expected, X_expected = _stepped(library, X0.ravel(), p, N_STEPS)
    y = np.empty_like(expected)
    X_end = library.run_block(X0.ravel(), 0, N_STEPS, p, y)
    np.testing.assert_array_equal(y, expected)  # the same operations on the same values
    np.testing.assert_array_equal(X_end, X_expected)
    # a run in two blocks carries the state (and recomputes R at the seam) exactly
    first = np.empty((120, y.shape[1]))
    second = np.empty((N_STEPS - 120, y.shape[1]))
    X_seam = library.run_block(X0.ravel(), 0, 120, p, first)
    library.run_block(X_seam, 120, N_STEPS - 120, p, second)
    np.testing.assert_array_equal(np.concatenate([first, second]), expected)


def _count(function: ca.Function, opcode: int) -> int:
    return sum(function.instruction_id(i) == opcode for i in range(function.n_instructions()))


def test_the_reference_is_evaluated_once_per_distinct_time():
    """On the circle, sin(w t + phi) is the reference's own; sin(theta) is one per stage."""
    functions = {f.name(): f for f in library_functions(CONTINUOUS)}
    stages = 4
    assert _count(functions["step"], ca.OP_SIN) == stages + 3  # t, t + dt/2, t + dt
    assert _count(functions["step_core"], ca.OP_SIN) == stages + 2  # t + dt/2, (k + 1) dt
    assert _count(functions["timed_at"], ca.OP_SIN) == 1


def test_zoh_carries_nothing():
    functions = {f.name(): f for f in library_functions(ZOH)}
    assert functions["timed_at"].size1_out(0) == 0 == functions["step_core"].size1_in(1)


def test_a_wrong_signal_buffer_is_refused():
    library = wmrgen.load_library()
    scenario = wmrgen.Scenario()
    p = scenario.parameter_vector()
    (X0,) = library.function("initial_state")(np.array(scenario.initial_pose), p)
    with pytest.raises(ArgumentError, match=r"run_block: y must be a C-ordered float64 array"):
        library.run_block(X0.ravel(), 0, 10, p, np.empty((10, 3)))
    with pytest.raises(ArgumentError, match="C-ordered"):
        library.run_block(X0.ravel(), 0, 10, p, np.empty((len(scenario.assembly.signals), 10)).T)
