"""The composite law's compensation, eq (11)-(13): u = eta + mu(x) d_hat."""

from __future__ import annotations

import casadi as ca

from ...spec import NONNEGATIVE, Constraint, Parameter
from .._component import Component, Values
from .._plant import R

#: The switch of this component: structural, it adds or removes the compensation.
COMPENSATE = Parameter("controller.ndob", True, meaning="NDOB compensation u = eta + mu d_hat "
                       "(the observer runs either way, reading R7)", equation="eq (11)-(13)",
                       role="structural")
GAINS = Parameter("observer.C", (1.3, 1.3), "-", "compensation gains C = diag(c_x, c_y)",
                  "eq (13)", NONNEGATIVE)
#: mu = -g^-1 C and det g = r (reading R3).
NEEDS_OFFSET = Constraint((R.key,), lambda r: r != 0,
                          lambda r: "the composite law eq (11)-(13) needs robot.r != 0: mu = "
                                    "-g^-1 C and det g = r (reading R3); set ndob = false or r > 0",
                          "robot.r != 0", reported=COMPENSATE.key)


def compensation(theta, d_hat, r, c_gains):
    """mu(x) d_hat = -g(theta)^-1 C d_hat of eq (13); g^-1 = [[cos, sin], [-sin/r, cos/r]]."""
    c, s = ca.cos(theta), ca.sin(theta)
    cd_x, cd_y = c_gains[0] * d_hat[0], c_gains[1] * d_hat[1]
    return ca.vertcat(-(c * cd_x + s * cd_y), (s * cd_x - c * cd_y) / r)


class Composite(Component):
    """Adds mu(x) d_hat to a law's output when ``controller.ndob = true``."""

    name = "composite"
    description = "disturbance compensation u = eta - g^-1 C d_hat, eq (11)-(13)"
    parameters = (GAINS,)
    constraints = (NEEDS_OFFSET,)

    def compensation(self, theta, d_hat, p: Values):
        return compensation(theta, d_hat, p[R], p[GAINS])


def compensation_function() -> ca.Function:
    """``compensation(theta, d_hat[2], r, C[2]) -> mu_d_hat[2]``, eq (13); needs r != 0."""
    theta, d_hat = ca.SX.sym("theta"), ca.SX.sym("d_hat", 2)
    r, c_gains = ca.SX.sym("r"), ca.SX.sym("C", 2)
    return ca.Function("compensation", [theta, d_hat, r, c_gains],
                       [compensation(theta, d_hat, r, c_gains)],
                       ["theta", "d_hat", "r", "C"], ["mu_d_hat"])
