"""Nonlinear disturbance observer, eq (7)-(10), read as reading R1-R2, and its
discrete-time form for a sampled controller (reading R6).

Continuous (R1, R2): xi = (x, y), p(xi) = L xi, l = L::

    d_hat = z + L xi,   z' = -L z - L (L xi + g u)   =>   d_hat' = L (d - d_hat)

Discrete, sample time dt, input u_k held over the step. Over one step the
pose moves by Delta xi = G_k u_k + integral of d, where G_k = integral of
g(theta(tau)) d tau is exact because theta' = w_k is constant::

    G_k = dt sinc(w_k dt / 2) R(theta_k + w_k dt / 2) diag(1, r)

so d_bar_k = (Delta xi - G_k u_k) / dt is the mean disturbance over the step.
The observer is the exact discretisation of d_hat' = L (d - d_hat) with that
mean held: d_hat_{k+1} = a d_hat_k + (1 - a) d_bar_k, a = exp(-L dt). Written
in the NDOB form with beta = (1 - a) / dt::

    d_hat_k = z_k + beta xi_k,   z_{k+1} = a d_hat_k - beta (xi_k + G_k u_k)

It is stable for every L dt > 0 (0 < a < 1) and unbiased: a constant d gives
d_bar = d, so d_hat -> d. (Forward Euler on z with g frozen at theta_k is
biased by about (dt/2) g' u whenever w != 0.) beta -> L as dt -> 0.
"""

from __future__ import annotations

import casadi as ca

from ..spec import POSITIVE, Parameter, choice
from ._component import Component, Values
from ._plant import R, input_matrix

GAIN = Parameter("observer.L", 28.0, "1/s", "observer gain, l = diag(L, L)", "eq (10), (20)",
                 POSITIVE)
INPUT = choice("observer.input", "commanded", ("commanded", "achieved"),
               "the (v, w) the observer's model g(theta) u reads: the command (eq (9), the "
               "paper), or the velocity the robot achieved (its wheel speeds, measured): on a "
               "plant that lags, the commanded u books the part not achieved as slip",
               "eq (7)-(9), docs/PLANTS.md (observer input)")
BOUNDED = Parameter("observer.bounded", False, "-", "the controller uses the estimate projected "
                    "onto the disc |d_hat| <= observer.d_max (the observer itself is unchanged)",
                    "docs/PLANTS.md (bounded estimate)", role="structural")
D_MAX = Parameter("observer.d_max", 1.5, "m/s", "radius of the disc the estimate the controller "
                  "uses is projected onto", "docs/PLANTS.md (bounded estimate)", POSITIVE)


def projected(d_hat, d_max):
    """d_hat projected onto the disc |d| <= d_max: itself inside (bit for bit: the scale
    is d_max / sqrt(d_max^2) = 1), d_max d_hat / |d_hat| outside. The maximum inside
    the root keeps it away from 0, so the derivative exists everywhere (a kink at
    the circle, none at 0)."""
    squared = d_hat[0] ** 2 + d_hat[1] ** 2
    return d_hat * (d_max / ca.sqrt(ca.fmax(squared, d_max ** 2)))


def estimate(z, xi, gain):
    """d_hat = z + gain xi, eq (8) with p(xi) = gain xi."""
    return z + gain * xi


def z_rate(z, xi, theta, u, r, L):
    """Observer internal state rate z' = -L z - L (L xi + g u), eq (9)."""
    return -L * z - L * (L * xi + ca.mtimes(input_matrix(theta, r), u))


def sinc(a):
    """sin(a) / a, and 1 at a = 0, without a branch.

    sin(a) / a has no cancellation, so it is accurate to a few ulp for every
    a != 0 however small; only a = 0 itself needs care. With z = (a == 0),
    sinc = z + (1 - z) sin(a + z) / (a + z): no 0/0 is ever formed, and no
    if_else reaches the generated C (whose ``cond ? x : 0`` on a double trips
    clang's -Wconversion in the exported controller).
    """
    at_zero = a == 0
    safe = a + at_zero
    return at_zero + (1 - at_zero) * ca.sin(safe) / safe


def step_input_matrix(theta, w, r, dt):
    """G = integral over [0, dt] of g(theta + w tau) d tau, shape (2, 2), exact."""
    half = 0.5 * w * dt
    mid = theta + half
    c, s = ca.cos(mid), ca.sin(mid)
    scale = dt * sinc(half)
    return scale * ca.vertcat(ca.horzcat(c, -r * s), ca.horzcat(s, r * c))


