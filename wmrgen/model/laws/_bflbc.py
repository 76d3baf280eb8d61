"""The bounded fuzzy-logic backstepping controller (BFLBC), eq (6)."""

from __future__ import annotations

import casadi as ca

from ...spec import NONNEGATIVE, NORMALISED_ERROR, POSITIVE, Parameter
from .._component import SQUARE, Candidate, Law, LawContext, Sector, Term
from .._lyapunov import lyapunov
from .._normaliser import PARAMETERS as NORMALISER_PARAMETERS
from .._normaliser import REACHABLE, normalised

KD = Parameter("gains.kD", 3.0, "1/s", "forward gain on the normalised error", "eq (6)", NONNEGATIVE)
KL = Parameter("gains.kL", 1.0, "1/m^2", "lateral error gain", "eq (6)", POSITIVE)
KTHETA = Parameter("gains.ktheta", 1.5, "1/s", "heading error gain", "eq (6)", NONNEGATIVE)
T = Parameter("gains.T", 1.0, "s", "time constant of the start-up ramp 1 - exp(-t/T)", "eq (6)",
              POSITIVE)


def ramp(c: LawContext):
    """1 - exp(-t / T): the feedback on e_D starts at zero."""
    return 1 - ca.exp(-c.t / c.p[T])


def _paper_lyapunov(c: LawContext):
    """V = (e_D^2 + e_L^2) / 2 + (1 - cos e_theta) / kL, eq (14)."""
    return lyapunov(c.e, c.p[KL])


def _claim(c: LawContext) -> list[Term]:
    """V' = -kD (1 - exp(-t/T)) e_D n(e_D) - (ktheta / kL) sin^2 e_theta.

    Eq (19) as derived (the paper prints e_D^2 for e_D n(e_D)), for the
    unicycle r = 0 without slip.
    """
    e_D = c.e[0]
    return [Term("e_D n(e_D)", -c.p[KD] * ramp(c), e_D * normalised(e_D, c.p),
                 Sector("e_D", lambda x: normalised(x, c.p))),
            Term("sin^2(e_theta)", -c.p[KTHETA] / c.p[KL], ca.sin(c.e[2]) ** 2, SQUARE)]


class BoundedFuzzyBackstepping(Law):
    """v = kD (1 - exp(-t/T)) n(e_D) + v_r cos e_theta,
    w = w_r + kL v_r e_L + ktheta sin e_theta, eq (6); n is the fuzzy normaliser."""

    name = "bflbc"
    description = "bounded fuzzy-logic backstepping, eq (6)"
    parameters = (KD, KL, KTHETA, T, *NORMALISER_PARAMETERS)
    constraints = (REACHABLE,)
    signals = (NORMALISED_ERROR,)
    candidates = (Candidate("eq (14)", _paper_lyapunov, _claim),)

    def control(self, c: LawContext):
        p, e = c.p, c.e
        n = normalised(e[0], p)
        c.record("e_D_norm", n)
        return ca.vertcat(p[KD] * ramp(c) * n + c.ref.v_r * c.cos_e,
                          c.ref.w_r + p[KL] * c.ref.v_r * e[1] + p[KTHETA] * c.sin_e)
