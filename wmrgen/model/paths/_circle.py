"""Circle x_d = cx - R cos(w t + phi), y_d = cy - R sin(w t + phi), eq (21)."""

from __future__ import annotations

import math

import casadi as ca

from ...errors import InvalidValue
from ...spec import NONZERO, POSITIVE, Parameter
from .._component import Path, Values
from ._phase import phase_constraint

CENTER = Parameter("path.center", (15.0, 15.0), "m", "centre (cx, cy)", "eq (21)")
RADIUS = Parameter("path.radius", 2.0, "m", "radius R", "eq (21)", POSITIVE)
OMEGA = Parameter("path.omega", 1.0, "rad/s", "angular rate w (the reference would stand still "
                  "at 0)", "eq (21)", NONZERO)
PHASE = Parameter("path.phase", math.pi / 2, "rad", "phase phi at t = 0", "eq (21)")
SPEED = Parameter("path.speed", 2.0, "m/s", "speed along the circle, instead of omega: "
                  "omega = speed / R (counter-clockwise)", "eq (21)", POSITIVE, role="setting")


class Circle(Path):
    """The paper's circle of eq (21)."""

    name = "circle"
    description = "circle, eq (21)"
    parameters = (CENTER, RADIUS, OMEGA, PHASE, SPEED)
    constraints = (phase_constraint(OMEGA, PHASE),)

    def resolve(self, value_of, given) -> dict:
        """omega from speed when the scenario gives the speed; the speed |omega| R otherwise."""
        if SPEED.key in given:
            if OMEGA.key in given:
                raise InvalidValue(SPEED.key, "give path.omega or path.speed, not both")
            return {OMEGA.key: value_of(SPEED.key) / value_of(RADIUS.key)}
        return {SPEED.key: abs(value_of(OMEGA.key)) * value_of(RADIUS.key)}

    def position(self, t, p: Values):
        angle = p[OMEGA] * t + p[PHASE]
        return p[CENTER] - p[RADIUS] * ca.vertcat(ca.cos(angle), ca.sin(angle))
