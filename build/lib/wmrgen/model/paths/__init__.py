"""The paper's reference paths: the line of section 4.1 and the circle of eq (21)."""

from ._circle import Circle
from ._line import Line

__all__ = ["Circle", "Line"]
