"""Posture error in the robot frame (Kanayama), SPEC section 1."""

from __future__ import annotations

import casadi as ca


def wrap_angle(angle):
    """Angle wrapped to (-pi, pi] as atan2(sin, cos): smooth, no branches."""
    return ca.atan2(ca.sin(angle), ca.cos(angle))


def posture_error(state, desired):
    """(e_D, e_L, e_theta) of pose ``state`` against ``desired`` = (x_d, y_d, theta_d).

    e_D = cos(theta) dx + sin(theta) dy, e_L = -sin(theta) dx + cos(theta) dy [m],
    e_theta = wrap(theta_d - theta) [rad], with (dx, dy) = (x_d - x, y_d - y).
    """
    theta = state[2]
    dx, dy = desired[0] - state[0], desired[1] - state[1]
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(c * dx + s * dy, -s * dx + c * dy, wrap_angle(desired[2] - theta))


def posture_error_function() -> ca.Function:
    """``posture_error(s[3], desired[3]) -> e[3]`` with e = (e_D, e_L, e_theta)."""
    s, desired = ca.SX.sym("s", 3), ca.SX.sym("desired", 3)
    return ca.Function("posture_error", [s, desired], [posture_error(s, desired)],
                       ["s", "desired"], ["e"])
