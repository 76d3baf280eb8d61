"""The set of generated functions: one list, used by code generation, the
Python API and the tests alike."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from . import closed_loop, laws, lyapunov, normaliser, observer, plant, reference, tracking
from .parameters import CONTROL_MODES


def simulator_name(mode: str, n: int) -> str:
    """C symbol of the ``n``-step horizon simulator of a control mode."""
    return f"simulate_{mode}_{n}"


@lru_cache(maxsize=1)
def library_functions() -> tuple[ca.Function, ...]:
    """Every function wmrgen generates, each with a stable name (its C symbol)."""
    functions = [
        reference.reference_function(),
        plant.plant_function(),
        plant.disturbance_function(),
        plant.plant_jacobian_function(),
        tracking.posture_error_function(),
        normaliser.normaliser_function(),
        laws.bc_law_function(),
        laws.bflbc_law_function(),
        laws.compensation_function(),
        observer.ndob_rate_function(),
        observer.ndob_discrete_function(),
        lyapunov.lyapunov_function(),
        closed_loop.closed_loop_function(),
        closed_loop.closed_loop_jacobian_function(),
        closed_loop.control_function(),
    ]
    for mode in CONTROL_MODES:
        step = closed_loop.step_function(mode)
        functions += [step, closed_loop.initial_state_function(mode)]
        functions += closed_loop.simulator_functions(step)
    names = [f.name() for f in functions]
    assert len(set(names)) == len(names), f"generated function names must be unique: {names}"
    return tuple(functions)
