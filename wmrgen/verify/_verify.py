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
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._arguments import Range, whole_number
from ..errors import ArgumentError
from ..spec import NONZERO as NONZERO_RULE
from ..model import LAWS
from ..model._observer import D_MAX
from ..model._plant import DISTURBANCE_SCALE, R
from ..scenario import Scenario
from ..sim._reference_check import check_reference
from ._certificate import certify
from ._counterexample import search
from ._equilibrium import equilibrium
from ._error_dynamics import Configuration, Setting, vdot_function
from ._identity import check_identity
from ._input_bound import input_bound
from ._observer_check import ObserverBound
from ._reachable import D_MAX as SLIP_MAX, Reach, observed_reach
from ._verdict import NEAR_EQUILIBRIUM, Findings, Verdict, findings_rows, table_row
from ._zero_dynamics import heading_offset

#: Each parameter of the box spans its scenario value times [1 - GAIN_SPREAD, 1 + GAIN_SPREAD].
GAIN_SPREAD = 0.2
#: Default ranges of the variables: errors up to the paper's initial errors and
#: beyond, headings all round, t >= 0 (v_r and w_r come from the scenario's path).
DEFAULT_RANGES = {
    "e_D": (-20.0, 20.0), "e_L": (-20.0, 20.0), "e_theta": (-math.pi, math.pi),
    "t": (0.0, 100.0), "theta_d": (-math.pi, math.pi), "d_hat_x": (-2.0, 2.0),
    "d_hat_y": (-2.0, 2.0),
}


#: The range of each of a law's own states in the box, in the state's unit: it holds
#: nothing a law could know in general (an integral grows with time); --box sets it.
LAW_STATE_RANGE = (-10.0, 10.0)


def configuration_of(scenario: Scenario) -> Configuration:
    s = scenario.structure
    return Configuration(law=s.law, ndob=s.compensate, r=scenario[R],
                         disturbance=s.slip and scenario[DISTURBANCE_SCALE] != 0,
                         bounded=s.bounded and s.compensate)


def nominal_configuration(law: str) -> Configuration:
    """The theorem's setting of a law: no slip, no compensation, the unicycle r = 0 (or
    the paper's r for a law that needs r != 0, checked on a box around it)."""
    component = LAWS.get(law)
    return Configuration(law, r=0.0 if component.unicycle else Scenario()[R])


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
    for state in config.component.states:  # a law's own states: see LAW_STATE_RANGE
        box[state.name] = LAW_STATE_RANGE
    if config.bounded:  # the estimate the controller uses lies in the disc |d| <= d_max
        d_max = box[D_MAX.key][1]
        box.update({n: (-d_max, d_max) for n in ("d_hat_x", "d_hat_y")})
    return box


#: Largest magnitude of a box's bound: the search draws points uniformly between the
#: bounds and evaluates exp, tanh and squares there; at 1e200 the error dynamics
#: overflow (CasADi warned 144 lines), at 1e308 numpy cannot draw (OverflowError).
MAX_BOUND = 1e6


class BoxRange(Range):
    """One range of the box: a variable of V_dot (``e_D``, ``t``, ...) or a parameter of
    the configuration (``gains.kD``, ``observer.C[1]``), finite low <= high, each of
    magnitude at most MAX_BOUND."""

    FORM = "NAME=LO:HI, e.g. e_D=-5:5"
    LABEL = "verify: box {key}"

    def __post_init__(self):
        super().__post_init__()
        if max(abs(self.low), abs(self.high)) > MAX_BOUND:
            reason = (f"bounds of magnitude at most {MAX_BOUND:g}, got {self.low!r}:"
                      f"{self.high!r} (the search evaluates the dynamics between them)")
            raise ArgumentError(f"{self.LABEL.format(key=self.key)}: {reason}", reason)


def box_bounds(box) -> dict[str, tuple[float, float]]:
    """``box`` (a dict ``{name: (low, high)}``, or BoxRanges) as checked bounds by name; a
    later range of a name replaces an earlier one."""
    box = BoxRange.all_of(box)
    return {r.key: r.bounds for r in box}


def _box_error(reason: str, name: str | None = None) -> ArgumentError:
    """verify's error of the box (of its range ``name``, when one)."""
    return ArgumentError(f"verify: {'box ' + name + ': ' if name else ''}{reason}", reason)


