"""What a plug-in package needs to add a control law, a path or a plant (``docs/EXTENDING.md``).

A law subclasses :class:`Law`, a path :class:`Path`, a plant :class:`Plant`
(its own states as :class:`State`); each declares its
:class:`Parameter`s and builds CasADi expressions from a :class:`LawContext`
(laws) or from the time and the parameter values (paths). The package lists
its components in the entry-point groups ``wmrgen.laws``, ``wmrgen.paths`` and
``wmrgen.plants``.
The built-in components are here too, so that a plug-in can reuse their
parameters or build on them.
"""

from .model import (INDEFINITE, SQUARE, Candidate, EstimationError, Law, LawContext, Path,
                    Plant, Reference, Sector, State, Term, Values)
from .model.laws import BoundedFuzzyBackstepping, ConventionalBackstepping, PointLaw
from .model.paths import Circle, Line
from .model._lyapunov import lyapunov
from .model._normaliser import normalise, normalised
from .spec import FINITE, NONNEGATIVE, NONZERO, POSITIVE, Constraint, Parameter, Rule, Signal

__all__ = ["BoundedFuzzyBackstepping", "Candidate", "Circle", "Constraint",
           "ConventionalBackstepping", "EstimationError", "FINITE", "INDEFINITE", "Law",
           "LawContext", "Line", "NONNEGATIVE", "NONZERO", "POSITIVE", "Parameter", "Path",
           "Plant", "PointLaw", "Reference", "Rule", "SQUARE", "Sector", "Signal", "State", "Term", "Values",
           "lyapunov", "normalise", "normalised"]
