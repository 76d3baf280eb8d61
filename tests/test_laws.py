"""Control laws: conventional backstepping eq (5), BFLBC eq (6), the disturbance
compensation mu d_hat = -g^-1 C d_hat of eq (13), and the laws' Lyapunov candidates.

The law components are called with a :class:`LawContext` built here (numbers as
CasADi constants); the compiled ``control`` and ``compensation`` functions of the
library are checked at hand-computed points and against that evaluation."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen.codegen import load_library
from wmrgen.model import LawContext, Reference, Structure, Values
from wmrgen.model.laws import BoundedFuzzyBackstepping, Composite, ConventionalBackstepping
from wmrgen.model.laws._composite import NEEDS_OFFSET, compensation
from wmrgen.model._normaliser import normalise

EXACT = 1e-12  # closed form evaluated in double precision
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations
#: The loop's cos e_theta, sin e_theta come from the rotated reference velocity
#: (posture_error_along), not from cos/sin of e_theta: a few ulps on u ~ 1e2.
CROSS = 1e-12

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
BC = ConventionalBackstepping()
BFLBC = BoundedFuzzyBackstepping()
PAPER = {"gains.k1": 4.0, "gains.k2": 2.5, "gains.k3": 1.0, "gains.kD": 3.0, "gains.kL": 1.0,
         "gains.ktheta": 1.5, "gains.T": 1.0, "normaliser.E": 1.0, "normaliser.slope": 4.0}
#: E slope = 2: the membership centre is 0 and n(e) = tanh(e) (test_normaliser), so
#: e_D = artanh(n) gives a chosen normalised error n by hand.
TANH_PAIR = {"normaliser.E": 1.0, "normaliser.slope": 2.0}


def _constant(value) -> ca.SX:
    return ca.SX(ca.DM(list(value))) if isinstance(value, (tuple, list)) else ca.SX(value)


def context(law, t, e, v_r, w_r, values=None, d_hat=(0.0, 0.0), compensate=False) -> LawContext:
    """A LawContext of numbers: errors e = (e_D, e_L, e_theta), reference speeds v_r, w_r,
    the law's parameters at the paper's values unless ``values`` changes them."""
    table = {p.key: p.default for p in law.parameters}
    table.update({k: v for k, v in PAPER.items() if k in table})
    table.update(values or {})
    ref = Reference(ca.SX.zeros(2), ca.SX.zeros(2), ca.SX.zeros(2), ca.SX(0.0), ca.SX(v_r),
                    ca.SX(w_r))
    return LawContext(ca.SX(t), ca.SX.zeros(3), ref, _constant(e), ca.SX(math.cos(e[2])),
                      ca.SX(math.sin(e[2])), _constant(d_hat), compensate,
                      Values({k: _constant(v) for k, v in table.items()}))


def numbers(expression) -> np.ndarray:
    return np.asarray(ca.evalf(expression), dtype=float).ravel()


def control(law, *args, **kwargs) -> np.ndarray:
    return numbers(law.control(context(law, *args, **kwargs)))


@pytest.mark.parametrize("e, v_r, w_r, expected", [
    ((0, 0, 0), 2.0, 1.0, (2.0, 1.0)),  # on the reference: feed-forward only
    ((1, 2, math.pi / 2), 2.0, 1.0, (4.0, 13.0)),  # 4*1 + 2*0 ; 1 + 2.5*2*2 + 1*2*1
    ((-0.5, 0, math.pi), 1.0, 0.0, (-3.0, 0.0)),  # 4*(-0.5) - 1 ; sin(pi) = 0
    ((15, 12.4, 0), 2.0, 1.0, (62.0, 63.0)),  # circle start, rounded errors of R8
    ((0, -1, -math.pi / 6), 1.0, 0.5, (math.sqrt(3) / 2, 0.5 - 2.5 - 0.5)),
])
def test_bc_eq5(e, v_r, w_r, expected):
    assert tuple(control(BC, 0.0, e, v_r, w_r)) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("e", [(15, 12.4, 0), (-3, 1, 0.5), (0, 0, 0)])
def test_bflbc_eq6_at_start_ramp_vanishes(e):
    """t = 0: 1 - e^0 = 0, so v = v_r cos e_theta whatever n(e_D) is.
    (The law now computes n(e_D) itself; it used to be an input.)"""
    v_r, w_r = 2.0, 1.0
    expected = (v_r * math.cos(e[2]),
                w_r + PAPER["gains.kL"] * v_r * e[1] + PAPER["gains.ktheta"] * math.sin(e[2]))
    assert tuple(control(BFLBC, 0.0, e, v_r, w_r)) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("t, ramp", [(1.0, 1 - math.exp(-1)), (2.0, 1 - math.exp(-2)),
                                     (math.log(2), 0.5), (40.0, 1 - math.exp(-40))])
def test_bflbc_eq6_after_start(t, ramp):
    """n(e_D) = 0.6 by the tanh pair: e_D = artanh(0.6)."""
    e, v_r, w_r = (math.atanh(0.6), -0.4, math.pi / 2), 2.0, 1.0
    expected = (3.0 * ramp * 0.6 + 0.0, 1.0 + 1.0 * 2.0 * (-0.4) + 1.5 * 1.0)
    assert tuple(control(BFLBC, t, e, v_r, w_r, TANH_PAIR)) == pytest.approx(expected, abs=EXACT)


def test_bflbc_records_the_normalised_error():
    e = (math.atanh(0.6), -0.4, 0.3)
    c = context(BFLBC, 1.0, e, 2.0, 1.0, TANH_PAIR)
    BFLBC.control(c)
    assert sorted(c.recorded) == [s.name for s in BFLBC.signals] == ["e_D_norm"]
    assert float(numbers(c.recorded["e_D_norm"])[0]) == pytest.approx(0.6, abs=EXACT)


@pytest.mark.parametrize("T", [0.5, 1.0, 4.0])
def test_bflbc_ramp_time_constant(T):
    """At t = T the ramp is 1 - 1/e for any T (e_D = 1e3 saturates n to E = 1)."""
    values = {"gains.kD": 2.0, "gains.kL": 1.0, "gains.ktheta": 1.5, "gains.T": T}
    v = control(BFLBC, T, (1e3, 0, 0), 0.0, 0.0, values)[0]
    assert v == pytest.approx(2.0 * (1 - math.exp(-1)), abs=EXACT)


def test_bflbc_w_does_not_scale_heading_term_by_v_r():
    """Eq (6) has k_theta sin e_theta, unlike eq (5)'s k3 v_r sin e_theta."""
    w = control(BFLBC, 5.0, (0, 0, math.pi / 2), 10.0, 0.0)[1]
    assert w == pytest.approx(PAPER["gains.ktheta"], abs=EXACT)


