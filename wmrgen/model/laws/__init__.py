"""The control laws: the paper's eq (5), eq (6) and the composite compensation of
eq (11)-(13), and the point law that makes point C track the path."""

from ._bc import ConventionalBackstepping
from ._bflbc import BoundedFuzzyBackstepping
from ._composite import COMPENSATE, Composite, compensation_function
from ._point import PointLaw

__all__ = ["BoundedFuzzyBackstepping", "COMPENSATE", "Composite", "ConventionalBackstepping",
           "PointLaw", "compensation_function"]
