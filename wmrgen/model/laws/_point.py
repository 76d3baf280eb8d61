"""The point law: point C tracks the path, the goal that r != 0 leaves attainable.

With r != 0 the posture errors cannot all vanish on a curved path under any
input (at e = 0, e_L' = -r w and e_theta' = w_r - w), but point C itself is
fully actuated: xi' = g(theta) u + d with det g = r. The law commands its
velocity::

    g(theta) u = p_d' + kP n_vec(eps) - d_hat,    eps = p_d - xi,

where n_vec(eps) = n(|eps|) eps / |eps| applies the fuzzy normaliser (reading
R5) to the error's length and keeps its direction, so |kP n_vec| < kP E. Then
eps' = -kP n_vec(eps) + (d_hat - d) and V = |eps|^2 / 2 gives

    V' = -kP |eps| n(|eps|) + eps . (d_hat - d).

In the robot frame eps = R(theta) (e_D, e_L) and R(theta)^T p_d' = v_r (cos
e_theta, sin e_theta), so the law is written on the Kanayama errors:
v = v_r cos e_theta + kP rho e_D - d_hat_D, w = (v_r sin e_theta + kP rho e_L -
d_hat_L) / r, with rho = n(|eps|) / |eps| (1 at eps = 0, since n'(0) = 1).
With compensation the estimate enters once, exactly: C = I by construction.
"""

from __future__ import annotations

import casadi as ca

from ...spec import POSITIVE, Constraint, Parameter
from .._component import Candidate, EstimationError, Law, LawContext, Sector, Term
from .._normaliser import PARAMETERS as NORMALISER_PARAMETERS
from .._normaliser import REACHABLE, normalised
from .._plant import DISTURBANCE_SCALE, R, disturbance

KP = Parameter("gains.kP", 2.0, "1/s", "position gain of point C (the feedback's speed stays "
               "below kP E)", "point law", POSITIVE)
#: g(theta)^-1 exists only for r != 0.
NEEDS_OFFSET = Constraint((R.key,), lambda r: r != 0,
                          lambda r: "the point law needs robot.r != 0: it steers point C, whose "
                                    "velocity g(theta) u has det g = r; choose another law for "
                                    "the unicycle r = 0", "robot.r != 0",
                          reported="controller.law")


def _at_zero(e_D, e_L):
    """1 where eps = 0 exactly, else 0: the one guard of the law's divisions."""
    return e_D**2 + e_L**2 == 0


def error_length(e_D, e_L):
    """|eps| = |(e_D, e_L)| [m], with a derivative that stays finite at eps = 0."""
    at_zero = _at_zero(e_D, e_L)
    return (1 - at_zero) * ca.sqrt(e_D**2 + e_L**2 + at_zero)


def ratio(e_D, e_L, p):
    """rho = n(|eps|) / |eps| [-], and n'(0) = 1 at eps = 0, without a branch (the
    observer's sinc guards its division the same way)."""
    at_zero = _at_zero(e_D, e_L)
    safe = error_length(e_D, e_L) + at_zero
    return at_zero + (1 - at_zero) * normalised(safe, p) / safe


def _lyapunov(c: LawContext):
    """V = |eps|^2 / 2 = (e_D^2 + e_L^2) / 2: the heading does not enter."""
    return 0.5 * (c.e[0] ** 2 + c.e[1] ** 2)


def _world_error(c: LawContext):
    """eps = p_d - xi in the world frame, R(theta) (e_D, e_L)."""
    theta = c.pose[2]
    cos_t, sin_t = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(cos_t * c.e[0] - sin_t * c.e[1], sin_t * c.e[0] + cos_t * c.e[1])


def _claim(c: LawContext) -> list[Term]:
    """V' = -kP |eps| n(|eps|) + eps . (d_hat - d), for any r != 0 and any slip (without
    compensation the estimate is not used: + eps . (0 - d))."""
    length = error_length(c.e[0], c.e[1])
    u = PointLaw().control(c)
    d = disturbance(c.pose[2], u, c.p[DISTURBANCE_SCALE])
    d_hat = c.d_hat if c.compensate else ca.SX.zeros(2)
    eps = _world_error(c)
    return [Term("|eps| n(|eps|)", -c.p[KP], length * normalised(length, c.p),
                 Sector("|eps|", lambda x: normalised(x, c.p),
                        argument=lambda k: error_length(k.e[0], k.e[1]))),
            Term("eps . (d_hat - d)", ca.SX(1), ca.dot(eps, d_hat - d),
                 EstimationError(_world_error, uses_estimate=c.compensate))]


class PointLaw(Law):
    """u = g(theta)^-1 (p_d' + kP n_vec(p_d - xi) - d_hat): point C tracks the path."""

    name = "point"
    description = ("point C tracks the path: g(theta) u = p_d' + kP n_vec(eps) - d_hat; with "
                   "controller.ndob = true it subtracts the estimate itself (C = I, observer.C "
                   "unused)")
    parameters = (KP, *NORMALISER_PARAMETERS)
    constraints = (REACHABLE, NEEDS_OFFSET)
    candidates = (Candidate("|eps|^2 / 2, point C", _lyapunov, _claim),)
    own_compensation = True
    unicycle = False

    def control(self, c: LawContext):
        q = sum((vector for _, vector, _ in self.velocity_parts(c)), ca.SX.zeros(2))
        return ca.vertcat(q[0], q[1] / c.p[R])

    def velocity_parts(self, c: LawContext):
        """(v, r w) = v_r (cos e_theta, sin e_theta) + kP rho (e_D, e_L) - R^T d_hat, of
        lengths v_r, kP n(|eps|) and |d_hat|."""
        length = error_length(c.e[0], c.e[1])
        parts = [("p_d'", c.ref.v_r * ca.vertcat(c.cos_e, c.sin_e), c.ref.v_r),
                 ("kP n_vec(eps)", c.p[KP] * ratio(c.e[0], c.e[1], c.p) * c.e[0:2],
                  c.p[KP] * normalised(length, c.p))]
        if c.compensate:
            theta = c.pose[2]
            cos_t, sin_t = ca.cos(theta), ca.sin(theta)
            d_hat = c.d_hat
            rotated = ca.vertcat(cos_t * d_hat[0] + sin_t * d_hat[1],
                                 -sin_t * d_hat[0] + cos_t * d_hat[1])
            parts.append(("-d_hat", -rotated, ca.norm_2(d_hat)))
        return parts
