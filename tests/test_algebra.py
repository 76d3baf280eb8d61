"""wmrgen.verify._algebra and the instruction walker of wmrgen.codegen._walk: the walk
in sympy, in interval arithmetic and in plain floats agrees with CasADi's own
evaluation of the same generated graphs."""

from __future__ import annotations

import math

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from wmrgen.codegen import OP_NAMES, Instruction, evaluate, instructions
from wmrgen.model import Structure, library_functions
from wmrgen.scenario import Scenario
from wmrgen.verify import Configuration, exact_constant, to_interval, to_sympy, vdot_function
from wmrgen.codegen._simulate_loop import LOOP_FUNCTIONS
from wmrgen.model._closed_loop import simulator_functions

#: sympy (evaluated at 30 digits) vs CasADi in double: a few dozen to a few
#: hundred rounded operations per output, the control graph (reference by AD,
#: errors, normaliser, law, compensation) the longest.
SYMPY_RTOL = 1e-12
#: libm's sin/cos/exp/tanh are faithful, not correctly rounded: CasADi's double
#: result may sit an ulp or two outside the exact enclosure (relative slack).
LIBM_SLACK = 8 * np.finfo(float).eps
#: The float walk calls Python's math (the same libm) in CasADi's order: only
#: CasADi's own fused or reordered operations may differ, by a few ulps.
FLOAT_WALK_RTOL = 16 * np.finfo(float).eps
#: Digits of the exact sympy evaluation.
DIGITS = 30
#: Random points per function; random sub-points per small box.
N_POINTS = 6
N_IN_BOX = 25
#: Half-width of a random small box, relative to max(1, |centre|).
BOX_HALF_WIDTH = 1e-2
#: Spread of the runtime vector p around the paper's values: keeps p inside the
#: model's domain (E slope >= 2, r != 0, dt > 0).
P_SPREAD = 0.1

FUNCTIONS = {f.name(): f for f in library_functions(Structure())}
PAPER_P = Scenario().parameter_vector()


def paper_p(rng) -> np.ndarray:
    return PAPER_P * rng.uniform(1 - P_SPREAD, 1 + P_SPREAD, PAPER_P.size)


#: Sampling range of every scalar input (all nonzeros of an input share it), or a
#: callable rng -> values: inside the model's domain (E slope >= 2, weight, L, dt > 0).
RANGES = {
    "normaliser": {"e": (-5.0, 5.0), "E": (0.5, 2.0), "slope": (4.0, 8.0)},
    "plant": {"s": (-3.0, 3.0), "u": (-2.0, 2.0), "r": (0.0, 2.0), "scale": (0.0, 1.0)},
    "disturbance": {"theta": (-3.0, 3.0), "u": (-2.0, 2.0), "scale": (0.0, 1.0)},
    "reference": {"t": (0.0, 40.0), "p": paper_p},
    "control": {"t": (0.0, 40.0), "pose": (-3.0, 3.0), "d_hat": (-1.0, 1.0), "p": paper_p},
    "lyapunov": {"e": (-3.0, 3.0), "weight": (0.5, 2.0)},
    "compensation": {"theta": (-3.0, 3.0), "d_hat": (-1.0, 1.0), "r": (0.5, 2.0),
                     "C": (0.5, 2.0)},
    "ndob_discrete": {"z": (-2.0, 2.0), "xi": (-5.0, 5.0), "theta": (-3.0, 3.0),
                      "u": (-2.0, 2.0), "r": (0.0, 2.0), "L": (1.0, 30.0), "dt": (1e-3, 0.1)},
}
#: The two terms of the branch-free sinc in ndob_discrete: w = 0 exactly (the
#: a == 0 indicator) and w != 0 (sin(a) / a).
SINC_BRANCHES = {"w-zero": (0.0, 0.0), "w-nonzero": (0.5, 2.0)}

VDOT_RANGES = {"e_D": (-5.0, 5.0), "e_L": (-5.0, 5.0), "e_theta": (-3.0, 3.0), "t": (0.0, 10.0),
               "v_r": (0.0, 3.0), "w_r": (-2.0, 2.0), "theta_d": (-3.0, 3.0),
               "d_hat_x": (-1.0, 1.0), "d_hat_y": (-1.0, 1.0), "gains.kD": (1.0, 4.0),
               "gains.kL": (0.5, 2.0), "gains.ktheta": (0.5, 2.0), "gains.T": (0.5, 2.0),
               "normaliser.E": (0.8, 1.2), "normaliser.slope": (3.5, 5.0),
               "observer.C[0]": (1.0, 2.0), "observer.C[1]": (1.0, 2.0)}
VDOT = vdot_function(Configuration(law="bflbc", ndob=True, r=1.0, disturbance=True))


