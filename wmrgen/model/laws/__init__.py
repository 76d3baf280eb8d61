"""The paper's control laws: eq (5), eq (6) and the composite compensation of eq (11)-(13)."""

from ._bc import ConventionalBackstepping
from ._bflbc import BoundedFuzzyBackstepping
from ._composite import COMPENSATE, Composite, compensation_function

__all__ = ["BoundedFuzzyBackstepping", "COMPENSATE", "Composite", "ConventionalBackstepping",
           "compensation_function"]
