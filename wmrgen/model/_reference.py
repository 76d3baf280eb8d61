"""The reference generator (reading R4): heading and velocities of a path by AD.

A path component gives the desired position p_d(t) = (x_d, y_d); its first
two time derivatives come from automatic differentiation, and from them::

    theta_d = atan2(y_d', x_d'),  v_r = |p_d'|,  w_r = (x_d' y_d'' - y_d' x_d'') / v_r^2
"""

from __future__ import annotations

import casadi as ca

from ..errors import ComponentError
from ..spec import core_signals, elements
from ._component import Path, Reference, Values

#: The reference's outputs, as the signal declarations name them (source ``ref``).
REFERENCE_NAMES = tuple(s.name for s in elements(core_signals(), "ref"))
#: How far a reference's position may move otherwise than its velocity says, as a
#: fraction of the distance v_r predicts: over half a step h (RK4's finest reading of
#: it) p(t + h) - p(t) and the trapezoid h (p'(t) + p'(t + h)) / 2 must agree to within
#: this fraction of h (v_r(t) + v_r(t + h)) / 2. A smooth path that turns by dtheta over
#: the interval misses by about dtheta^2 / 12 of it (5 % at pi/4 per half step); a
#: reference that stands still although v_r > 0 misses by all of it, one that jumps by
#: more. The same fraction bounds the rounding of a path's angle (``paths._phase``).
MOTION_TOLERANCE = 0.25


def path_derivatives(path: Path, t, p: Values):
    """Position [m], velocity [m/s] and acceleration [m/s^2] of ``path`` at time t.

    The derivatives are taken by AD with respect to a fresh symbol, then the
    symbol is replaced by ``t`` (which may be any expression, e.g. k dt).
    """
    tau = ca.SX.sym("tau")
    position = path.position(tau, p)
    if not isinstance(position, (ca.SX, ca.DM)) or position.shape != (2, 1):
        shape = getattr(position, "shape", type(position).__name__)
        raise ComponentError(f"path {path.name}: position() must return a 2 x 1 casadi.SX "
                             f"(x_d, y_d), got {shape}")
    position = ca.SX(position)
    velocity = ca.jacobian(position, tau)
    acceleration = ca.jacobian(velocity, tau)
    return tuple(ca.substitute(x, tau, t) for x in (position, velocity, acceleration))


def reference_from(position, velocity, acceleration) -> Reference:
    """theta_d, v_r and w_r from the path's position and first two derivatives."""
    dx, dy = velocity[0], velocity[1]
    ddx, ddy = acceleration[0], acceleration[1]
    speed_sq = dx**2 + dy**2
    return Reference(position, velocity, acceleration, ca.atan2(dy, dx), ca.sqrt(speed_sq),
                     (dx * ddy - dy * ddx) / speed_sq)


def reference(path: Path, t, p: Values) -> Reference:
    """The reference of ``path`` at time t (seconds)."""
    return reference_from(*path_derivatives(path, t, p))
