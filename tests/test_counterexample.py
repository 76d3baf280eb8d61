"""wmrgen.verify._counterexample: certified points of a box with V_dot > 0."""

from __future__ import annotations

import numpy as np
import pytest

from wmrgen.model import Candidate
from wmrgen.model._lyapunov import lyapunov
from wmrgen.scenario import Scenario
from wmrgen.verify import Configuration, certified_value, default_box, search, vdot_function

#: The closed forms below are exact identities of the graphs; evaluating both in
#: double differs by rounding of ~50 operations on terms of size O(100).
CLOSED_FORM_RTOL = 1e-12

BC = Configuration(law="bc")
R1 = Configuration(r=1.0)
#: eq (14)'s V with the weight fixed at 1 (the paper's kL), the candidate BC used
#: to be checked against: with k2 != 1 its V_dot has an indefinite cross term.
#: (BC's own Kanayama candidate is proved now, so it has no counterexample.)
UNIT_WEIGHT = Candidate("weight 1", lambda c: lyapunov(c.e, 1.0))


def short(point: dict) -> dict:
    """Box names to the closed forms' symbols: gains.k1 -> k1, normaliser.E -> E."""
    return {name.rpartition(".")[2]: value for name, value in point.items()}


def bc_closed_form(point: dict) -> tuple[float, float]:
    """(V_dot, sum of |terms|) of eq (5) for V of weight 1 on the nominal unicycle, numpy."""
    p = short(point)
    sin_e = np.sin(p["e_theta"])
    terms = np.array([-p["k1"] * p["e_D"] ** 2,
                      (1 - p["k2"]) * p["v_r"] * p["e_L"] * sin_e,
                      -p["k3"] * p["v_r"] * sin_e**2])
    return float(terms.sum()), float(np.abs(terms).sum())


def normaliser(e, E, a):
    """n(e) of reading R5 from its definition (logistic memberships, n'(0) = 1)."""
    def sigma(x):
        return (1 + np.tanh(x / 2)) / 2
    c = 2 / a * np.arctanh(np.sqrt(1 - 2 / (E * a)))
    return E * (sigma(a * (e - c)) - sigma(-a * (e + c)))


def r1_closed_form(point: dict) -> tuple[float, float]:
    """(V_dot, sum of |terms|) of eq (6) at r = 1: eq (19) and the remainder -e_L w."""
    p = short(point)
    n = normaliser(p["e_D"], p["E"], p["slope"])
    w = p["w_r"] + p["kL"] * p["v_r"] * p["e_L"] + p["ktheta"] * np.sin(p["e_theta"])
    terms = np.array([-p["kD"] * (1 - np.exp(-p["t"] / p["T"])) * p["e_D"] * n,
                      -p["ktheta"] / p["kL"] * np.sin(p["e_theta"]) ** 2,
                      -p["e_L"] * w])
    return float(terms.sum()), float(np.abs(terms).sum())


CASES = {"bc-weight-1": (BC, UNIT_WEIGHT, bc_closed_form),
         "bflbc-r1": (R1, None, r1_closed_form)}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    config, candidate, closed_form = CASES[request.param]
    box = default_box(Scenario(), config)
    vdot = vdot_function(config, candidate)
    return vdot, box, closed_form, search(vdot, box, seed=0)


def test_counterexample_is_certified(case):
    _, _, _, hit = case
    assert hit is not None
    lo, hi = hit.vdot_interval
    assert 0 < lo <= hit.vdot <= hi


def test_counterexample_lies_in_the_box(case):
    _, box, _, hit = case
    assert set(hit.point) == set(box)
    outside = {n: v for n, v in hit.point.items() if not box[n][0] <= v <= box[n][1]}
    assert not outside


def test_counterexample_matches_the_numpy_closed_form(case):
    _, _, closed_form, hit = case
    value, scale = closed_form(hit.point)
    assert value > 0
    assert abs(value - hit.vdot) <= CLOSED_FORM_RTOL * scale


def test_counterexample_terms_add_up(case):
    _, _, _, hit = case
    assert set(hit.terms) == {"term_D", "term_L", "term_theta"}
    assert sum(hit.terms.values()) == pytest.approx(hit.vdot, rel=CLOSED_FORM_RTOL)


def test_certified_value_encloses_the_graph(case):
    vdot, _, _, hit = case
    lo, hi = certified_value(vdot, hit.point)
    value = float(vdot(*[hit.point[n] for n in vdot.name_in()])[0])
    assert lo <= value <= hi


@pytest.mark.parametrize("seed", [0, 7])
def test_search_is_deterministic(case, seed):
    vdot, box, _, _ = case
    first, second = search(vdot, box, seed=seed), search(vdot, box, seed=seed)
    assert first is not None and second is not None
    assert first.point == second.point
    assert first.vdot == second.vdot


@pytest.mark.parametrize("config", [Configuration(), BC], ids=lambda c: c.label)
def test_no_counterexample_where_the_claim_is_proved(config):
    """bflbc r=0 nominal (Theorem 1) and, since BC is checked against its own
    Kanayama candidate, bc r=0 nominal too."""
    assert search(vdot_function(config), default_box(Scenario(), config), seed=0) is None
