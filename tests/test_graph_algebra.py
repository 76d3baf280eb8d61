"""wmrgen.graph_algebra: the instruction walk in sympy and in interval arithmetic
agrees with CasADi's own evaluation of the same generated graphs."""

from __future__ import annotations

import math

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from wmrgen.error_dynamics import Configuration, vdot_function
from wmrgen.graph_algebra import exact_constant, to_interval, to_sympy
from wmrgen.library import library_functions

#: sympy (evaluated at 30 digits) vs CasADi in double: a few dozen rounded
#: operations per output, the AD graph of the reference the longest.
SYMPY_RTOL = 1e-12
#: libm's sin/cos/exp/tanh are faithful, not correctly rounded: CasADi's double
#: result may sit an ulp or two outside the exact enclosure (relative slack).
LIBM_SLACK = 8 * np.finfo(float).eps
#: Digits of the exact sympy evaluation.
DIGITS = 30
#: Random points per function; random sub-points per small box.
N_POINTS = 6
N_IN_BOX = 25
#: Half-width of a random small box, relative to max(1, |centre|).
BOX_HALF_WIDTH = 1e-2

FUNCTIONS = {f.name(): f for f in library_functions()}

#: Sampling range of every scalar input (all nonzeros of an input share it):
#: inside the model's domain (E slope >= 2, kL, T, L, dt > 0, moving reference).
RANGES = {
    "normaliser": {"e": (-5.0, 5.0), "E": (0.5, 2.0), "slope": (4.0, 8.0)},
    "plant": {"s": (-3.0, 3.0), "u": (-2.0, 2.0), "r": (0.0, 2.0), "scale": (0.0, 1.0)},
    "disturbance": {"theta": (-3.0, 3.0), "u": (-2.0, 2.0), "scale": (0.0, 1.0)},
    "reference": {"t": (0.0, 40.0), "path": (0.5, 3.0)},
    "lyapunov": {"e": (-3.0, 3.0), "kL": (0.5, 2.0)},
    "ndob_discrete": {"z": (-2.0, 2.0), "xi": (-5.0, 5.0), "theta": (-3.0, 3.0),
                      "u": (-2.0, 2.0), "r": (0.0, 2.0), "L": (1.0, 30.0), "dt": (1e-3, 0.1)},
}
#: The two terms of the branch-free sinc in ndob_discrete: w = 0 exactly (the
#: a == 0 indicator) and w != 0 (sin(a) / a).
SINC_BRANCHES = {"w-zero": (0.0, 0.0), "w-nonzero": (0.5, 2.0)}

VDOT_RANGES = {"e_D": (-5.0, 5.0), "e_L": (-5.0, 5.0), "e_theta": (-3.0, 3.0), "t": (0.0, 10.0),
               "v_r": (0.0, 3.0), "w_r": (-2.0, 2.0), "theta_d": (-3.0, 3.0),
               "d_hat_x": (-1.0, 1.0), "d_hat_y": (-1.0, 1.0), "k1": (1.0, 5.0), "k2": (1.0, 5.0),
               "k3": (0.5, 2.0), "kD": (1.0, 4.0), "kL": (0.5, 2.0), "ktheta": (0.5, 2.0),
               "T": (0.5, 2.0), "E": (0.8, 1.2), "slope": (3.5, 5.0), "cx": (1.0, 2.0),
               "cy": (1.0, 2.0)}
VDOT = vdot_function(Configuration(law="bflbc", ndob=True, r=1.0, disturbance=True))


def random_inputs(function: ca.Function, ranges: dict, rng) -> list[np.ndarray]:
    """One random value per nonzero of every input, drawn from ``ranges[input name]``."""
    return [rng.uniform(*ranges[name], size=function.nnz_in(i))
            for i, name in enumerate(function.name_in())]


def casadi_values(function: ca.Function, inputs: list[np.ndarray]) -> np.ndarray:
    """CasADi's evaluation, all output nonzeros concatenated (column-major)."""
    args = [ca.DM(ca.Sparsity.dense(*function.size_in(i)), list(x)) for i, x in enumerate(inputs)]
    outputs = function.call(args)
    return np.concatenate([np.array(ca.densify(o)).ravel(order="F") for o in outputs])


def sympy_symbols(function: ca.Function) -> list[list[sp.Symbol]]:
    return [[sp.Symbol(f"{name}_{j}", real=True) for j in range(function.nnz_in(i))]
            for i, name in enumerate(function.name_in())]


def sympy_values(expressions, symbols, inputs) -> np.ndarray:
    """The exact translation evaluated at ``inputs`` (each float taken exactly)."""
    values = {s: sp.Float(float(v), DIGITS)
              for row, xs in zip(symbols, inputs) for s, v in zip(row, xs)}
    return np.array([float(sp.N(e.xreplace(values), DIGITS))
                     for output in expressions for e in output])


def sympy_cases():
    cases = [pytest.param(name, RANGES[name], id=name)
             for name in ("normaliser", "plant", "disturbance", "reference", "lyapunov")]
    for branch, w_range in SINC_BRANCHES.items():
        ranges = dict(RANGES["ndob_discrete"], w_range=w_range)
        cases.append(pytest.param("ndob_discrete", ranges, id=f"ndob_discrete-sinc-{branch}"))
    return cases