@pytest.mark.parametrize("law", [BC, BFLBC], ids=["bc", "bflbc"])
def test_laws_take_cos_and_sin_from_the_context(law, rng):
    """The laws read c.cos_e, c.sin_e (computed once by the loop), never cos/sin of e_theta;
    with the context's cos and sin of e_theta they give the closed form's numbers."""
    e, cos_e, sin_e = ca.SX.sym("e", 3), ca.SX.sym("cos_e"), ca.SX.sym("sin_e")
    c = context(law, 1.3, (0.0, 0.0, 0.0), 2.0, 1.0)
    c.e, c.cos_e, c.sin_e = e, cos_e, sin_e
    u = law.control(c)
    assert not ca.depends_on(u, e[2])
    assert ca.depends_on(u[0], cos_e) and ca.depends_on(u[1], sin_e)
    point = rng.uniform(-3, 3, 3)
    via_symbols = ca.Function("u", [e, cos_e, sin_e], [u])(point, math.cos(point[2]),
                                                          math.sin(point[2]))
    np.testing.assert_array_equal(np.asarray(via_symbols).ravel(),
                                  control(law, 1.3, tuple(point), 2.0, 1.0))


# -- compensation, eq (13) ---------------------------------------------------------------

def numpy_g(theta, r):
    return np.array([[math.cos(theta), -r * math.sin(theta)],
                     [math.sin(theta), r * math.cos(theta)]])


@pytest.mark.parametrize("r", [1.0, 0.5, 2.0, 1e-3])
def test_compensation_inverts_g(library, rng, r):
    """mu d_hat = -g^-1 C d_hat  <=>  g(theta) mu d_hat = -C d_hat."""
    theta, d_hat = rng.uniform(-math.pi, math.pi), rng.normal(size=2)
    gains = rng.uniform(0.5, 2, 2)
    mu_d_hat = library.compensation(theta, d_hat, r, gains)
    np.testing.assert_allclose(numpy_g(theta, r) @ mu_d_hat, -gains * d_hat, atol=EXACT)


