"""Reference paths: the paper's line (section 4.1) and circle (eq (21)), Gerono's
lemniscate, splines through waypoints, and expressions of t."""

from ._circle import Circle
from ._expression_path import ExpressionPath
from ._lemniscate import Lemniscate
from ._line import Line
from ._waypoints import Waypoints

__all__ = ["Circle", "ExpressionPath", "Lemniscate", "Line", "Waypoints"]
