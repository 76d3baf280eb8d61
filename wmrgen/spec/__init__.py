"""Scenario parameters as data: what a key means, its unit, default and range.

Every number or choice a scenario file can hold is declared once, as a
:class:`Parameter`, by the component that uses it (the plant declares
``robot.r``, the BFLBC law ``gains.kD``, the circle ``path.radius``). The
runtime parameter vector of a build, scenario validation, sweep keys, the
verification box, the exported C struct and ``docs/SCENARIOS.md`` are all
derived from these declarations. No CasADi here.
"""

from ._parameter import (FINITE, NONNEGATIVE, NONZERO, POSITIVE, ROLES, Constraint, Entry,
                         Parameter, Rejected, Rule, choice, entries_of, shown, slices,
                         split_element)
from ._signals import (CORE_SIGNALS, NORMALISED_ERROR, SCALAR_SOURCES, SOURCES, Signal,
                       core_signals, elements)

__all__ = ["CORE_SIGNALS", "Constraint", "Entry", "FINITE", "NONNEGATIVE", "NONZERO",
           "NORMALISED_ERROR", "POSITIVE", "Parameter", "ROLES", "Rejected", "Rule",
           "SCALAR_SOURCES", "SOURCES", "Signal", "choice", "core_signals",
           "elements", "entries_of", "shown", "slices", "split_element"]
