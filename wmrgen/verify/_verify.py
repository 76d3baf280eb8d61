"""``wmrgen verify``: each law's Lyapunov claim checked per controller configuration.

For each configuration the scenarios use (plus the theorem's own setting, the
nominal unicycle, for the built-in laws and every law used): the exact
identity of V_dot against the claimed closed form of the law's candidate, a
sign certificate on a box when the identity holds, and otherwise a certified
counterexample. Writes ``out/verify.json``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

from .._io import write_json
from ..spec import NONZERO as NONZERO_RULE
from ..model import LAWS
from ..model._observer import GAIN, ndob_rate_function
from ..model._plant import DISTURBANCE_SCALE, R, input_matrix
from ..scenario import Scenario
from ..sim._reference_check import check_reference
from ._algebra import to_sympy
from ._certificate import certify
from ._counterexample import Counterexample, search
from ._error_dynamics import Configuration, Setting, own_candidate, vdot_function
from ._identity import check_identity

#: Each parameter of the box spans its scenario value times [1 - GAIN_SPREAD, 1 + GAIN_SPREAD].
GAIN_SPREAD = 0.2
#: Default ranges of the variables: errors up to the paper's initial errors and
#: beyond, headings all round, t >= 0 (v_r and w_r come from the scenario's path).
DEFAULT_RANGES = {
    "e_D": (-20.0, 20.0), "e_L": (-20.0, 20.0), "e_theta": (-math.pi, math.pi),
    "t": (0.0, 100.0), "theta_d": (-math.pi, math.pi), "d_hat_x": (-2.0, 2.0),
    "d_hat_y": (-2.0, 2.0),
}


def configuration_of(scenario: Scenario) -> Configuration:
    s = scenario.structure
    return Configuration(law=s.law, ndob=s.compensate, r=scenario[R],
                         disturbance=s.slip and scenario[DISTURBANCE_SCALE] != 0)


def default_box(scenario: Scenario, config: Configuration) -> dict[str, tuple[float, float]]:
    """:data:`DEFAULT_RANGES`, the ranges of v_r and w_r of the scenario's path over its
    horizon, and each parameter of ``config`` spread by GAIN_SPREAD around the
    scenario's value."""
    profile = check_reference(scenario)
    box = dict(DEFAULT_RANGES)
    for name in ("v_r", "w_r"):
        box[name] = (float(np.min(profile[name])), float(np.max(profile[name])))
    for entry in config.entries():
        value = scenario[entry.parameter.key]
        value = value if entry.index is None else value[entry.index]
        box[entry.name] = (value * (1 - GAIN_SPREAD), value * (1 + GAIN_SPREAD))
        if value < 0:
            box[entry.name] = box[entry.name][::-1]
    return box


def check_box(box: dict, config: Configuration) -> None:
    """Reject a box that leaves the model's domain (clear message, no NaN later)."""
    names = Setting(config).names
    missing = [n for n in names if n not in box]
    if missing:
        raise ValueError(f"the box lacks {', '.join(missing)}")
    unknown = [n for n in box if n not in names]
    if unknown:
        raise ValueError(f"box {unknown[0]}: unknown name (known: {', '.join(names)})")
    for name, (lo, hi) in box.items():
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"box {name}: bounds must be finite numbers, got {lo}, {hi}")
        if not lo <= hi:
            raise ValueError(f"box {name}: lower bound {lo} above upper bound {hi}")
    if box["t"][0] < 0:
        raise ValueError(f"box t: must stay >= 0, got {box['t']}")
    for entry in config.entries():
        lo, hi = box[entry.name]
        rule = entry.parameter.rule
        if not (rule.holds(lo) and rule.holds(hi)) or (rule is NONZERO_RULE and lo < 0 < hi):
            raise ValueError(f"box {entry.name}: must stay {rule.text}, got {box[entry.name]}")
    scalar = {e.name: box[e.name] for e in config.entries() if e.index is None}
    constraints = [k for p in (config.component, config.composite) if p for k in p.constraints]
    for constraint in constraints:
        fixed = {R.key: config.r}
        if not all(k in scalar or k in fixed for k in constraint.keys):
            continue
        ranges = [scalar[k] if k in scalar else (fixed[k], fixed[k]) for k in constraint.keys]
        for corner in itertools.product(*ranges):
            if not bool(constraint.test(*corner)):
                raise ValueError(f"box {', '.join(constraint.keys)}: must keep {constraint.text} "
                                 f"(fails at {corner})")


#: Half-width of the errors' ranges in the near-equilibrium search [m, m, rad]:
#: a counterexample there shows V_dot > 0 arbitrarily close to E = 0, not only
#: at the far corners of the box.
NEAR_EQUILIBRIUM = 0.1


