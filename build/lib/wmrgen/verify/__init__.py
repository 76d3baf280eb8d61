"""Verification from the same graphs that are compiled: V_dot by AD, its exact
identity against a law's claimed closed form (sympy), sign certificates by
interval arithmetic (mpmath), and certified counterexamples (IPOPT)."""

from ._algebra import exact_constant, to_interval, to_sympy
from ._certificate import Certificate, certify, is_odd, prove_sector, prove_sign
from ._counterexample import Counterexample, certified_value, search
from ._error_dynamics import VARIABLES, Configuration, Setting, own_candidate, vdot_function
from ._identity import IdentityResult, check_identity, reduce_trig, residual, sympy_symbols
from ._verify import (DEFAULT_RANGES, GAIN_SPREAD, NEAR_EQUILIBRIUM, OBSERVER_BOUND_SLACK,
                      Verdict, check_box, configuration_of, configurations, default_box,
                      estimation_error_bound, explain_terms, near_equilibrium,
                      observer_bound_excess, observer_identity, table_header, table_row, verify,
                      verify_configuration, write_verdicts)

__all__ = ["Certificate", "Configuration", "Counterexample", "DEFAULT_RANGES", "GAIN_SPREAD",
           "IdentityResult", "NEAR_EQUILIBRIUM", "OBSERVER_BOUND_SLACK", "Setting", "VARIABLES",
           "Verdict", "certified_value", "certify", "check_box", "check_identity",
           "configuration_of", "configurations", "default_box", "estimation_error_bound",
           "exact_constant", "explain_terms", "is_odd", "near_equilibrium",
           "observer_bound_excess", "observer_identity", "own_candidate", "prove_sector",
           "prove_sign", "reduce_trig", "residual", "search", "sympy_symbols", "table_header",
           "table_row", "to_interval", "to_sympy", "vdot_function", "verify",
           "verify_configuration", "write_verdicts"]