def random_inputs(function: ca.Function, ranges: dict, rng) -> list[np.ndarray]:
    """One random value per nonzero of every input, drawn from ``ranges[input name]``."""
    def draw(name, size):
        source = ranges[name]
        return source(rng) if callable(source) else rng.uniform(*source, size=size)
    return [draw(name, function.nnz_in(i)) for i, name in enumerate(function.name_in())]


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
             for name in ("normaliser", "plant", "disturbance", "reference", "lyapunov",
                          "compensation", "control")]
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
             for name in ("normaliser", "plant", "disturbance", "lyapunov", "compensation")]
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
    # the VM's horizon simulators, named by chunk length (simulate_1), are MX functions
    function = simulator_functions(tuple(FUNCTIONS[n] for n in LOOP_FUNCTIONS))[-1]
    assert function.name() == "simulate_1"
    with pytest.raises(TypeError, match="simulate_1 is not an SX function"):
        to_interval(function, [[mpmath.iv.mpf(0)] * function.nnz_in(i) for i in range(function.n_in())])


@pytest.mark.parametrize(("translate", "inputs"), [
    (to_sympy, [[sp.Symbol("x")]]),
    (to_interval, [[mpmath.iv.mpf([0.5, 1.5])]]),
], ids=["sympy", "interval"])
@pytest.mark.parametrize(("op", "opcode"), [(ca.floor, "OP_FLOOR"), (ca.erf, "OP_ERF")],
                         ids=["floor", "erf"])
def test_unsupported_opcode_is_named(translate, inputs, op, opcode):
    # the message names the opcode by its CasADi name (it used to print the number)
    x = ca.SX.sym("x")
    function = ca.Function("unsupported", [x], [op(x) + x])
    with pytest.raises(NotImplementedError, match=f"unsupported: opcode {opcode} has no translation"):
        translate(function, inputs)


# -- the walker itself (wmrgen.codegen._walk) ---------------------------------

#: A third algebra on the same walk: plain Python floats.
FLOAT_OPS = {
    ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b, ca.OP_DIV: lambda a, b: a / b,
    ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a * a, ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a, ca.OP_ASSIGN: lambda a: a,
    ca.OP_POW: lambda a, b: a**b, ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_SQRT: math.sqrt, ca.OP_EXP: math.exp, ca.OP_LOG: math.log,
    ca.OP_SIN: math.sin, ca.OP_COS: math.cos, ca.OP_TAN: math.tan,
    ca.OP_ATAN: math.atan, ca.OP_ATAN2: math.atan2, ca.OP_TANH: math.tanh,
    ca.OP_ATANH: math.atanh, ca.OP_FABS: abs, ca.OP_COPYSIGN: math.copysign,
    ca.OP_EQ: lambda a, b: float(a == b), ca.OP_NE: lambda a, b: float(a != b),
    ca.OP_LT: lambda a, b: float(a < b), ca.OP_LE: lambda a, b: float(a <= b),
    ca.OP_IF_ELSE_ZERO: lambda c, x: x if c else 0.0,
}


@pytest.mark.parametrize("name", ["normaliser", "plant", "disturbance", "lyapunov",
                                  "compensation", "reference", "control", "ndob_discrete"])
def test_float_walk_matches_casadi(name, rng):
    """The walk with float operations reproduces CasADi's own evaluation."""
    function = FUNCTIONS[name]
    ranges = RANGES[name]
    for _ in range(N_POINTS):
        point = random_inputs(function, ranges, rng)
        got = evaluate(function, [list(map(float, x)) for x in point], FLOAT_OPS, float)
        got = np.array([v for output in got for v in output], dtype=float)
        expected = casadi_values(function, point)
        np.testing.assert_allclose(got, expected, rtol=FLOAT_WALK_RTOL,
                                   atol=FLOAT_WALK_RTOL * np.max(np.abs(expected)))


def test_instructions_follow_casadi():
    """One Instruction per CasADi instruction; inputs and outputs address nonzeros,
    constants carry their value."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y", 2)
    function = ca.Function("small", [x, y], [ca.sin(x) * y[1] + 2.5, x], ["x", "y"], ["a", "b"])
    walk = list(instructions(function))
    assert len(walk) == function.n_instructions()
    assert all(isinstance(ins, Instruction) for ins in walk)
    inputs = sorted(ins.args for ins in walk if ins.op == ca.OP_INPUT)
    assert inputs == [(0, 0), (1, 1)]  # y[0] is never read
    outputs = sorted(ins.res for ins in walk if ins.op == ca.OP_OUTPUT)
    assert outputs == [(0, 0), (1, 0)]
    constants = [ins.constant for ins in walk if ins.op == ca.OP_CONST]
    assert constants == [2.5]
    assert all(ins.constant is None for ins in walk if ins.op != ca.OP_CONST)
    assert {ins.op_name for ins in walk} >= {"OP_INPUT", "OP_OUTPUT", "OP_CONST", "OP_SIN",
                                             "OP_MUL", "OP_ADD"}


def test_op_names_are_casadi_names():
    assert OP_NAMES[ca.OP_SIN] == "OP_SIN" and OP_NAMES[ca.OP_IF_ELSE_ZERO] == "OP_IF_ELSE_ZERO"
    assert Instruction(ca.OP_TANH, (0,), (1,)).op_name == "OP_TANH"
    assert Instruction(-12345, (), ()).op_name == "-12345"  # unknown opcode: its number


def test_walk_refuses_mx_before_evaluating():
    x = ca.MX.sym("x")
    with pytest.raises(TypeError, match="mx_g is not an SX function"):
        next(instructions(ca.Function("mx_g", [x], [x * 2])))