def test_compensation_at_theta_zero(library):
    """g(0) = diag(1, r): mu d_hat = (-cx dx, -cy dy / r)."""
    got = library.compensation(0.0, [0.2, -0.1], 2.0, [1.3, 1.3])
    assert tuple(got) == pytest.approx((-0.26, 0.065), abs=EXACT)


def test_compensation_component_reads_r_and_C_from_the_values():
    p = Values({"robot.r": ca.SX(2.0), "observer.C": _constant((1.3, 0.5))})
    got = numbers(Composite().compensation(0.0, _constant((0.2, -0.1)), p))
    assert tuple(got) == pytest.approx((-0.26, 0.025), abs=EXACT)


def test_compensation_needs_r_nonzero(library):
    """reading R3: det g = r; at r = 0 the term is not finite, hence the scenario check."""
    assert not np.all(np.isfinite(library.compensation(0.3, [0.2, -0.1], 0.0, [1.3, 1.3])))
    assert not NEEDS_OFFSET.test(0.0) and NEEDS_OFFSET.test(0.5)
    assert NEEDS_OFFSET in Composite.constraints
    with pytest.raises(wmrgen.ScenarioError,
                       match=r"controller\.ndob: the composite law .* needs robot\.r != 0"):
        wmrgen.Scenario(values={"robot.r": 0.0})


def test_without_compensation_r_zero_is_finite_and_d_hat_unused():
    """No compensation, no mu in the graph (there used to be an `enabled` factor that
    divided by 1): control at r = 0 is finite and does not read d_hat at all."""
    scenario = wmrgen.load_scenario(SCENARIOS / "circle_bflbc_r0.toml")
    assert scenario.structure == Structure(compensate=False) and scenario["robot.r"] == 0.0
    lib = load_library(scenario)
    t, pose, d_hat = ca.SX.sym("t"), ca.SX.sym("pose", 3), ca.SX.sym("d_hat", 2)
    p = ca.SX.sym("p", len(scenario.assembly.entries))
    u = lib.symbolic("control")(t, pose, d_hat, p)[0]
    assert ca.jacobian(u, d_hat).nnz() == 0
    values = scenario.parameter_vector()
    u_num, _, _ = lib.control(0.3, [0.0, 0.6, 0.1], [0.2, -0.1], values)
    assert np.all(np.isfinite(u_num))


# -- the compiled control function of a structure ------------------------------------------

@pytest.fixture(scope="module")
def bc_library():
    return load_library(wmrgen.load_scenario(SCENARIOS / "circle_conventional.toml"))


def test_library_control_at_the_circle_start(library, bc_library):
    """t = 0, pose (0, 0.6, 0): e = (15, 12.4, 0), v_r = 2, w_r = 1 (reading R8).
    BC: (4*15 + 2, 1 + 2.5*2*12.4) = (62, 63). BFLBC: ramp 0, so (2, 1 + 1*2*12.4);
    n(15) = E = 1 (saturated); compensation at theta = 0, r = 1: (-1.3 dx, -1.3 dy)."""
    pose = [0.0, 0.6, 0.0]
    u, e = bc_library.control(0.0, pose, [0.0, 0.0],
                              wmrgen.load_scenario(SCENARIOS / "circle_conventional.toml")
                              .parameter_vector())
    assert tuple(u) == pytest.approx((62.0, 63.0), abs=EXACT)
    assert tuple(e) == pytest.approx((15.0, 12.4, 0.0), abs=EXACT)
    u, e, e_D_norm = library.control(0.0, pose, [0.2, -0.1], wmrgen.Scenario().parameter_vector())
    assert tuple(u) == pytest.approx((2.0 - 0.26, 25.8 + 0.13), abs=EXACT)
    assert tuple(e) == pytest.approx((15.0, 12.4, 0.0), abs=EXACT)
    assert e_D_norm == pytest.approx(1.0, abs=EXACT)


