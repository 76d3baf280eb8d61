"""Control laws: conventional backstepping eq (5), BFLBC eq (6), composite eq (11)-(13)."""

from __future__ import annotations

import casadi as ca


def _trig(e, cos_sin):
    return cos_sin if cos_sin is not None else (ca.cos(e[2]), ca.sin(e[2]))


def bc_law(e, v_r, w_r, k1, k2, k3, cos_sin=None):
    """Conventional backstepping (v [m/s], w [rad/s]) of eq (5) for errors e = (e_D, e_L, e_theta).

    ``cos_sin`` = (cos e_theta, sin e_theta) when the caller has them already.
    """
    cos_e, sin_e = _trig(e, cos_sin)
    return ca.vertcat(k1 * e[0] + v_r * cos_e, w_r + k2 * v_r * e[1] + k3 * v_r * sin_e)


def bflbc_law(t, e, e_D_norm, v_r, w_r, kD, kL, ktheta, T, cos_sin=None):
    """Bounded fuzzy backstepping (v, w) of eq (6); ``e_D_norm`` = n(e_D), t [s]."""
    cos_e, sin_e = _trig(e, cos_sin)
    ramp = 1 - ca.exp(-t / T)
    return ca.vertcat(kD * ramp * e_D_norm + v_r * cos_e, w_r + kL * v_r * e[1] + ktheta * sin_e)


def compensation(theta, d_hat, r, cx, cy, enabled=1):
    """Disturbance compensation mu(x) d_hat = -g(theta)^-1 C d_hat of eq (13).

    g^-1 = [[cos, sin], [-sin/r, cos/r]] needs r != 0 (reading R3). ``enabled`` in
    {0, 1} scales the term; when it is 0 the division is by 1, so a unicycle
    (r = 0) without compensation never forms 0/0.
    """
    c, s = ca.cos(theta), ca.sin(theta)
    cd_x, cd_y = cx * d_hat[0], cy * d_hat[1]
    divisor = enabled * r + (1 - enabled)
    return enabled * ca.vertcat(-(c * cd_x + s * cd_y), (s * cd_x - c * cd_y) / divisor)


def bc_law_function() -> ca.Function:
    """``bc_law(e[3], v_r, w_r, k1, k2, k3) -> u[2]``, eq (5)."""
    e = ca.SX.sym("e", 3)
    v_r, w_r, k1, k2, k3 = (ca.SX.sym(n) for n in ("v_r", "w_r", "k1", "k2", "k3"))
    return ca.Function("bc_law", [e, v_r, w_r, k1, k2, k3], [bc_law(e, v_r, w_r, k1, k2, k3)],
                       ["e", "v_r", "w_r", "k1", "k2", "k3"], ["u"])


def bflbc_law_function() -> ca.Function:
    """``bflbc_law(t, e[3], e_D_norm, v_r, w_r, kD, kL, ktheta, T) -> u[2]``, eq (6)."""
    names = ("t", "e", "e_D_norm", "v_r", "w_r", "kD", "kL", "ktheta", "T")
    args = [ca.SX.sym(n, 3 if n == "e" else 1) for n in names]
    return ca.Function("bflbc_law", args, [bflbc_law(*args)], list(names), ["u"])


def compensation_function() -> ca.Function:
    """``compensation(theta, d_hat[2], r, cx, cy) -> mu_d_hat[2]``, eq (13); needs r != 0."""
    theta, d_hat = ca.SX.sym("theta"), ca.SX.sym("d_hat", 2)
    r, cx, cy = ca.SX.sym("r"), ca.SX.sym("cx"), ca.SX.sym("cy")
    return ca.Function("compensation", [theta, d_hat, r, cx, cy],
                       [compensation(theta, d_hat, r, cx, cy)],
                       ["theta", "d_hat", "r", "cx", "cy"], ["mu_d_hat"])
