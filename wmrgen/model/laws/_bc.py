"""Conventional backstepping, eq (5) (Kanayama's law)."""

from __future__ import annotations

import casadi as ca

from ...spec import NONNEGATIVE, POSITIVE, Parameter
from .._component import SQUARE, Candidate, Law, LawContext, Term
from .._lyapunov import lyapunov

K1 = Parameter("gains.k1", 4.0, "1/s", "forward error gain", "eq (5)", NONNEGATIVE)
K2 = Parameter("gains.k2", 2.5, "1/m^2", "lateral error gain (> 0: 1/k2 weighs the heading in "
               "Kanayama's V)", "eq (5)", POSITIVE)
K3 = Parameter("gains.k3", 1.0, "1/m", "heading error gain", "eq (5)", NONNEGATIVE)


def _own_lyapunov(c: LawContext):
    """Kanayama's V = (e_D^2 + e_L^2) / 2 + (1 - cos e_theta) / k2."""
    return lyapunov(c.e, c.p[K2])


def _claim(c: LawContext) -> list[Term]:
    """V' = -k1 e_D^2 - (k3 / k2) v_r sin^2 e_theta (unicycle, no slip)."""
    sin_e = ca.sin(c.e[2])
    return [Term("e_D^2", -c.p[K1], c.e[0] ** 2, SQUARE),
            Term("v_r sin^2(e_theta)", -c.p[K3] / c.p[K2] * c.ref.v_r, sin_e**2, SQUARE)]


class ConventionalBackstepping(Law):
    """v = k1 e_D + v_r cos e_theta, w = w_r + k2 v_r e_L + k3 v_r sin e_theta, eq (5)."""

    name = "bc"
    description = "conventional backstepping, eq (5)"
    parameters = (K1, K2, K3)
    candidates = (Candidate("Kanayama, weight 1/k2", _own_lyapunov, _claim),)

    def control(self, c: LawContext):
        p, e = c.p, c.e
        return ca.vertcat(p[K1] * e[0] + c.ref.v_r * c.cos_e,
                          c.ref.w_r + p[K2] * c.ref.v_r * e[1] + p[K3] * c.ref.v_r * c.sin_e)
