"""The named functions of one structure's library: the closed loop and what its
runs are simulated from, plus the model's building blocks. One list, used by code
generation, the Python API and the tests alike."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from . import _closed_loop as loop
from .laws import compensation_function
from ._lyapunov import lyapunov_function
from ._normaliser import codegen_forms, normaliser_function
from ._observer import ndob_discrete_function, ndob_rate_function
from ._plant import disturbance_function, plant_function, plant_jacobian_function
from ._tracking import posture_error_function
from ._structure import Structure

#: Structure-independent building blocks (explicit scalar inputs, no p).
BLOCKS = (plant_function, disturbance_function, plant_jacobian_function, posture_error_function,
          normaliser_function, compensation_function, ndob_rate_function, ndob_discrete_function,
          lyapunov_function)


@lru_cache(maxsize=None)
def library_functions(structure: Structure) -> tuple[ca.Function, ...]:
    """Every function of ``structure``'s library, each with a stable name (its C symbol),
    in the forms code generation computes (:func:`~._normaliser.codegen_forms`)."""
    with codegen_forms():
        return _library_functions(structure)


@lru_cache(maxsize=None)
def table_functions(structure: Structure) -> tuple[ca.Function, ca.Function]:
    """The batch's tables of the reference and the step that reads them
    (:func:`~._closed_loop.table_step_functions`), in codegen's forms."""
    with codegen_forms():
        return loop.table_step_functions(structure.assemble())


def _library_functions(structure: Structure) -> tuple[ca.Function, ...]:
    a = structure.assemble()
    functions = [block() for block in BLOCKS]
    if a.plant.external:  # the plant is simulated outside: the sampled controller only
        functions += [loop.reference_function(a), loop.control_function(a),
                      loop.initial_state_function(a), loop.controller_sample_function(a)]
        if structure.observer_input == "achieved":
            functions.append(loop.controller_observe_function(a))
        return tuple(functions)
    step = loop.step_function(a)
    functions += [loop.reference_function(a), loop.control_function(a),
                  loop.closed_loop_function(a), loop.closed_loop_jacobian_function(a),
                  step, loop.initial_state_function(a), *loop.simulation_functions(a)]
    names = [f.name() for f in functions]
    assert len(set(names)) == len(names), f"generated function names must be unique: {names}"
    return tuple(functions)
