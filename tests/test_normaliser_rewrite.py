"""The normaliser codegen computes (one exp, eq N1) against the model's (two logistics
by tanh, eq 6 as reading R5 reads it, what verify reads): equal as expressions (sympy),
and within a few units in the last place of each other and of an exact n (mpmath)."""

from __future__ import annotations

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from wmrgen.model import Structure, library_functions
from wmrgen.model._normaliser import codegen_forms, normalise, normalise_one_exp, normalised
from wmrgen.verify._algebra import to_sympy

#: (E, slope) pairs: the paper's, a steep and a shallow one, the least slope (E a = 2,
#: where the centre is 0), and a steep pair whose centre is ill-conditioned (atanh near 1).
SETTINGS = [(1.0, 4.0), (0.5, 10.0), (2.0, 1.0), (1.0, 2.0), (3.0, 50.0)]
#: |rewrite - model| in units of ulp(E) (|n| < E): each rounds within about one ulp(E)
#: of its own exact value, and both share the rounded centre c; measured 2.0 at most.
FORMS_APART_ULPS = 4
#: The rewrite may be worse than the model against the exact n by at most this, in ulp(E)
#: (measured: 0.5 on every setting; their errors are alike, both led by c's rounding).
NO_WORSE_ULPS = 2
mpmath.mp.dps = 40


def _functions():
    e, E, a = ca.SX.sym("e"), ca.SX.sym("E"), ca.SX.sym("a")
    return (ca.Function("model", [e, E, a], [normalise(e, E, a)]),
            ca.Function("rewrite", [e, E, a], [normalise_one_exp(e, E, a)]))


def test_the_rewrite_is_the_model_as_an_expression():
    """For e > 0 (both are odd: the rewrite by copysign, the model by its symmetric
    memberships), with the centre's artanh any positive h: the difference simplifies to
    0. The copysign's |.| is of 1 - exp(-2 a e) > 0, so it is dropped."""
    model, rewrite = _functions()
    e, h = sp.Symbol("e", positive=True), sp.Symbol("h", positive=True)
    E, a = sp.Symbol("E", positive=True), sp.Symbol("a", positive=True)
    (m,), = to_sympy(model, [[e], [E], [a]])
    (r,), = to_sympy(rewrite, [[e], [E], [a]])
    centre = sp.atanh(sp.sqrt(1 - 2 / (E * a)))
    m, r = m.subs(centre, h), r.subs(centre, h).replace(sp.Abs, lambda z: z)
    assert not m.has(centre) and not r.has(centre)
    assert sp.simplify((m - r).rewrite(sp.exp)) == 0


def _exact(x: float, E: float, a: float) -> float:
    x, E, a = mpmath.mpf(x), mpmath.mpf(E), mpmath.mpf(a)
    c = 2 / a * mpmath.atanh(mpmath.sqrt(1 - 2 / (E * a)))
    sigma = lambda z: 1 / (1 + mpmath.exp(-z))
    return float(E * (sigma(a * (x - c)) - sigma(-a * (x + c))))


@pytest.mark.parametrize("E, a", SETTINGS)
def test_the_two_forms_agree_within_a_few_ulp(E, a):
    model, rewrite = _functions()
    small = np.geomspace(1e-12, 100, 300)
    e = np.concatenate([np.linspace(-5, 5, 1001), small, -small])
    got = {f.name(): f.map(len(e))(e, E, a).full().ravel() for f in (model, rewrite)}
    exact = np.array([_exact(x, E, a) for x in e])
    ulp = np.spacing(E)
    apart = np.max(np.abs(got["model"] - got["rewrite"])) / ulp
    errors = {name: np.max(np.abs(v - exact)) / ulp for name, v in got.items()}
    print(f"E = {E}, a = {a}: |model - rewrite| <= {apart:.2f} ulp(E); against the exact n: "
          f"model {errors['model']:.2f}, rewrite {errors['rewrite']:.2f} ulp(E)")
    assert apart <= FORMS_APART_ULPS
    assert errors["rewrite"] <= errors["model"] + NO_WORSE_ULPS


def test_the_rewrite_has_no_overflow_and_keeps_nan():
    _, rewrite = _functions()
    e = np.array([0.0, -0.0, 1e300, -1e300, np.inf, -np.inf, np.nan])
    n = rewrite.map(len(e))(e, 1.0, 4.0).full().ravel()
    np.testing.assert_array_equal(n[:6], [0.0, -0.0, 1.0, -1.0, 1.0, -1.0])
    assert np.signbit(n[1]) and np.isnan(n[6])  # a NaN state is never hidden


def test_codegen_builds_the_rewrite_and_verify_reads_the_model():
    e, p = ca.SX.sym("e"), ca.SX.sym("p", 2)
    values = {"normaliser.E": p[0], "normaliser.slope": p[1]}
    p_of = type("P", (), {"__getitem__": lambda self, key: values[key.key]})()
    count = lambda x: ca.Function("n", [e, p], [x]).n_instructions()
    tanh = lambda x: sum(ca.Function("n", [e, p], [x]).instruction_id(i) == ca.OP_TANH
                         for i in range(count(x)))
    assert tanh(normalised(e, p_of)) == 2  # the model's two logistics
    with codegen_forms():
        assert tanh(normalised(e, p_of)) == 0
    assert tanh(normalised(e, p_of)) == 2  # the form is the model's again outside
    step = next(f for f in library_functions(Structure()) if f.name() == "step_core")
    assert sum(step.instruction_id(i) == ca.OP_COPYSIGN for i in range(step.n_instructions())) == 4
