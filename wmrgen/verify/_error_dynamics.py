"""Lyapunov derivative of a law from the graphs (reading R9: derived, not copied).

The posture error e = posture_error(s, s_d) is differentiated along the plant
s' = f(s, u) (eq 1-4, any r, slip on or off) and along the reference motion
s_d' = (v_r cos theta_d, v_r sin theta_d, w_r)::

    e' = de/ds f(s, u) + de/ds_d s_d'
    V' = dV/de . e'                          (V has no explicit t)

with u the configuration's law (any law component, with or without the
compensation of eq 11-13) evaluated at the errors, and V the law's Lyapunov
candidate. The pose is rebuilt from the errors, theta = theta_d - e_theta,
(x, y) = -R(theta) (e_D, e_L) (the reference at the origin: the errors depend
on differences only).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca

from ..errors import ArgumentError
from ..model import LAWS, Candidate, Law, LawContext, Reference, Values
from ..model._closed_loop import law_output, law_states_value
from ..model._lyapunov import lyapunov
from ..model._observer import D_MAX
from ..model.laws import Composite
from ..model.laws._bflbc import KL
from ..model._plant import DISTURBANCE_SCALE, R, disturbance, plant_rhs
from ..model._tracking import posture_error
from ..spec import Entry, entries_of, slices

#: The state-like inputs of every V-dot function, in order (all scalars).
VARIABLES = ("e_D", "e_L", "e_theta", "t", "v_r", "w_r", "theta_d", "d_hat_x", "d_hat_y")


def _paper_lyapunov(c: LawContext):
    """V = (e_D^2 + e_L^2) / 2 + (1 - cos e_theta) / kL, eq (14)."""
    return lyapunov(c.e, c.p[KL])


#: The paper's candidate, eq (14), checked for every law beside the law's own: a point
#: with V_dot > 0 refutes a proof with this V, not the law's stability.
PAPER_CANDIDATE = Candidate("eq (14)", _paper_lyapunov, None, (KL,))


def error_rate(pose, u, r, scale, slip: bool, v_r, w_r, theta_d) -> ca.SX:
    """e' at ``pose`` under input u, along the plant (eq 1-4) and the reference motion
    s_d' = (v_r cos theta_d, v_r sin theta_d, w_r), the reference at the origin."""
    s_sym, d_sym = ca.SX.sym("s", 3), ca.SX.sym("s_d", 3)
    error = posture_error(s_sym, d_sym)
    error_of = ca.Function("error_of", [s_sym, d_sym],
                           [ca.jacobian(error, s_sym), ca.jacobian(error, d_sym)])
    de_ds, de_dsd = error_of(pose, ca.vertcat(0, 0, theta_d))
    reference_rate = ca.vertcat(v_r * ca.cos(theta_d), v_r * ca.sin(theta_d), w_r)
    plant = plant_rhs(pose, u, r, scale, slip)
    return ca.mtimes(de_ds, plant) + ca.mtimes(de_dsd, reference_rate)


@dataclass(frozen=True)
class Configuration:
    """A controller configuration as the scenarios use it."""

    law: str = "bflbc"  # a registered law
    ndob: bool = False  # the composite law eq (11): u = eta + mu d_hat
    r: float = 0.0
    disturbance: bool = False  # the slip model eq (2)-(4) on
    #: the controller uses the estimate projected onto |d| <= observer.d_max
    #: (docs/PLANTS.md): the box's d_hat is then the estimate the controller uses
    bounded: bool = False

    @property
    def label(self) -> str:
        return (f"{self.law}{'+ndob' if self.ndob else ''} r={self.r:g} "
                f"{'disturbed' if self.disturbance else 'nominal'}"
                + (" bounded" if self.bounded else ""))

    def as_dict(self) -> dict:
        return {"law": self.law, "ndob": self.ndob, "r": self.r,
                "disturbance": "paper" if self.disturbance else "none",
                "bounded": self.bounded, "label": self.label}

    @property
    def component(self) -> Law:
        return LAWS.get(self.law)

    @property
    def composite(self) -> Composite | None:
        """The eq (13) compensation, when the loop adds it to the law's output."""
        return Composite() if self.ndob and not self.component.own_compensation else None

    def candidates(self) -> tuple[Candidate, ...]:
        """The law's own candidates, then the paper's eq (14) unless it is one of them."""
        own = tuple(self.component.candidates)
        if any(c.name == PAPER_CANDIDATE.name for c in own):
            return own
        return (*own, PAPER_CANDIDATE)

    @property
    def offset_varies(self) -> bool:
        """r is a variable of the box (a law that needs r != 0), not the number ``r``."""
        return not self.component.unicycle

    def parameters(self):
        """The runtime parameters V-dot depends on: the law's, the compensation's, r for a
        law that needs r != 0, and those of the candidates checked."""
        extra = self.composite.parameters if self.composite else ()
        offset = (R,) if self.offset_varies else ()
        bound = (D_MAX,) if self.bounded else ()
        own = (p for c in self.candidates() for p in c.parameters)
        return tuple(dict.fromkeys((*self.component.parameters, *extra, *offset, *bound,
                                    *own)))

    def entries(self) -> tuple[Entry, ...]:
        return tuple(entries_of(self.parameters()))