def check_box(box: dict, config: Configuration) -> None:
    """Reject a box that leaves the model's domain (ArgumentError naming the range; no NaN
    later)."""
    names = Setting(config).names
    missing = [n for n in names if n not in box]
    if missing:
        raise _box_error(f"the box lacks {', '.join(missing)}")
    unknown = [n for n in box if n not in names]
    if unknown:
        raise _box_error(f"unknown name (known: {', '.join(names)})", unknown[0])
    box_bounds(box)  # each range finite, low <= high
    if box["t"][0] < 0:
        raise _box_error(f"must stay >= 0, got {box['t']}", "t")
    for entry in config.entries():
        lo, hi = box[entry.name]
        rule = entry.parameter.rule
        if not (rule.holds(lo) and rule.holds(hi)) or (rule is NONZERO_RULE and lo < 0 < hi):
            raise _box_error(f"must stay {rule.text}, got {box[entry.name]}", entry.name)
    scalar = {e.name: box[e.name] for e in config.entries() if e.index is None}
    constraints = [k for p in (config.component, config.composite) if p for k in p.constraints]
    for constraint in constraints:
        fixed = {R.key: config.r}
        if not all(k in scalar or k in fixed for k in constraint.keys):
            continue
        ranges = [scalar[k] if k in scalar else (fixed[k], fixed[k]) for k in constraint.keys]
        for corner in itertools.product(*ranges):
            if not bool(constraint.test(*corner)):
                raise _box_error(f"must keep {constraint.text} (fails at {corner})",
                                 ", ".join(constraint.keys))


def near_equilibrium(box: dict) -> dict:
    """``box`` with e_D, e_L, e_theta narrowed to [-NEAR_EQUILIBRIUM, NEAR_EQUILIBRIUM]."""
    return {**box, **{k: (-NEAR_EQUILIBRIUM, NEAR_EQUILIBRIUM) for k in ("e_D", "e_L", "e_theta")}}


def explain_terms(config: Configuration, vdot: ca.Function, point: dict[str, float],
                  candidate=None) -> dict[str, float]:
    """V_dot (the function ``vdot`` of ``config``) at ``point`` split into the claimed
    closed form's terms and the remainder."""
    setting = Setting(config)
    candidate = candidate or config.candidates()[0]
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


def _counterexamples(config: Configuration, candidate, box: dict, reach: Reach, seed: int):
    """(reachable counterexample, its terms, the near-equilibrium one, one found only
    outside the reachable set)."""
    setting = Setting(config)
    vdot = vdot_function(config, candidate)
    constraint = reach.constraint(setting)
    admits = lambda point: reach.contains(setting, point)
    inside = search(vdot, reach.narrowed(box), seed, constraint, admits)
    if inside is None:
        return None, None, None, search(vdot, box, seed)
    near = search(vdot, near_equilibrium(reach.narrowed(box)), seed, constraint, admits)
    return inside, explain_terms(config, vdot, inside.point, candidate), near, None


def verify_configuration(config: Configuration, box: dict, seed: int = 0, candidate=None,
                         reach: Reach | None = None) -> Verdict:
    """One row: ``config`` against ``candidate`` (the law's own first one by default)."""
    check_box(box, config)
    reach = reach or Reach(config.disturbance)
    if candidate is None:
        if not config.component.candidates:
            return Verdict(config, None, "no candidate", None, "not checked",
                           ["the law declares no Lyapunov candidate: nothing to check"], box,
                           None, None)
        candidate = config.candidates()[0]
    own = candidate in config.component.candidates
    identity = check_identity(config, candidate)
    certificate = certify(config, box, candidate) if identity.proved else None
    proved = certificate is not None and certificate.proved
    condition = certificate.condition if proved else ""
    if certificate is not None:
        steps = certificate.steps
    elif not identity.claimed:
        steps = ["the candidate claims no closed form: nothing to certify"]
    else:
        steps = ["the identity does not hold: no closed form to certify"]
    found = (None, None, None, None)
    if not proved or condition:
        found = _counterexamples(config, candidate, box, reach, seed)
    counterexample, terms, near, unreachable = found
    status = "proved" if identity.proved else ("remainder" if identity.claimed else "no claim")
    return Verdict(config, candidate.name, status,
                   str(identity.remainder) if identity.claimed and not identity.proved else None,
                   "proved" if proved else "failed", steps, box, counterexample, terms, near,
                   own, condition, unreachable)


@dataclass
class Plan:
    """A configuration to check: its box (the hull over its scenarios), its reachable
    set, and the scenarios that use it."""

    config: Configuration
    box: dict
    reach: Reach
    scenarios: list[Scenario] = field(default_factory=list)


