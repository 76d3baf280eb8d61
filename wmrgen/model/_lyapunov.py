"""Lyapunov candidates of the tracking errors: eq (14) and Kanayama's."""

from __future__ import annotations

import casadi as ca


def lyapunov(e, weight):
    """V = (e_D^2 + e_L^2) / 2 + (1 - cos e_theta) / weight.

    Eq (14) with weight = kL; Kanayama's candidate for eq (5) with weight = k2.
    """
    return 0.5 * (e[0] ** 2 + e[1] ** 2) + (1 - ca.cos(e[2])) / weight


def lyapunov_function() -> ca.Function:
    """``lyapunov(e[3], weight) -> V``."""
    e, weight = ca.SX.sym("e", 3), ca.SX.sym("weight")
    return ca.Function("lyapunov", [e, weight], [lyapunov(e, weight)], ["e", "weight"], ["V"])
