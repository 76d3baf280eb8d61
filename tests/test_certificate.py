"""wmrgen.verify._certificate: interval sign proofs, the normaliser's sector, and the
box certificate of V_dot <= 0 for the laws' claimed closed forms."""

from __future__ import annotations

import math
import re

import casadi as ca
import pytest

from wmrgen.model import INDEFINITE, SQUARE, Candidate, Sector, Term
from wmrgen.model._lyapunov import lyapunov
from wmrgen.model._normaliser import normalised, normaliser_function
from wmrgen.scenario import Scenario
from wmrgen.verify import (Configuration, Setting, certify, default_box, is_odd, prove_sector,
                           prove_sign)

BFLBC = Configuration()
BC = Configuration(law="bc")


@pytest.fixture(scope="module")
def box():
    return default_box(Scenario(), BFLBC)


@pytest.fixture(scope="module")
def bc_box():
    return default_box(Scenario(), BC)


@pytest.fixture(scope="module")
def setting():
    return Setting(BFLBC)


@pytest.fixture(scope="module")
def normaliser_sector(setting):
    """The sector of the BFLBC claim's e_D n(e_D) factor, as the law declares it."""
    (term, _) = BFLBC.component.candidates[0].claim(setting.context())
    assert isinstance(term.sign, Sector) and term.sign.variable == "e_D"
    return term.sign


def scalar(name: str, expression_of) -> ca.Function:
    x = ca.SX.sym("x")
    return ca.Function(name, [x], [expression_of(x)], ["x"], ["value"])


@pytest.mark.parametrize(("expression_of", "sign", "interval"), [
    (lambda x: x**2 + 1, ">0", (-3.0, 3.0)),
    (lambda x: -ca.exp(x), "<=0", (-5.0, 5.0)),
    (lambda x: x**2, ">=0", (-2.0, 7.0)),
    (lambda x: ca.cos(x) - 2, "<=0", (-10.0, 10.0)),
    (lambda x: ca.tanh(x) + 1.5, ">0", (-100.0, 100.0)),
], ids=["x^2+1>0", "-exp<=0", "x^2>=0", "cos-2<=0", "tanh+1.5>0"])
def test_prove_sign_proves_true_facts(expression_of, sign, interval):
    proof = prove_sign(scalar("fact", expression_of), {"x": interval}, sign)
    assert proof.proved, proof.reason
    assert proof.boxes >= 1


@pytest.mark.parametrize(("expression_of", "sign", "interval"), [
    (lambda x: x - 1, ">0", (0.0, 3.0)),  # crosses zero: a violated box must still be found
    (lambda x: x - 1, ">0", (0.0, 0.9)),
    (lambda x: x**2 + 1, "<=0", (-3.0, 3.0)),
    (lambda x: -ca.exp(x), ">=0", (-5.0, 5.0)),
    (lambda x: ca.sin(x), "<=0", (0.0, 3.0)),
], ids=["x-1>0-crossing", "x-1>0", "x^2+1<=0", "-exp>=0", "sin<=0"])
def test_prove_sign_refuses_false_facts(expression_of, sign, interval):
    proof = prove_sign(scalar("false_fact", expression_of), {"x": interval}, sign)
    assert not proof.proved
    assert "violated" in proof.reason


def test_prove_sign_does_not_claim_a_touching_bound():
    """x^2 > 0 fails only at the single point 0: undecided, and certainly not proved."""
    proof = prove_sign(scalar("touching", lambda x: x**2), {"x": (-1.0, 1.0)}, ">0")
    assert not proof.proved
    assert "cannot decide" in proof.reason or "undecided" in proof.reason


def test_normaliser_is_odd():
    assert is_odd(normaliser_function()) is True


@pytest.mark.parametrize("expression_of", [
    lambda x: x + x**2, lambda x: ca.cos(x), lambda x: ca.tanh(x) + 1e-3, lambda x: ca.exp(x) - 1,
], ids=["x+x^2", "cos", "tanh+eps", "exp-1"])
def test_is_odd_refuses_non_odd_functions(expression_of):
    assert is_odd(scalar("not_odd", expression_of)) is False


@pytest.mark.parametrize("expression_of", [
    lambda x: x**3, lambda x: ca.sin(x), lambda x: ca.atan(x) * ca.cos(x),
], ids=["x^3", "sin", "atan*cos"])
def test_is_odd_accepts_odd_functions(expression_of):
    assert is_odd(scalar("odd", expression_of)) is True


@pytest.mark.parametrize("reach", [20.0, 1e3, 1e5], ids=lambda r: f"|e_D|<={r:g}")
def test_sector_holds_on_wide_error_ranges(setting, normaliser_sector, box, reach):
    ok, why = prove_sector(setting, normaliser_sector, {**box, "e_D": (-reach, reach)})
    assert ok, why
    assert "f odd" in why


def test_sector_holds_on_the_default_box(setting, normaliser_sector, box):
    ok, why = prove_sector(setting, normaliser_sector, box)
    assert ok, why


def test_sector_of_the_normaliser_written_directly(setting, box):
    """The same proof from a Sector built here on the normaliser of reading R5."""
    ok, why = prove_sector(setting, Sector("e_D", lambda x: normalised(x, setting.p)), box)
    assert ok, why


@pytest.mark.parametrize(("function", "reason"), [
    (lambda x: x + x**2, "f is not odd"),
    (lambda x: -x, r"f' > 0 on \[0, 0.5\] not proved: violated"),
    (lambda x: ca.sin(x), r"f > 0 on \[0.5, 20(\.0)?\] not proved: violated on"),
], ids=["not-odd", "decreasing", "sin"])
def test_sector_fails_with_a_reason(setting, box, function, reason):
    ok, why = prove_sector(setting, Sector("e_D", function), box)
    assert not ok
    assert re.search(reason, why), why


