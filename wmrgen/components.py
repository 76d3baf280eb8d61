"""What a plug-in package needs to add a control law or a path (``docs/EXTENDING.md``).

A law subclasses :class:`Law`, a path :class:`Path`; each declares its
:class:`Parameter`s and builds CasADi expressions from a :class:`LawContext`
(laws) or from the time and the parameter values (paths). The package lists
its components in the entry-point groups ``wmrgen.laws`` and ``wmrgen.paths``.
The built-in components are here too, so that a plug-in can reuse their
parameters or build on them.
"""

from .model import (INDEFINITE, SQUARE, Candidate, EstimationError, Law, LawContext, Path,
                    Reference, Sector, Term, Values)
from .model.laws import BoundedFuzzyBackstepping, ConventionalBackstepping, PointLaw
from .model.paths import Circle, Line
from .model._lyapunov import lyapunov
from .model._normaliser import normalise, normalised
from .spec import FINITE, NONNEGATIVE, NONZERO, POSITIVE, Constraint, Parameter, Rule, Signal

__all__ = ["BoundedFuzzyBackstepping", "Candidate", "Circle", "Constraint",
           "ConventionalBackstepping", "EstimationError", "FINITE", "INDEFINITE", "Law",
           "LawContext", "Line", "NONNEGATIVE", "NONZERO", "POSITIVE", "Parameter", "Path",
           "PointLaw", "Reference", "Rule", "SQUARE", "Sector", "Signal", "Term", "Values",
           "lyapunov", "normalise", "normalised"]
