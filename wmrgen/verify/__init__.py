"""Verification from the same graphs that are compiled: V_dot by AD, its exact
identity against a law's claimed closed form (sympy), sign certificates by
interval arithmetic (mpmath), certified counterexamples the closed loop can
reach (IPOPT), whether any input can hold e = 0, the heading left on the goal
set, and a-priori input bounds."""

from ._algebra import exact_constant, to_interval, to_sympy
from ._certificate import Certificate, certify, is_odd, prove_sector, prove_sign
from ._counterexample import Counterexample, certified_value, search
from ._equilibrium import Equilibrium, equilibrium
from ._error_dynamics import (PAPER_CANDIDATE, VARIABLES, Configuration, Setting, own_candidate,
                              vdot_function)
from ._identity import IdentityResult, check_identity, reduce_trig, residual, sympy_symbols
from ._input_bound import InputBound, input_bound
from ._observer_check import (OBSERVER_BOUND, OBSERVER_BOUND_SLACK, ObserverBound,
                              estimation_error_bound, observer_bound_excess, observer_identity)
from ._reachable import Reach, observed_reach
from ._verdict import (NEAR_EQUILIBRIUM, Findings, Verdict, findings_rows, observer_rows,
                       table_header, table_row, write_verdicts)
from ._verify import (DEFAULT_RANGES, GAIN_SPREAD, BoxRange, check_box,
                      configuration_of, configurations, default_box, explain_terms,
                      near_equilibrium, nominal_configuration, verify, verify_configuration)
from ._zero_dynamics import HeadingOffset, heading_offset

__all__ = ["BoxRange", "Certificate", "Configuration", "Counterexample", "DEFAULT_RANGES",
           "Equilibrium", "Findings", "GAIN_SPREAD", "HeadingOffset", "IdentityResult",
           "InputBound", "NEAR_EQUILIBRIUM", "OBSERVER_BOUND", "OBSERVER_BOUND_SLACK",
           "ObserverBound", "PAPER_CANDIDATE", "Reach", "Setting", "VARIABLES", "Verdict",
           "certified_value", "certify", "check_box", "check_identity",
           "configuration_of", "configurations", "default_box", "equilibrium",
           "estimation_error_bound", "exact_constant", "explain_terms", "findings_rows",
           "heading_offset", "input_bound", "is_odd", "near_equilibrium",
           "nominal_configuration", "observed_reach", "observer_bound_excess",
           "observer_identity", "observer_rows", "own_candidate", "prove_sector", "prove_sign",
           "reduce_trig", "residual", "search", "sympy_symbols", "table_header", "table_row",
           "to_interval", "to_sympy", "vdot_function", "verify", "verify_configuration",
           "write_verdicts"]
