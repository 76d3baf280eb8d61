"""Conventional backstepping (eq (5) of the paper) with its forward feedback saturated.

    v = v_r cos e_theta + v_max tanh(k1 e_D / v_max)
    w = w_r + k2 v_r e_L + k3 v_r sin e_theta

The feedback on e_D never exceeds v_max [m/s], so v stays within v_r + v_max
whatever the initial error (eq (5) starts at 62 m/s on the paper's circle).
With Kanayama's candidate V = (e_D^2 + e_L^2) / 2 + (1 - cos e_theta) / k2 the
unicycle without slip has

    V' = -e_D v_max tanh(k1 e_D / v_max) - (k3 / k2) v_r sin^2 e_theta <= 0,

which ``wmrgen verify`` proves from the graph: the first factor is a sector
(x tanh(x) >= 0), the second a square.
"""

import casadi as ca

from wmrgen.components import (POSITIVE, SQUARE, Candidate, ConventionalBackstepping, Law,
                               LawContext, Parameter, Sector, Term, lyapunov)

K1, K2, K3 = ConventionalBackstepping.parameters  # gains.k1, k2, k3 of eq (5), shared
V_MAX = Parameter("gains.v_max", 1.0, "m/s", "bound of the forward feedback", "saturated eq (5)",
                  POSITIVE)


def feedback(e_D, c: LawContext):
    """v_max tanh(k1 e_D / v_max): odd, increasing, |.| < v_max, slope k1 at 0."""
    return c.p[V_MAX] * ca.tanh(c.p[K1] * e_D / c.p[V_MAX])


def kanayama(c: LawContext):
    return lyapunov(c.e, c.p[K2])


def claim(c: LawContext) -> list[Term]:
    """V' = -e_D sat(e_D) - (k3 / k2) v_r sin^2 e_theta (unicycle, no slip)."""
    e_D = c.e[0]
    return [Term("e_D sat(e_D)", ca.SX(-1), e_D * feedback(e_D, c),
                 Sector("e_D", lambda x: feedback(x, c))),
            Term("v_r sin^2(e_theta)", -c.p[K3] / c.p[K2] * c.ref.v_r, ca.sin(c.e[2]) ** 2,
                 SQUARE)]


class SaturatedBackstepping(Law):
    """Eq (5) with v - v_r cos e_theta saturated at v_max."""

    name = "bc_sat"
    description = "conventional backstepping, eq (5), with the forward feedback saturated at v_max"
    parameters = (K1, K2, K3, V_MAX)
    candidates = (Candidate("Kanayama, weight 1/k2", kanayama, claim),)

    def control(self, c: LawContext):
        return ca.vertcat(c.ref.v_r * c.cos_e + feedback(c.e[0], c),
                          c.ref.w_r + c.p[K2] * c.ref.v_r * c.e[1] + c.p[K3] * c.ref.v_r * c.sin_e)