def test_bflbc_certified_on_the_default_box(box):
    certificate = certify(BFLBC, box)
    assert certificate.proved, certificate.steps
    assert len(certificate.steps) == 4  # a factor and a coefficient step per term
    assert all("proved" in step or "a square" in step or "f odd" in step
               for step in certificate.steps)


def test_bc_certified_on_the_default_box(bc_box):
    """Changed on purpose: BC is certified against its own (Kanayama) candidate, whose
    closed form has no cross term; it used to fail on eq (14)'s indefinite one."""
    certificate = certify(BC, bc_box)
    assert certificate.proved, certificate.steps
    assert len(certificate.steps) == 4
    assert certificate.steps[0].startswith("factor e_D^2 >= 0: a square (")  # by intervals


def unit_weight(c):
    return lyapunov(c.e, 1.0)


def with_cross_term(c):
    """Kanayama's closed form for V of weight 1: the cross term (1 - k2) v_r e_L sin e_theta
    has no sign."""
    p, v_r, sin_e = c.p, c.ref.v_r, ca.sin(c.e[2])
    return [Term("e_D^2", -p["gains.k1"], c.e[0] ** 2, SQUARE),
            Term("e_L sin(e_theta)", (1 - p["gains.k2"]) * v_r, c.e[1] * sin_e, INDEFINITE),
            Term("v_r sin^2(e_theta)", -p["gains.k3"] * v_r, sin_e**2, SQUARE)]


def test_indefinite_cross_term_is_not_certified(bc_box):
    certificate = certify(BC, bc_box, Candidate("weight 1", unit_weight, with_cross_term))
    assert not certificate.proved
    assert "factor e_L sin(e_theta) is indefinite: no sign certificate" in certificate.steps


def test_candidate_without_claim_is_not_certified(box):
    certificate = certify(BFLBC, box, Candidate("no claim", unit_weight))
    assert not certificate.proved
    assert certificate.steps == ["the candidate claims no closed form"]


def test_unknown_sign_is_refused(bc_box):
    def claim(c):
        return [Term("e_D^2", -c.p["gains.k1"], c.e[0] ** 2, "positive")]
    with pytest.raises(ValueError, match="term e_D\\^2: unknown sign 'positive'"):
        certify(BC, bc_box, Candidate("odd sign", unit_weight, claim))


NEGATIVE_TIME = {"t": (-1.0, 0.0)}


def test_negative_time_makes_the_ramp_coefficient_positive(box):
    """For t < 0, -kD (1 - exp(-t/T)) > 0: the certificate must fail there
    (check_box forbids such a box; certify is called directly)."""
    kD, T, t = box["gains.kD"][0], box["gains.T"][0], NEGATIVE_TIME["t"][0]
    assert -kD * (1 - math.exp(-t / T)) > 0  # the premise, at the box corner
    certificate = certify(BFLBC, {**box, **NEGATIVE_TIME})
    assert not certificate.proved
    failed = [s for s in certificate.steps if s.startswith("coefficient of e_D n(e_D)")]
    assert len(failed) == 1 and "proved" not in failed[0]


def test_negative_time_failure_is_reported_as_violated(box):
    certificate = certify(BFLBC, {**box, **NEGATIVE_TIME})
    failed = [s for s in certificate.steps if s.startswith("coefficient of e_D n(e_D)")]
    assert "violated" in failed[0]


def test_negative_gain_fails_with_the_violated_box(bc_box):
    """k1 < 0 makes -k1 e_D^2 positive: the coefficient step names the violated box."""
    certificate = certify(BC, {**bc_box, "gains.k1": (-2.0, -1.0)})
    assert not certificate.proved
    (step,) = [s for s in certificate.steps if s.startswith("coefficient of e_D^2")]
    assert step.startswith("coefficient of e_D^2 <= 0 on the box: violated on")
    assert "'gains.k1': (-2.0, -1.0)" in step


# -- claims that would be unsound if their signs were taken on trust -----------------------

def test_a_square_factor_is_checked_not_trusted(bc_box):
    """-e_D^2 labelled SQUARE with coefficient -k1 would 'prove' V_dot = +k1 e_D^2 <= 0."""
    def claim(c):
        return [Term("e_D^2", -c.p["gains.k1"], -c.e[0] ** 2, SQUARE)]
    certificate = certify(BC, bc_box, Candidate("negated square", unit_weight, claim))
    assert not certificate.proved
    assert certificate.steps[0].startswith("factor e_D^2 >= 0 not proved: violated")


def test_a_sector_factor_must_be_x_f_of_x(bc_box):
    """The sector proves x f(x) >= 0; a factor that is something else is not certified."""
    def claim(c):
        e_D = c.e[0]
        return [Term("e_D tanh(e_D)", -c.p["gains.k1"], -e_D * ca.tanh(e_D),
                     Sector("e_D", ca.tanh))]
    certificate = certify(BC, bc_box, Candidate("wrong sector", unit_weight, claim))
    assert not certificate.proved
    assert certificate.steps[0] == "factor e_D tanh(e_D) is not e_D f(e_D) for the sector's f"


def test_a_true_sector_factor_is_certified(bc_box):
    def claim(c):
        e_D = c.e[0]
        return [Term("e_D tanh(e_D)", -c.p["gains.k1"], e_D * ca.tanh(e_D),
                     Sector("e_D", ca.tanh))]
    certificate = certify(BC, bc_box, Candidate("true sector", unit_weight, claim))
    assert certificate.proved, certificate.steps