class Setting:
    """The symbols of one configuration and the law's context built on them."""

    def __init__(self, config: Configuration):
        if config.ndob and config.r == 0:
            reason = "the composite law needs r != 0 (det g = r, reading R3)"
            raise ArgumentError(f"verify: {reason}", reason)
        self.config = config
        #: the law's own states (an integral, a filter) are variables of V_dot too
        self.state_names = tuple(s.name for s in config.component.states)
        self.variables = {name: ca.SX.sym(name) for name in (*VARIABLES, *self.state_names)}
        self.entries = config.entries()
        self.entry_symbols = [ca.SX.sym(e.symbol) for e in self.entries]
        table = {}
        for parameter, start, stop in slices(config.parameters()):
            parts = self.entry_symbols[start:stop]
            table[parameter.key] = parts[0] if parameter.kind != "list" else ca.vertcat(*parts)
        table.setdefault(R.key, config.r)
        table[DISTURBANCE_SCALE.key] = 1.0 if config.disturbance else 0.0
        self.p = Values(table)

    @property
    def names(self) -> list[str]:
        """Input names of the V-dot functions: the variables, then the entries' keys."""
        return [*self.variables, *(e.name for e in self.entries)]

    @property
    def inputs(self) -> list[ca.SX]:
        return [*self.variables.values(), *self.entry_symbols]

    @cached_property
    def e(self) -> ca.SX:
        v = self.variables
        return ca.vertcat(v["e_D"], v["e_L"], v["e_theta"])

    @cached_property
    def pose(self) -> ca.SX:
        v = self.variables
        theta = v["theta_d"] - v["e_theta"]
        c, s = ca.cos(theta), ca.sin(theta)
        position = -ca.vertcat(c * v["e_D"] - s * v["e_L"], s * v["e_D"] + c * v["e_L"])
        return ca.vertcat(position, theta)

    def context(self) -> LawContext:
        """The law's view: reference at the origin with heading theta_d, constant speed v_r."""
        v = self.variables
        c, s = ca.cos(v["theta_d"]), ca.sin(v["theta_d"])
        velocity = v["v_r"] * ca.vertcat(c, s)
        acceleration = v["v_r"] * v["w_r"] * ca.vertcat(-s, c)
        ref = Reference(ca.vertcat(0, 0), velocity, acceleration, v["theta_d"], v["v_r"], v["w_r"])
        d_hat = ca.vertcat(v["d_hat_x"], v["d_hat_y"])
        return LawContext(v["t"], self.pose, ref, self.e, ca.cos(v["e_theta"]),
                          ca.sin(v["e_theta"]), d_hat, self.config.ndob, self.p,
                          state=self.state)

    @cached_property
    def state(self) -> ca.SX:
        """The law's own states (empty for a law without)."""
        return ca.vertcat(*(self.variables[n] for n in self.state_names)) \
            if self.state_names else ca.SX(0, 1)

    def control(self) -> ca.SX:
        """u of the configuration at the errors (law, plus eq (13) when the loop adds it)."""
        c = self.context()
        u = law_output(self.config.component, c)
        if self.config.composite is not None:
            u = u + self.config.composite.compensation(self.pose[2], c.d_hat, self.p)
        return u

    def disturbance(self) -> ca.SX:
        """d of eq (2)-(4) under the configuration's u (zero without slip) [m/s]."""
        if not self.config.disturbance:
            return ca.SX.zeros(2)
        return disturbance(self.pose[2], self.control(), self.p[DISTURBANCE_SCALE])

    def error_rate(self) -> ca.SX:
        """e' along the plant and the reference motion."""
        v = self.variables
        return error_rate(self.pose, self.control(), self.p[R], self.p[DISTURBANCE_SCALE],
                          self.config.disturbance, v["v_r"], v["w_r"], v["theta_d"])

    def vdot_terms(self, candidate: Candidate) -> ca.SX:
        """(V_eD e_D', V_eL e_L', V_etheta e_theta') for the candidate's V, then, for a
        law with states q of its own, V_q . q' with q' its continuous-mode rate."""
        context = self.context()
        value = candidate.lyapunov(context)
        terms = ca.gradient(value, self.e) * self.error_rate()
        if not self.state_names:
            return terms
        rate = law_states_value(self.config.component, "state_rate",
                                self.config.component.state_rate(context))
        return ca.vertcat(terms, ca.dot(ca.gradient(value, self.state), rate))

    def function(self, name: str, outputs: list, output_names: list[str]) -> ca.Function:
        return ca.Function(name, self.inputs, outputs, self.names, output_names)


def vdot_function(config: Configuration, candidate: Candidate | None = None) -> ca.Function:
    """``vdot(e_D, ..., d_hat_y, <entries>) -> (vdot, term_D, term_L, term_theta)`` for the
    law's own candidate (its first) unless ``candidate`` is given."""
    setting = Setting(config)
    candidate = candidate or own_candidate(config)
    terms = setting.vdot_terms(candidate)
    return setting.function("vdot", [ca.sum1(terms), terms[0], terms[1], terms[2]],
                            ["vdot", "term_D", "term_L", "term_theta"])


def own_candidate(config: Configuration) -> Candidate:
    candidates = config.component.candidates
    if not candidates:
        reason = f"law {config.law!r} declares no Lyapunov candidate; pass one"
        raise ArgumentError(f"verify: {reason}", reason)
    return candidates[0]
