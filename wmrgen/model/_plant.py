"""Kinematics of the wheeled robot with slip disturbances, eq (1)-(4)."""

from __future__ import annotations

import casadi as ca

from ..spec import NONNEGATIVE, Parameter, choice

R = Parameter("robot.r", 1.0, "m", "distance from the configuration centre to the wheel centre "
              "(0: the ordinary unicycle)", "eq (1)", NONNEGATIVE)
DISTURBANCE_MODEL = choice("disturbance.model", "paper", ("paper", "none"),
                           "slip model of the plant: eq (2)-(4), or none", "eq (2)-(4)")
DISTURBANCE_SCALE = Parameter("disturbance.scale", 1.0, "-", "factor on the slip of eq (2)-(4)",
                              "eq (2)-(4)", NONNEGATIVE)
INITIAL_POSE = Parameter("robot.initial_pose", (0.0, 0.6, 0.0), "m, m, rad",
                         "pose (x, y, theta) at t = 0", "section 4, reading R8", role="setting")


def input_matrix(theta, r):
    """g(theta) of eq (1)/(7), shape (2, 2): xi' = g u + d; det g = r."""
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -r * s), ca.horzcat(s, r * c))


def disturbance(theta, u, scale):
    """Slip (delta_x, delta_y) [m/s] of eq (2)-(4), times ``scale``.

    delta_v = tanh(v), delta_w = 0.2 tanh(w);
    delta_x = delta_v cos(theta) + delta_w sin(theta),
    delta_y = delta_v sin(theta) - delta_w cos(theta).
    """
    delta_v = scale * ca.tanh(u[0])
    delta_w = scale * 0.2 * ca.tanh(u[1])
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(delta_v * c + delta_w * s, delta_v * s - delta_w * c)


def plant_rhs(state, u, r, scale, slip: bool = True):
    """Pose rate (x', y', theta') of eq (1) for pose ``state`` and input u = (v, w);
    without ``slip`` the disturbance of eq (2)-(4) is left out of the graph."""
    theta = state[2]
    xi_rate = ca.mtimes(input_matrix(theta, r), u)
    if slip:
        xi_rate = xi_rate + disturbance(theta, u, scale)
    return ca.vertcat(xi_rate, u[1])


def plant_function() -> ca.Function:
    """``plant(s[3], u[2], r, scale) -> s_dot[3]``, eq (1)."""
    s, u = ca.SX.sym("s", 3), ca.SX.sym("u", 2)
    r, scale = ca.SX.sym("r"), ca.SX.sym("scale")
    return ca.Function("plant", [s, u, r, scale], [plant_rhs(s, u, r, scale)],
                       ["s", "u", "r", "scale"], ["s_dot"])


def disturbance_function() -> ca.Function:
    """``disturbance(theta, u[2], scale) -> d[2]``, eq (2)-(4)."""
    theta, u, scale = ca.SX.sym("theta"), ca.SX.sym("u", 2), ca.SX.sym("scale")
    return ca.Function("disturbance", [theta, u, scale], [disturbance(theta, u, scale)],
                       ["theta", "u", "scale"], ["d"])


def plant_jacobian_function() -> ca.Function:
    """``plant_jacobian(s, u, r, scale) -> (A = df/ds [3x3], B = df/du [3x2])``."""
    s, u = ca.SX.sym("s", 3), ca.SX.sym("u", 2)
    r, scale = ca.SX.sym("r"), ca.SX.sym("scale")
    f = plant_rhs(s, u, r, scale)
    return ca.Function("plant_jacobian", [s, u, r, scale],
                       [ca.densify(ca.jacobian(f, s)), ca.densify(ca.jacobian(f, u))],
                       ["s", "u", "r", "scale"], ["A", "B"])
