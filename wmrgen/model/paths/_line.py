"""Straight path p_d(t) = start + velocity t (section 4.1)."""

from __future__ import annotations

from ...spec import Constraint, Parameter
from .._component import Path, Values

START = Parameter("path.start", (10.0, 10.0), "m", "position at t = 0", "section 4.1")
VELOCITY = Parameter("path.velocity", (1.0, 0.0), "m/s", "constant velocity", "section 4.1")
MOVING = Constraint((VELOCITY.key,), lambda v: abs(v[0]) + abs(v[1]) > 0,
                    lambda v: "must be non-zero (the reference would stand still)", "|velocity| > 0")


class Line(Path):
    """x_d = x0 + vx t, y_d = y0 + vy t."""

    name = "line"
    description = "straight line, section 4.1"
    parameters = (START, VELOCITY)
    constraints = (MOVING,)

    def position(self, t, p: Values):
        return p[START] + p[VELOCITY] * t