@pytest.mark.parametrize(("name", "ranges"), sympy_cases())
def test_sympy_translation_matches_casadi(name, ranges, rng):
    function = FUNCTIONS[name]
    symbols = sympy_symbols(function)
    expressions = to_sympy(function, symbols)
    points = [random_inputs(function, ranges, rng) for _ in range(N_POINTS)]
    if "w_range" in ranges:  # steer w = u[1] into the branch under test
        u = function.index_in("u")
        for point in points:
            point[u][1] = rng.uniform(*ranges["w_range"]) / (0.5 * point[function.index_in("dt")][0])
    expected = np.array([casadi_values(function, p) for p in points])
    got = np.array([sympy_values(expressions, symbols, p) for p in points])
    np.testing.assert_allclose(got, expected, rtol=SYMPY_RTOL, atol=SYMPY_RTOL)


def test_if_else_becomes_piecewise():
    function = FUNCTIONS["ndob_discrete"]
    expressions = to_sympy(function, sympy_symbols(function))
    assert any(e.has(sp.Piecewise) for output in expressions for e in output)


@pytest.mark.parametrize(("value", "exact"), [
    (0.5, sp.Rational(1, 2)),
    (0.2, sp.Rational(1, 5)),  # not a binary fraction, but float(1/5) == 0.2
    (-3.0, sp.Integer(-3)),
    (1e-3, sp.Rational(1, 1000)),
])
def test_exact_constant_recognises_small_rationals(value, exact):
    assert exact_constant(value) == exact
    assert isinstance(exact_constant(value), sp.Rational)


def test_exact_constant_keeps_pi_a_float():
    constant = exact_constant(math.pi)
    assert isinstance(constant, sp.Float)
    assert float(constant) == math.pi


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_exact_constant_rejects_non_finite(value):
    with pytest.raises(ValueError, match="has no exact form"):
        exact_constant(value)


def interval_cases():
    cases = [pytest.param(FUNCTIONS[name], RANGES[name], id=name)
             for name in ("normaliser", "plant", "disturbance", "lyapunov")]
    cases.append(pytest.param(VDOT, VDOT_RANGES, id="vdot_composite_disturbed"))
    return cases


def assert_enclosed(values: np.ndarray, enclosure) -> None:
    lo = np.array([float(v.a) for output in enclosure for v in output])
    hi = np.array([float(v.b) for output in enclosure for v in output])
    slack = LIBM_SLACK * np.maximum(1.0, np.abs(values))
    assert np.all(lo - slack <= values) and np.all(values <= hi + slack), (lo, values, hi)


@pytest.mark.parametrize(("function", "ranges"), interval_cases())
def test_interval_encloses_casadi_at_points(function, ranges, rng):
    for _ in range(N_POINTS):
        point = random_inputs(function, ranges, rng)
        enclosure = to_interval(function, [[mpmath.iv.mpf(float(v)) for v in x] for x in point])
        assert_enclosed(casadi_values(function, point), enclosure)


@pytest.mark.parametrize(("function", "ranges"), interval_cases())
def test_interval_encloses_casadi_over_small_boxes(function, ranges, rng):
    for _ in range(N_POINTS):
        centre = random_inputs(function, ranges, rng)
        half = [BOX_HALF_WIDTH * np.maximum(1.0, np.abs(c)) for c in centre]
        lower = [c - h for c, h in zip(centre, half)]
        upper = [c + h for c, h in zip(centre, half)]
        boxes = [[mpmath.iv.mpf([float(a), float(b)]) for a, b in zip(lo, hi)]
                 for lo, hi in zip(lower, upper)]
        enclosure = to_interval(function, boxes)
        for _ in range(N_IN_BOX):
            inside = [rng.uniform(lo, hi) for lo, hi in zip(lower, upper)]
            assert_enclosed(casadi_values(function, inside), enclosure)


def test_interval_of_a_point_is_tight():
    """At a point the enclosure is a few ulps wide, so the certificate can decide signs."""
    point = [np.array([0.3]), np.array([1.0]), np.array([4.0])]
    (value,) = to_interval(FUNCTIONS["normaliser"], [[mpmath.iv.mpf(float(x[0]))] for x in point])[0]
    assert float(value.b) - float(value.a) < 1e3 * np.finfo(float).eps


def test_mx_function_is_refused():
    x = ca.MX.sym("x")
    function = ca.Function("mx_f", [x], [ca.sin(x)])
    with pytest.raises(TypeError, match=r"mx_f is not an SX function; call \.expand\(\) first"):
        to_sympy(function, [[sp.Symbol("x")]])
    (expression,) = to_sympy(function.expand(), [[sp.Symbol("x")]])[0]
    assert expression == sp.sin(sp.Symbol("x"))


def test_generated_mx_simulator_is_refused():
    function = FUNCTIONS["simulate_continuous_1"]
    with pytest.raises(TypeError, match="simulate_continuous_1 is not an SX function"):
        to_interval(function, [[mpmath.iv.mpf(0)] * function.nnz_in(i) for i in range(function.n_in())])


@pytest.mark.parametrize(("translate", "inputs"), [
    (to_sympy, [[sp.Symbol("x")]]),
    (to_interval, [[mpmath.iv.mpf([0.5, 1.5])]]),
], ids=["sympy", "interval"])
@pytest.mark.parametrize(("op", "opcode"), [(ca.floor, ca.OP_FLOOR), (ca.erf, ca.OP_ERF)],
                         ids=["floor", "erf"])
def test_unsupported_opcode_is_named(translate, inputs, op, opcode):
    x = ca.SX.sym("x")
    function = ca.Function("unsupported", [x], [op(x) + x])
    with pytest.raises(NotImplementedError, match=f"unsupported: opcode {opcode} has no translation"):
        translate(function, inputs)
