"""Posture error in the robot frame (Kanayama)."""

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


def posture_error_along(state, position_d, heading):
    """(e, cos e_theta, sin e_theta), theta_d being the direction of ``heading``.

    The same errors as :func:`posture_error` when ``heading`` is any non-zero
    vector along the reference (its velocity): with u = heading / |heading| (a
    function of time alone, which the simulators evaluate once per distinct time)
    turned into the robot frame, cos e_theta = c u_x + s u_y, sin e_theta =
    -s u_x + c u_y and wrap(theta_d - theta) = atan2(sin e_theta, cos e_theta).
    This spends one atan2 and no sin or cos on what posture_error and the laws
    would spend five calls on.
    """
    theta = state[2]
    c, s = ca.cos(theta), ca.sin(theta)
    dx, dy = position_d[0] - state[0], position_d[1] - state[1]
    length = ca.sqrt(heading[0] ** 2 + heading[1] ** 2)
    u_x, u_y = heading[0] / length, heading[1] / length
    cos_e, sin_e = c * u_x + s * u_y, -s * u_x + c * u_y
    e = ca.vertcat(c * dx + s * dy, -s * dx + c * dy, ca.atan2(sin_e, cos_e))
    return e, cos_e, sin_e


def posture_error_function() -> ca.Function:
    """``posture_error(s[3], desired[3]) -> e[3]`` with e = (e_D, e_L, e_theta)."""
    s, desired = ca.SX.sym("s", 3), ca.SX.sym("desired", 3)
    return ca.Function("posture_error", [s, desired], [posture_error(s, desired)],
                       ["s", "desired"], ["e"])