@pytest.mark.parametrize("name", ["circle_conventional", "circle_proposed"])
def test_library_control_is_the_law_plus_compensation(name, bc_library, library, rng):
    """The compiled loop's u against the law component called with the loop's errors
    and reference, plus eq (13) when the structure compensates."""
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml")
    lib = bc_library if scenario.structure.law == "bc" else library
    law = BC if scenario.structure.law == "bc" else BFLBC
    p = scenario.parameter_vector()
    values = {key: scenario[key] for key in PAPER if key in {q.key for q in law.parameters}}
    for _ in range(5):
        t, pose, d_hat = rng.uniform(0, 40), rng.uniform(-5, 20, 3), rng.normal(size=2)
        pose[2] = rng.uniform(-math.pi, math.pi)
        u, e, *_ = lib.control(t, pose, d_hat, p)
        _, _, _, v_r, w_r = lib.reference(t, p)
        expected = control(law, t, tuple(e), v_r, w_r, values)
        if scenario.structure.compensate:
            expected = expected + numbers(compensation(pose[2], d_hat, scenario["robot.r"],
                                                       scenario["observer.C"]))
        np.testing.assert_allclose(u, expected, rtol=CROSS, atol=CROSS)


@pytest.mark.parametrize("name", ["circle_conventional", "circle_proposed"])
def test_compiled_control_matches_symbolic(name, bc_library, library):
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml")
    lib = bc_library if scenario.structure.law == "bc" else library
    args = (0.4, [0.3, -0.2, 1.1], [0.25, -0.5], scenario.parameter_vector())
    symbolic = np.concatenate([np.asarray(o).ravel() for o in lib.symbolic("control")(*args)])
    compiled = np.concatenate([np.atleast_1d(o) for o in lib.control(*args)])
    np.testing.assert_allclose(compiled, symbolic, rtol=CODEGEN, atol=CODEGEN)


def test_compiled_compensation_matches_symbolic(library):
    args = (0.7, [0.2, -0.3], 1.0, [1.3, 1.3])
    symbolic = np.asarray(library.symbolic("compensation")(*args)).ravel()
    np.testing.assert_allclose(library.compensation(*args), symbolic, rtol=CODEGEN, atol=CODEGEN)


# -- Lyapunov candidates and their claimed derivatives -------------------------------------

@pytest.mark.parametrize("law, expected", [
    (BC, 0.5 * (1 + 4) + 1 / 2.5),  # Kanayama: weight 1/k2
    (BFLBC, 0.5 * (1 + 4) + 1 / 1.0),  # eq (14): weight 1/kL
], ids=["bc", "bflbc"])
def test_candidate_at_a_point(law, expected):
    c = context(law, 1.0, (1.0, 2.0, math.pi / 2), 2.0, 1.0)
    assert float(numbers(law.candidates[0].lyapunov(c))[0]) == pytest.approx(expected, abs=EXACT)


def test_bc_claim_at_a_point():
    """V' = -k1 e_D^2 - (k3/k2) v_r sin^2 e_theta = -4 - (1/2.5) 2 = -4.8."""
    c = context(BC, 1.0, (1.0, 2.0, math.pi / 2), 2.0, 1.0)
    terms = BC.candidates[0].claim(c)
    assert [t.name for t in terms] == ["e_D^2", "v_r sin^2(e_theta)"]
    total = sum(float(numbers(t.coefficient * t.factor)[0]) for t in terms)
    assert total == pytest.approx(-4.8, abs=EXACT)


def test_bflbc_claim_at_a_point():
    """V' = -kD ramp e_D n(e_D) - (ktheta/kL) sin^2 e_theta; t = ln 2 (ramp 1/2),
    n(e_D) = 0.6 by the tanh pair, e_theta = pi/2."""
    e_D = math.atanh(0.6)
    c = context(BFLBC, math.log(2), (e_D, 2.0, math.pi / 2), 2.0, 1.0, TANH_PAIR)
    terms = BFLBC.candidates[0].claim(c)
    total = sum(float(numbers(t.coefficient * t.factor)[0]) for t in terms)
    assert total == pytest.approx(-3.0 * 0.5 * e_D * 0.6 - 1.5, abs=EXACT)
    sector = terms[0].sign
    assert sector.variable == "e_D"
    assert float(numbers(sector.function(ca.SX(e_D)))[0]) == pytest.approx(
        float(normalise(e_D, 1.0, 2.0)), abs=EXACT)
