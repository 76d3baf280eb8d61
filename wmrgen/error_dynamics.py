"""Lyapunov derivative of Theorem 1 from the graphs (reading R9: derived, not copied).

The posture error e = posture_error(s, s_d) is differentiated along the plant
s' = f(s, u) (eq 1-4, any r, disturbance on or off) and along the reference
motion s_d' = (v_r cos theta_d, v_r sin theta_d, w_r)::

    e' = de/ds f(s, u) + de/ds_d s_d'
    V' = dV/de . e'                          (V of eq 14 has no explicit t)

with u the configuration's law (eq 5 or 6, with or without the compensation of
eq 11-13) evaluated at the errors. The pose is rebuilt from the errors,
theta = theta_d - e_theta, (x, y) = -R(theta) (e_D, e_L) (the reference at the
origin: the errors depend on differences only). The normalised error may be
left as a free input ``n`` so the identity can be stated for any normaliser,
or tied to the fuzzy normaliser n(e_D).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from . import laws
from .lyapunov import lyapunov
from .normaliser import normalise
from .plant import plant_rhs
from .tracking import posture_error

#: Inputs of the V-dot functions, in order (all scalars).
VARIABLES = ("e_D", "e_L", "e_theta", "t", "v_r", "w_r", "theta_d", "d_hat_x", "d_hat_y")
GAINS = ("k1", "k2", "k3", "kD", "kL", "ktheta", "T", "E", "slope", "cx", "cy")


@dataclass(frozen=True)
class Configuration:
    """A controller configuration as the scenarios use it."""

    law: str = "bflbc"  # "bflbc" (eq 6) or "bc" (eq 5)
    ndob: bool = False  # composite law eq (11): u = eta + mu d_hat
    r: float = 0.0
    disturbance: bool = False  # the slip model eq (2)-(4) on

    @property
    def label(self) -> str:
        return (f"{self.law}{'+ndob' if self.ndob else ''} r={self.r:g} "
                f"{'disturbed' if self.disturbance else 'nominal'}")

    def as_dict(self) -> dict:
        return {"law": self.law, "ndob": self.ndob, "r": self.r,
                "disturbance": "paper" if self.disturbance else "none", "label": self.label}


def vdot_function(config: Configuration, free_normaliser: bool = False) -> ca.Function:
    """``vdot(e_D, e_L, e_theta, t, v_r, w_r, theta_d, d_hat_x, d_hat_y, gains..., [n])
    -> (vdot, term_D, term_L, term_theta)`` with vdot = term_D + term_L + term_theta,
    term_D = e_D e_D', term_L = e_L e_L', term_theta = sin(e_theta) e_theta' / kL."""
    if config.ndob and config.r == 0:
        raise ValueError("the composite law needs r != 0 (det g = r, reading R3)")
    sym = {name: ca.SX.sym(name) for name in VARIABLES + GAINS}
    n_sym = ca.SX.sym("n")
    e = ca.vertcat(sym["e_D"], sym["e_L"], sym["e_theta"])
    theta = sym["theta_d"] - sym["e_theta"]
    c, s = ca.cos(theta), ca.sin(theta)
    position = -ca.vertcat(c * sym["e_D"] - s * sym["e_L"], s * sym["e_D"] + c * sym["e_L"])
    pose = ca.vertcat(position, theta)
    desired = ca.vertcat(0, 0, sym["theta_d"])
    v_r, w_r, t = sym["v_r"], sym["w_r"], sym["t"]

    n = n_sym if free_normaliser else normalise(sym["e_D"], sym["E"], sym["slope"])
    if config.law == "bflbc":
        u = laws.bflbc_law(t, e, n, v_r, w_r, sym["kD"], sym["kL"], sym["ktheta"], sym["T"])
    elif config.law == "bc":
        u = laws.bc_law(e, v_r, w_r, sym["k1"], sym["k2"], sym["k3"])
    else:
        raise ValueError(f"unknown law {config.law!r}")
    if config.ndob:
        d_hat = ca.vertcat(sym["d_hat_x"], sym["d_hat_y"])
        u = u + laws.compensation(theta, d_hat, config.r, sym["cx"], sym["cy"])

    s_sym, d_sym = ca.SX.sym("s", 3), ca.SX.sym("s_d", 3)
    error = posture_error(s_sym, d_sym)
    error_of = ca.Function("error_of", [s_sym, d_sym],
                           [error, ca.jacobian(error, s_sym), ca.jacobian(error, d_sym)])
    _, de_ds, de_dsd = error_of(pose, desired)
    reference_rate = ca.vertcat(v_r * ca.cos(sym["theta_d"]), v_r * ca.sin(sym["theta_d"]), w_r)
    plant = plant_rhs(pose, u, config.r, 1.0 if config.disturbance else 0.0)
    e_rate = ca.mtimes(de_ds, plant) + ca.mtimes(de_dsd, reference_rate)
    gradient = ca.gradient(lyapunov(e, sym["kL"]), e)
    terms = gradient * e_rate
    inputs = [sym[name] for name in VARIABLES + GAINS] + ([n_sym] if free_normaliser else [])
    names = list(VARIABLES + GAINS) + (["n"] if free_normaliser else [])
    return ca.Function("vdot", inputs, [ca.sum1(terms), terms[0], terms[1], terms[2]],
                       names, ["vdot", "term_D", "term_L", "term_theta"])
