"""Reference path and the reference generator (reading R4, README).

The path family covers both paper paths with runtime parameters
``(x0, y0, vx, vy, R, omega, phi)``::

    x_d(t) = x0 + vx t - R cos(omega t + phi)
    y_d(t) = y0 + vy t - R sin(omega t + phi)

a line (R = 0, section 4.1) and the circle of eq (21) (vx = vy = 0). Heading
and velocities are derived from the path by automatic differentiation.
"""

from __future__ import annotations

import casadi as ca

from .parameters import PATH_PARAMETER_NAMES

REFERENCE_NAMES = ("x_d", "y_d", "theta_d", "v_r", "w_r")


def path_position(t, path):
    """Desired position (x_d, y_d) [m] at time t [s]; ``path`` has 7 entries."""
    x0, y0, vx, vy, radius, omega, phase = (path[i] for i in range(7))
    angle = omega * t + phase
    return ca.vertcat(x0 + vx * t - radius * ca.cos(angle),
                      y0 + vy * t - radius * ca.sin(angle))


def path_velocity(t, path):
    """Position (x_d, y_d) [m], velocity (x_d', y_d') [m/s] and acceleration
    [m/s^2] at time t, the derivatives by AD. ``t`` must be a symbol."""
    position = path_position(t, path)
    velocity = ca.jacobian(position, t)
    return position, velocity, ca.jacobian(velocity, t)


def reference(t, path):
    """(x_d, y_d, theta_d, v_r, w_r) at time t, derived by AD of the path.

    theta_d = atan2(y_d', x_d') [rad], v_r = |(x_d', y_d')| [m/s],
    w_r = (x_d' y_d'' - y_d' x_d'') / v_r^2 [rad/s]. ``t`` must be a symbol.
    """
    return reference_from(*path_velocity(t, path))


def reference_from(position, velocity, acceleration):
    """(x_d, y_d, theta_d, v_r, w_r) from the path's position and first two derivatives."""
    dx, dy = velocity[0], velocity[1]
    ddx, ddy = acceleration[0], acceleration[1]
    speed_sq = dx**2 + dy**2
    return ca.vertcat(position[0], position[1], ca.atan2(dy, dx),
                      ca.sqrt(speed_sq), (dx * ddy - dy * ddx) / speed_sq)


def reference_function() -> ca.Function:
    """``reference(t, path[7]) -> (x_d, y_d, theta_d, v_r, w_r)``."""
    t = ca.SX.sym("t")
    path = ca.SX.sym("path", len(PATH_PARAMETER_NAMES))
    out = reference(t, path)
    return ca.Function("reference", [t, path], [out[i] for i in range(5)],
                       ["t", "path"], list(REFERENCE_NAMES))
