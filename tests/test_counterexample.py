"""wmrgen.counterexample: certified points of a box with V_dot > 0."""

from __future__ import annotations

import numpy as np
import pytest

from wmrgen.counterexample import certified_value, search
from wmrgen.error_dynamics import Configuration, vdot_function
from wmrgen.parameters import Scenario
from wmrgen.verify import default_box

#: The BC closed form is an exact identity of the graph; evaluating both in
#: double differs by rounding of ~50 operations on terms of size O(100).
CLOSED_FORM_RTOL = 1e-12


@pytest.fixture(scope="module")
def box():
    return default_box(Scenario())


@pytest.fixture(scope="module")
def bc_vdot():
    return vdot_function(Configuration(law="bc"))


@pytest.fixture(scope="module")
def bc_hit(bc_vdot, box):
    return search(bc_vdot, box, seed=0)


def bc_closed_form(p: dict) -> tuple[float, float]:
    """(V_dot, sum of |terms|) of eq (5) on the nominal unicycle, plain numpy."""
    sin_e = np.sin(p["e_theta"])
    terms = np.array([-p["k1"] * p["e_D"] ** 2,
                      (1 - p["k2"] / p["kL"]) * p["v_r"] * p["e_L"] * sin_e,
                      -(p["k3"] / p["kL"]) * p["v_r"] * sin_e**2])
    return float(terms.sum()), float(np.abs(terms).sum())


def test_bc_counterexample_is_certified(bc_hit):
    assert bc_hit is not None
    lo, hi = bc_hit.vdot_interval
    assert 0 < lo <= bc_hit.vdot <= hi


def test_bc_counterexample_lies_in_the_box(bc_hit, box):
    assert set(bc_hit.point) == set(box)
    outside = {n: v for n, v in bc_hit.point.items() if not box[n][0] <= v <= box[n][1]}
    assert not outside


def test_bc_counterexample_matches_the_numpy_closed_form(bc_hit):
    value, scale = bc_closed_form(bc_hit.point)
    assert value > 0
    assert abs(value - bc_hit.vdot) <= CLOSED_FORM_RTOL * scale


def test_bc_counterexample_terms_add_up(bc_hit):
    assert set(bc_hit.terms) == {"term_D", "term_L", "term_theta"}
    assert sum(bc_hit.terms.values()) == pytest.approx(bc_hit.vdot, rel=CLOSED_FORM_RTOL)


def test_certified_value_encloses_the_graph(bc_hit, bc_vdot):
    lo, hi = certified_value(bc_vdot, bc_hit.point)
    value = float(bc_vdot(*[bc_hit.point[n] for n in bc_vdot.name_in()])[0])
    assert lo <= value <= hi


@pytest.mark.parametrize("seed", [0, 7])
def test_search_is_deterministic(bc_vdot, box, seed):
    first, second = search(bc_vdot, box, seed=seed), search(bc_vdot, box, seed=seed)
    assert first is not None and second is not None
    assert first.point == second.point
    assert first.vdot == second.vdot


def test_no_counterexample_where_the_theorem_is_proved(box):
    assert search(vdot_function(Configuration()), box, seed=0) is None