def near_equilibrium(box: dict) -> dict:
    """``box`` with e_D, e_L, e_theta narrowed to [-NEAR_EQUILIBRIUM, NEAR_EQUILIBRIUM]."""
    return {**box, **{k: (-NEAR_EQUILIBRIUM, NEAR_EQUILIBRIUM) for k in ("e_D", "e_L", "e_theta")}}


@dataclass
class Verdict:
    config: Configuration
    lyapunov: str | None  # the candidate's name; None when the law declares none
    identity: str
    remainder: str | None
    certificate: str
    certificate_steps: list[str]
    box: dict
    counterexample: Counterexample | None
    terms: dict | None
    near: Counterexample | None = None  # the same search with errors within NEAR_EQUILIBRIUM

    def as_dict(self) -> dict:
        def point(ce, terms=None):
            if ce is None:
                return None
            out = {"point": ce.point, "vdot": ce.vdot, "vdot_interval": list(ce.vdot_interval)}
            return out | ({"terms": terms} if terms is not None else {})
        return {"config": self.config.as_dict(), "lyapunov": self.lyapunov,
                "identity": self.identity, "remainder": self.remainder,
                "certificate": self.certificate, "certificate_steps": self.certificate_steps,
                "box": {k: list(v) for k, v in self.box.items()},
                "counterexample": point(self.counterexample, self.terms),
                "counterexample_near_equilibrium": point(self.near)}


def explain_terms(config: Configuration, vdot: ca.Function, point: dict[str, float]) -> dict[str, float]:
    """V_dot (the function ``vdot`` of ``config``) at ``point`` split into the claimed
    closed form's terms and the remainder."""
    setting = Setting(config)
    candidate = own_candidate(config)
    values = [point[n] for n in setting.names]
    total = float(vdot(*values)[0])
    if candidate.claim is None:
        return {"V_dot (no closed form claimed)": total}
    terms = candidate.claim(setting.context())
    evaluate = setting.function("terms", [t.coefficient * t.factor for t in terms],
                                [f"term_{i}" for i in range(len(terms))])
    explained = {f"closed form: {t.name}": float(v) for t, v in zip(terms, evaluate.call(values))}
    explained["remainder (not in the closed form)"] = total - sum(explained.values())
    return explained


def verify_configuration(config: Configuration, box: dict, seed: int = 0) -> Verdict:
    check_box(box, config)
    if not config.component.candidates:
        return Verdict(config, None, "no candidate", None, "not checked",
                       ["the law declares no Lyapunov candidate: nothing to check"], box, None,
                       None)
    candidate = own_candidate(config)
    identity = check_identity(config)
    certificate = certify(config, box) if identity.proved else None
    proved = certificate is not None and certificate.proved
    if certificate is not None:
        steps = certificate.steps
    elif not identity.claimed:
        steps = ["the candidate claims no closed form: nothing to certify"]
    else:
        steps = ["the identity does not hold: no closed form to certify"]
    counterexample, terms, near = None, None, None
    if not proved:
        vdot = vdot_function(config)
        counterexample = search(vdot, box, seed)
        if counterexample is not None:
            terms = explain_terms(config, vdot, counterexample.point)
            near = search(vdot, near_equilibrium(box), seed)
    status = "proved" if identity.proved else ("remainder" if identity.claimed else "no claim")
    return Verdict(config, candidate.name, status,
                   str(identity.remainder) if identity.claimed and not identity.proved else None,
                   "proved" if proved else "failed", steps, box, counterexample, terms, near)


def configurations(scenarios: list[Scenario]) -> list[tuple[Configuration, dict]]:
    """Distinct configurations with their boxes: first the nominal unicycle (r = 0, no
    slip, no compensation; the setting of Theorem 1) of the built-in laws and of every
    law the scenarios use, then each scenario's own configuration. A configuration
    that several scenarios share (on different paths, with different gains) gets the
    hull of their boxes."""
    paper = Scenario()
    found: dict[Configuration, dict] = {}

    def add(config: Configuration, scenario: Scenario) -> None:
        box = default_box(scenario, config)
        if config in found:
            box = {k: (min(lo, found[config][k][0]), max(hi, found[config][k][1]))
                   for k, (lo, hi) in box.items()}
        found[config] = box

    for law in dict.fromkeys([*LAWS.builtin(), *(s.structure.law for s in scenarios)]):
        for scenario in [s for s in scenarios if s.structure.law == law] or [paper]:
            add(Configuration(law), scenario)
    for scenario in scenarios:
        add(configuration_of(scenario), scenario)
    return list(found.items())


