"""wmrgen.certificate: interval sign proofs, the normaliser's sector, and the
box certificate of V_dot <= 0 for the closed forms."""

from __future__ import annotations

import math

import casadi as ca
import pytest

from wmrgen.certificate import certify, normaliser_is_odd, prove_sector, prove_sign
from wmrgen.parameters import Scenario
from wmrgen.verify import default_box


@pytest.fixture(scope="module")
def box():
    return default_box(Scenario())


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
    assert normaliser_is_odd() is True


@pytest.mark.parametrize("reach", [20.0, 1e3, 1e5], ids=lambda r: f"|e_D|<={r:g}")
def test_sector_holds_on_wide_error_ranges(box, reach):
    ok, why = prove_sector({**box, "e_D": (-reach, reach)})
    assert ok, why
    assert "n odd" in why


def test_sector_holds_on_the_default_box(box):
    ok, why = prove_sector(box)
    assert ok, why


def test_bflbc_certified_on_the_default_box(box):
    certificate = certify("bflbc", box)
    assert certificate.proved, certificate.steps
    assert len(certificate.steps) == 4  # a factor and a coefficient step per term
    assert all("proved" in step or "a square" in step or "n odd" in step
               for step in certificate.steps)


def test_bc_not_certified_cross_term_is_indefinite(box):
    certificate = certify("bc", box)
    assert not certificate.proved
    assert any("indefinite" in step for step in certificate.steps)


NEGATIVE_TIME = {"t": (-1.0, 0.0)}


def test_negative_time_makes_the_ramp_coefficient_positive(box):
    """For t < 0, -kD (1 - exp(-t/T)) > 0: the certificate must fail there
    (check_box forbids such a box; certify is called directly)."""
    kD, T, t = box["kD"][0], box["T"][0], NEGATIVE_TIME["t"][0]
    assert -kD * (1 - math.exp(-t / T)) > 0  # the premise, at the box corner
    certificate = certify("bflbc", {**box, **NEGATIVE_TIME})
    assert not certificate.proved
    failed = [s for s in certificate.steps if s.startswith("coefficient of e_D n(e_D)")]
    assert len(failed) == 1 and "proved" not in failed[0]


def test_negative_time_failure_is_reported_as_violated(box):
    certificate = certify("bflbc", {**box, **NEGATIVE_TIME})
    failed = [s for s in certificate.steps if s.startswith("coefficient of e_D n(e_D)")]
    assert "violated" in failed[0]
