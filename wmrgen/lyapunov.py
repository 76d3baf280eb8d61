"""Lyapunov candidate of Theorem 1, eq (14)."""

from __future__ import annotations

import casadi as ca


def lyapunov(e, kL):
    """V = (e_D^2 + e_L^2) / 2 + (1 - cos e_theta) / kL, eq (14)."""
    return 0.5 * (e[0] ** 2 + e[1] ** 2) + (1 - ca.cos(e[2])) / kL


def lyapunov_function() -> ca.Function:
    """``lyapunov(e[3], kL) -> V``, eq (14)."""
    e, kL = ca.SX.sym("e", 3), ca.SX.sym("kL")
    return ca.Function("lyapunov", [e, kL], [lyapunov(e, kL)], ["e", "kL"], ["V"])