def discrete_gains(L, dt):
    """(a, beta) = (exp(-L dt), (1 - exp(-L dt)) / dt) of the discrete observer."""
    a = ca.exp(-L * dt)
    return a, (1 - a) / dt


def discrete_update(z, xi, theta, u, r, L, dt):
    """z_{k+1} of the discrete observer from sample k (pose, held input u_k)."""
    a, beta = discrete_gains(L, dt)
    d_hat = estimate(z, xi, beta)
    return a * d_hat - beta * (xi + ca.mtimes(step_input_matrix(theta, u[1], r, dt), u))


def ndob_rate_function() -> ca.Function:
    """``ndob_rate(z[2], xi[2], theta, u[2], r, L) -> (z_dot[2], d_hat[2])``, eq (8)-(9)."""
    z, xi, theta, u = ca.SX.sym("z", 2), ca.SX.sym("xi", 2), ca.SX.sym("theta"), ca.SX.sym("u", 2)
    r, L = ca.SX.sym("r"), ca.SX.sym("L")
    return ca.Function("ndob_rate", [z, xi, theta, u, r, L],
                       [z_rate(z, xi, theta, u, r, L), estimate(z, xi, L)],
                       ["z", "xi", "theta", "u", "r", "L"], ["z_dot", "d_hat"])


def ndob_discrete_function() -> ca.Function:
    """``ndob_discrete(z[2], xi[2], theta, u[2], r, L, dt) -> (z_next[2], d_hat[2])``."""
    z, xi, theta, u = ca.SX.sym("z", 2), ca.SX.sym("xi", 2), ca.SX.sym("theta"), ca.SX.sym("u", 2)
    r, L, dt = ca.SX.sym("r"), ca.SX.sym("L"), ca.SX.sym("dt")
    _, beta = discrete_gains(L, dt)
    return ca.Function("ndob_discrete", [z, xi, theta, u, r, L, dt],
                       [discrete_update(z, xi, theta, u, r, L, dt), estimate(z, xi, beta)],
                       ["z", "xi", "theta", "u", "r", "L", "dt"], ["z_next", "d_hat"])


class NDOB(Component):
    """The nonlinear disturbance observer as a component of the closed loop.

    Its state z (2) is appended to the pose; ``mode`` is the closed loop's
    control mode: ``continuous`` integrates eq (9), ``zoh`` runs the discrete
    update above at each sample.
    """

    name = "ndob"
    description = "nonlinear disturbance observer, eq (7)-(10)"
    parameters = (GAIN,)
    n_states = 2

    def __init__(self, bounded: bool = False):
        self.bounded = bounded
        self.parameters = (GAIN, D_MAX) if bounded else (GAIN,)

    def used(self, d_hat, p: Values):
        """The estimate the controller uses: d_hat, or its projection onto |d| <= d_max
        (``observer.bounded``). The observer's own estimate and error dynamics stay
        those of eq (7)-(10), so what is proved of them holds; the compensation is then
        bounded by |C| d_max whatever the observer books."""
        return projected(d_hat, p[D_MAX]) if self.bounded else d_hat

    def gain(self, p: Values, mode: str, dt):
        """p(xi) = gain xi: L in continuous mode, beta = (1 - exp(-L dt)) / dt in zoh."""
        return p[GAIN] if mode == "continuous" else discrete_gains(p[GAIN], dt)[1]

    def initial_state(self, xi0, p: Values, mode: str, dt):
        """z0 = -gain xi0, so that d_hat(0) = 0 (reading R2)."""
        return -self.gain(p, mode, dt) * xi0

    def estimate(self, z, xi, p: Values, mode: str, dt):
        return estimate(z, xi, self.gain(p, mode, dt))

    def rate(self, z, pose, u, p: Values):
        """z' of eq (9) (continuous mode)."""
        return z_rate(z, pose[0:2], pose[2], u, p[R], p[GAIN])

    def update(self, z, pose, u, p: Values, dt):
        """z_{k+1} from the sample's pose and the input held over the step (zoh mode)."""
        return discrete_update(z, pose[0:2], pose[2], u, p[R], p[GAIN], dt)