def verify(scenarios: list[Scenario], seed: int = 0, box_override: dict | None = None,
           progress=print) -> list[Verdict]:
    verdicts = []
    found = configurations(scenarios)
    known = set().union(*(Setting(config).names for config, _ in found))
    unknown = sorted(set(box_override or {}) - known)
    if unknown:
        raise ValueError(f"box {unknown[0]}: unknown name (known: {', '.join(sorted(known))})")
    for config, box in found:
        names = set(Setting(config).names)
        box = {**box, **{k: v for k, v in (box_override or {}).items() if k in names}}
        verdicts.append(verify_configuration(config, box, seed))
        if progress:
            progress(table_row(verdicts[-1]))
    return verdicts


def table_header() -> str:
    return f"{'configuration':<32} {'identity':<10} {'certificate':<12} counterexample"


#: Longest remainder printed in the table; verify.json always has the whole one.
REMAINDER_SHOWN = 160


def table_row(v: Verdict) -> str:
    """One table line, and the exact remainder under it when the identity fails."""
    if v.counterexample is not None:
        p = v.counterexample.point
        where = ", ".join(f"{k}={p[k]:.3g}" for k in ("e_D", "e_L", "e_theta", "v_r", "w_r", "t"))
        cell = f"V_dot = {v.counterexample.vdot:.4g} > 0 at {where}"
    else:
        cell = "none (proved on box)" if v.certificate == "proved" else "none found"
    row = f"{v.config.label:<32} {v.identity:<10} {v.certificate:<12} {cell}"
    if v.near is not None:
        p = v.near.point
        where = ", ".join(f"{k}={p[k]:.3g}" for k in ("e_D", "e_L", "e_theta"))
        row += f"\n{'':<4}near E = 0 (|e| <= {NEAR_EQUILIBRIUM:g}): V_dot = {v.near.vdot:.3g} > 0 at {where}"
    if v.remainder:
        shown = v.remainder if len(v.remainder) <= REMAINDER_SHOWN else (
            v.remainder[:REMAINDER_SHOWN] + f" ... ({len(v.remainder)} characters, see verify.json)")
        row += f"\n{'':<4}V_dot - closed form = {shown}"
    return row


def write_verdicts(verdicts: list[Verdict], path: Path) -> Path:
    return write_json(path, [v.as_dict() for v in verdicts])


def observer_identity() -> bool:
    """d_hat' == L (d - d_hat) exactly, on the sympy translation of the generated ndob_rate graph."""
    z = sp.symbols("z_x z_y", real=True)
    xi = sp.symbols("x y", real=True)
    theta, r, L = sp.symbols("theta r L", real=True)
    u = sp.symbols("v w", real=True)
    d = sp.symbols("d_x d_y", real=True)
    z_dot, d_hat = to_sympy(ndob_rate_function(), [list(z), list(xi), [theta], list(u), [r], [L]])
    g_graph = ca.Function("g", [th := ca.SX.sym("th"), rr := ca.SX.sym("rr")],
                          [ca.reshape(input_matrix(th, rr), 4, 1)])
    (g_flat,) = to_sympy(g_graph, [[theta], [r]])
    g = sp.Matrix(2, 2, g_flat).T  # column-major nonzeros
    xi_dot = g * sp.Matrix(u) + sp.Matrix(d)
    d_hat_m = sp.Matrix(d_hat)
    rate = d_hat_m.jacobian(z) * sp.Matrix(z_dot) + d_hat_m.jacobian(xi) * xi_dot
    difference = sp.simplify(rate - L * (sp.Matrix(d) - d_hat_m))
    return difference == sp.zeros(2, 1)


#: Slack of the run check of the observer bound [m/s]: d' is taken by central
#: differences at dt = 0.01 s and the run itself is RK4 (errors ~1e-7 measured).
OBSERVER_BOUND_SLACK = 1e-5


def observer_bound_excess(result) -> float:
    """max over the run of (|d_hat - d| - bound), per component; <= slack means it holds.

    Only for a ``continuous`` run: the bound is that of the continuous observer."""
    d = np.c_[result.d_x, result.d_y]
    d_hat = np.c_[result.d_hat_x, result.d_hat_y]
    error, bound = estimation_error_bound(result.t, d, d_hat, result.scenario[GAIN])
    return float(np.max(error - bound))


def estimation_error_bound(t: np.ndarray, d: np.ndarray, d_hat: np.ndarray, L: float):
    """(error, bound) per component: |e(t)| <= exp(-L t) |e(0)| + (1 - exp(-L t)) max|d'| / L,
    the bound of e' = -L e - d' (e = d_hat - d); d' by central differences."""
    error = d_hat - d
    rate = np.gradient(d, t, axis=0)
    sup_rate = np.maximum.accumulate(np.abs(rate), axis=0)
    decay = np.exp(-L * t)[:, None]
    bound = decay * np.abs(error[0]) + (1 - decay) * sup_rate / L
    return np.abs(error), bound
