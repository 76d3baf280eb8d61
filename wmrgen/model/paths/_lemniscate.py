"""Gerono's lemniscate, a figure eight: x_d = cx + a sin u, y_d = cy + a sin u cos u,
u = w t + phi. Its speed a |w| sqrt(cos^2 u + cos^2 2u) never vanishes."""

from __future__ import annotations

import casadi as ca

from ...spec import NONZERO, POSITIVE, Parameter
from .._component import Path, Values
from ._phase import phase_constraint

CENTER = Parameter("path.center", (15.0, 15.0), "m", "centre (cx, cy) of the figure eight")
HALF_WIDTH = Parameter("path.half_width", 3.0, "m", "half width a (the height is a / 2)",
                       rule=POSITIVE)
OMEGA = Parameter("path.omega", 0.5, "rad/s", "rate w of the parameter u = w t + phi",
                  rule=NONZERO)
PHASE = Parameter("path.phase", 0.0, "rad", "phase phi at t = 0")


class Lemniscate(Path):
    """x_d = cx + a sin(w t + phi), y_d = cy + a sin(w t + phi) cos(w t + phi)."""

    name = "lemniscate"
    description = "Gerono's lemniscate (a figure eight)"
    parameters = (CENTER, HALF_WIDTH, OMEGA, PHASE)
    constraints = (phase_constraint(OMEGA, PHASE),)

    def position(self, t, p: Values):
        u = p[OMEGA] * t + p[PHASE]
        s = ca.sin(u)
        return p[CENTER] + p[HALF_WIDTH] * ca.vertcat(s, s * ca.cos(u))