def _plans(scenarios: list[Scenario], run) -> list[Plan]:
    paper = Scenario()
    found: dict[Configuration, Plan] = {}

    def add(config: Configuration, scenario: Scenario, own: bool) -> None:
        box = default_box(scenario, config)
        reach = Reach(config.disturbance)
        if config.disturbance and run is not None:
            reach = observed_reach(scenario, run(scenario))
        if config.bounded and not reach.free and reach.disturbed and \
                box[D_MAX.key][0] < SLIP_MAX * reach.scale:
            # the projection keeps |d_used - d| <= |d_hat - d| only while |d| <= d_max
            reach = Reach(True)
        plan = found.get(config)
        if plan is None:
            found[config] = Plan(config, box, reach, [scenario] if own else [])
            return
        plan.box = {k: (min(lo, plan.box[k][0]), max(hi, plan.box[k][1]))
                    for k, (lo, hi) in box.items()}
        plan.reach = plan.reach.hull(reach) if plan.reach.rate is not None else reach
        plan.scenarios += [scenario] if own else []

    for law in dict.fromkeys([*LAWS.builtin(), *(s.structure.law for s in scenarios)]):
        config = nominal_configuration(law)
        for scenario in [s for s in scenarios if s.structure.law == law] or [paper]:
            add(config, scenario, own=configuration_of(scenario) == config)
    for scenario in scenarios:
        add(configuration_of(scenario), scenario, own=True)
    return list(found.values())


def configurations(scenarios: list[Scenario]) -> list[tuple[Configuration, dict]]:
    """Distinct configurations with their boxes: first the nominal setting (no slip, no
    compensation; the unicycle r = 0 for the laws that allow it: the setting of
    Theorem 1) of the built-in laws and of every law the scenarios use, then each
    scenario's own configuration. A configuration that several scenarios share (on
    different paths, with different gains) gets the hull of their boxes."""
    return [(p.config, p.box) for p in _plans(scenarios, None)]


def _findings(plan: Plan, run) -> Findings:
    """Equilibrium, heading offset and input bound of a plan, checked against its runs, and
    the observer's error bound on those of them it applies to (a diverged run is not
    checked)."""
    config, box = plan.config, plan.box
    heading = heading_offset(config) if not config.disturbance else None
    bound = input_bound(config, plan.reach.narrowed(box))
    observer = ObserverBound()
    if run is not None:
        for scenario in plan.scenarios:
            result = run(scenario)
            if result.status == "diverged":
                continue
            if ObserverBound.applies(scenario):
                observer.check(scenario.name, result)
            if bound is not None and bound.proved:
                bound.check(scenario.name, float(np.max(np.abs(result.v))),
                            float(np.max(np.abs(result.w))))
            if heading is not None and heading.offset is not None:
                heading.check(scenario, result)
    by_scenario = {}
    for scenario in plan.scenarios:
        own = equilibrium(config, default_box(scenario, config))
        by_scenario[scenario.name] = {"on_box": own.on_box, "why": own.derivation[-1]}
    return Findings(equilibrium(config, box), heading, bound, plan.reach.describe(), by_scenario,
                    observer if observer.runs else None)


def verify(scenarios: list[Scenario], seed: int = 0, box_override=None, progress=print,
           run=None) -> list[Verdict]:
    """Every row (configuration x candidate) of ``scenarios``, with ``box_override`` (a
    dict ``{name: (low, high)}`` or BoxRanges) replacing those ranges of every box that
    has the name. ``run(scenario)`` gives a SimulationResult: the runs bound the
    observer's error (the reachable set) and are checked against the a-priori input
    bound, the heading offset and the observer's error bound; without it the estimate
    of a disturbed loop is left free on the box. A ``seed`` that is not a whole number
    >= 0 raises ArgumentError, before any work."""
    whole_number(seed, "seed", least=0, where="verify")
    override = box_bounds(box_override)
    verdicts = []
    plans = _plans(scenarios, run)
    known = set().union(*(Setting(p.config).names for p in plans))
    unknown = sorted(set(override) - known)
    if unknown:
        raise _box_error(f"unknown name (known: {', '.join(sorted(known))})", unknown[0])
    for plan in plans:
        names = set(Setting(plan.config).names)
        plan.box = {**plan.box, **{k: v for k, v in override.items() if k in names}}
        check_box(plan.box, plan.config)
        findings = _findings(plan, run)
        candidates = list(plan.config.candidates())
        if not plan.config.component.candidates:
            candidates.insert(0, None)
        for candidate in candidates:
            verdict = verify_configuration(plan.config, plan.box, seed, candidate, plan.reach)
            verdict.findings = findings
            verdicts.append(verdict)
            if progress:
                progress(table_row(verdict))
        if progress:
            progress(findings_rows(plan.config, findings))
    return verdicts
