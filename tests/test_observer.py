"""NDOB eq (7)-(10) at the symbolic level: the continuous identity
d_hat' = L (d - d_hat) by AD, and the discrete observer's ingredients (reading R6).
Convergence on a simulated run is tested elsewhere; here the discrete observer is
iterated on the exact motion of a held input to show it unbiased and stable."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.model import Values
from wmrgen.model._observer import (GAIN, NDOB, discrete_gains, discrete_update, estimate, sinc,
                                   step_input_matrix, z_rate)
from wmrgen.model._plant import input_matrix

CANCEL = 1e-10  # terms like L^2 xi ~ 3e4 cancel in the identities: a few ulps of 3e4
QUAD = 1e-14  # relative to dt: 40-node Gauss-Legendre is exact to rounding for |w dt| <= 5
EPS = np.finfo(float).eps  # rounding of 1 - exp(-L dt), divided by dt in beta
CODEGEN = 1e-13  # compiled C vs CasADi VM on values ~1e3: same graph, same operations
N_POINTS = 8  # seeded random points per identity
NODES, WEIGHTS = np.polynomial.legendre.leggauss(40)


def numpy_g(theta, r):
    return np.array([[np.cos(theta), -r * np.sin(theta)], [np.sin(theta), r * np.cos(theta)]])


def quadrature_G(theta, w, r, dt):
    """Integral over [0, dt] of g(theta + w tau) d tau by Gauss-Legendre."""
    taus = 0.5 * dt * (NODES + 1)
    return 0.5 * dt * sum(wq * numpy_g(theta + w * tau, r) for wq, tau in zip(WEIGHTS, taus))


def random_points(rng, n=N_POINTS):
    """Columns: z, xi, theta, u, r, L, d (sizes 2, 2, 1, 2, 1, 1, 2)."""
    return dict(z=rng.uniform(-300, 300, (2, n)), xi=rng.uniform(-20, 20, (2, n)),
                theta=rng.uniform(-math.pi, math.pi, (1, n)), u=rng.uniform(-3, 3, (2, n)),
                r=rng.uniform(0, 2, (1, n)), L=rng.uniform(1, 40, (1, n)),
                d=rng.uniform(-2, 2, (2, n)))


def observer_along_plant():
    """Symbols and (d_hat, d_hat') along xi' = g u + d, theta' = w, z' = z_rate, by AD."""
    z, xi, theta, u = ca.SX.sym("z", 2), ca.SX.sym("xi", 2), ca.SX.sym("theta"), ca.SX.sym("u", 2)
    r, L, d = ca.SX.sym("r"), ca.SX.sym("L"), ca.SX.sym("d", 2)
    state = ca.vertcat(xi, theta, z)
    state_rate = ca.vertcat(ca.mtimes(input_matrix(theta, r), u) + d, u[1],
                            z_rate(z, xi, theta, u, r, L))
    d_hat = estimate(z, xi, L)
    return (z, xi, theta, u, r, L, d), d_hat, ca.jtimes(d_hat, state, state_rate)


def test_continuous_identity_by_ad(rng):
    """Along xi' = g u + d, theta' = w, z' = z_rate: d/dt estimate = L (d - d_hat)."""
    (z, xi, theta, u, r, L, d), d_hat, d_hat_rate = observer_along_plant()
    residual = d_hat_rate - L * (d - d_hat)
    f = ca.Function("residual", [z, xi, theta, u, r, L, d], [residual])
    p = random_points(rng)
    values = np.asarray(f.map(N_POINTS)(p["z"], p["xi"], p["theta"], p["u"], p["r"], p["L"],
                                        p["d"]))
    np.testing.assert_allclose(values, 0.0, atol=CANCEL)


def test_continuous_identity_is_symbolic_in_d():
    """The residual does not depend on d at all: d_hat' - L (d - d_hat) has zero d-Jacobian."""
    (_, _, _, _, _, L, d), _, d_hat_rate = observer_along_plant()
    jac = ca.Function("j", [L], [ca.densify(ca.jacobian(d_hat_rate, d))])
    np.testing.assert_allclose(np.asarray(jac(28.0)), 28.0 * np.eye(2), atol=0)


def test_ndob_rate_function_is_eq8_eq9(library, rng):
    z, xi, theta, u = rng.normal(size=2), rng.normal(size=2), 0.4, rng.normal(size=2)
    r, L = 1.0, 28.0
    z_dot, d_hat = library.ndob_rate(z, xi, theta, u, r, L)
    np.testing.assert_allclose(d_hat, z + L * xi, atol=CANCEL)
    np.testing.assert_allclose(z_dot, -L * z - L * (L * xi + numpy_g(theta, r) @ u), atol=CANCEL)
    symbolic = [np.asarray(o).ravel() for o in library.symbolic("ndob_rate")(z, xi, theta, u, r, L)]
    np.testing.assert_allclose(np.concatenate([z_dot, d_hat]), np.concatenate(symbolic),
                               rtol=CODEGEN, atol=CODEGEN)


#: w = 0 exactly takes the a == 0 term of the branch-free sinc; 5e-324 is the
#: smallest subnormal, where sin(a) / a must still be 1.
@pytest.mark.parametrize("w", [0.0, 5e-324, 1e-300, 1e-12, -1e-7, 1e-3, 0.2, -0.2, 1.0, -3.0,
                               30.0, -250.0, 500.0])
@pytest.mark.parametrize("r", [1.0, 0.0, 0.35])
def test_step_input_matrix_is_the_integral_of_g(w, r):
    theta_s, w_s, r_s, dt_s = ca.SX.sym("theta"), ca.SX.sym("w"), ca.SX.sym("r"), ca.SX.sym("dt")
    f = ca.Function("G", [theta_s, w_s, r_s, dt_s], [step_input_matrix(theta_s, w_s, r_s, dt_s)])
    theta, dt = 0.8, 0.01
    np.testing.assert_allclose(np.asarray(f(theta, w, r, dt)), quadrature_G(theta, w, r, dt),
                               rtol=0, atol=QUAD * dt)


@pytest.mark.parametrize("dt", [1e-4, 0.01, 0.1])
def test_step_input_matrix_for_other_steps(dt):
    f = ca.Function("G", [], [step_input_matrix(-2.0, 7.0, 1.0, dt)])
    np.testing.assert_allclose(np.asarray(f()["o0"]), quadrature_G(-2.0, 7.0, 1.0, dt),
                               rtol=0, atol=QUAD * dt)


def test_step_input_matrix_derivative_in_w_at_zero():
    """d G / d w at w = 0 is the integral of tau g'(theta) = dt^2 / 2 g'(theta): finite
    at w = 0 exactly, where the branch-free sinc takes its a == 0 term."""
    w = ca.SX.sym("w")
    theta, r, dt = 0.8, 1.0, 0.01
    jac = ca.Function("dG", [w], [ca.jacobian(ca.vec(step_input_matrix(theta, w, r, dt)), w)])
    g_prime = np.array([[-math.sin(theta), -r * math.cos(theta)],
                        [math.cos(theta), -r * math.sin(theta)]])
    expected = (dt**2 / 2 * g_prime).ravel(order="F")
    np.testing.assert_allclose(np.asarray(jac(0.0)).ravel(), expected, rtol=0, atol=QUAD * dt**2)


@pytest.mark.parametrize("dt", [1e-2, 1e-3, 1e-4, 1e-5, 1e-6])
@pytest.mark.parametrize("L", [1.0, 28.0])
def test_discrete_gains_tend_to_L(L, dt):
    """a = exp(-L dt) in (0, 1); 0 <= L - beta <= L^2 dt / 2 (alternating series), so beta -> L."""
    a, beta = (float(v) for v in discrete_gains(L, dt))
    assert 0 < a < 1
    assert a == pytest.approx(math.exp(-L * dt), rel=EPS)
    rounding = 4 * EPS / dt
    assert -rounding <= L - beta <= L**2 * dt / 2 + rounding


def test_discrete_gains_at_the_paper_step():
    """L dt = 0.28: beta = (1 - e^-0.28) / 0.01 = 24.42..., below L = 28 (stable: 0 < a < 1)."""
    a, beta = (float(v) for v in discrete_gains(28.0, 0.01))
    assert beta == pytest.approx((1 - math.exp(-0.28)) / 0.01, rel=EPS)
    assert a == pytest.approx(math.exp(-0.28), rel=EPS)


def test_discrete_update_is_exact_for_a_held_disturbance(rng):
    """With xi_{k+1} = xi_k + G u + dt d (d constant over the step):
    d_hat_{k+1} = a d_hat_k + (1 - a) d, the exact discretisation of d_hat' = L (d - d_hat)."""
    z, xi, theta, u = ca.SX.sym("z", 2), ca.SX.sym("xi", 2), ca.SX.sym("theta"), ca.SX.sym("u", 2)
    r, L, d, dt = ca.SX.sym("r"), ca.SX.sym("L"), ca.SX.sym("d", 2), ca.SX.sym("dt")
    a, beta = discrete_gains(L, dt)
    xi_next = xi + ca.mtimes(step_input_matrix(theta, u[1], r, dt), u) + dt * d
    d_hat_next = estimate(discrete_update(z, xi, theta, u, r, L, dt), xi_next, beta)
    residual = d_hat_next - (a * estimate(z, xi, beta) + (1 - a) * d)
    f = ca.Function("residual", [z, xi, theta, u, r, L, d, dt], [residual])
    p = random_points(rng)
    steps = rng.uniform(1e-3, 0.1, (1, N_POINTS))
    values = np.asarray(f.map(N_POINTS)(p["z"], p["xi"], p["theta"], p["u"], p["r"], p["L"],
                                        p["d"], steps))
    np.testing.assert_allclose(values, 0.0, atol=CANCEL)


@pytest.mark.parametrize("w", [0.0, 1e-9, 1.0])
def test_ndob_discrete_compiled_matches_symbolic(library, w):
    args = ([3.0, -2.0], [15.0, 13.0], 0.3, [2.0, w], 1.0, 28.0, 0.01)
    compiled = np.concatenate(library.ndob_discrete(*args))
    outputs = library.symbolic("ndob_discrete")(*args)
    symbolic = np.concatenate([np.asarray(o).ravel() for o in outputs])
    assert np.all(np.isfinite(compiled))
    np.testing.assert_allclose(compiled, symbolic, rtol=CODEGEN, atol=CODEGEN)


#: Iterating the discrete observer against a^k e_0: z ~ 1e2 and xi summed over 200
#: steps, a few ulps of 1e2 each (4e-14 seen).
ITERATED = 1e-12
STEPS = 200


def _exact_motion(xi, theta, u, r, d, dt):
    """(xi, theta) after one step with u held and d constant: xi' = g u + d, theta' = w."""
    return xi + quadrature_G(theta, u[1], r, dt) @ u + dt * d, theta + u[1] * dt


@pytest.mark.parametrize("L, dt", [(28.0, 0.01), (1.0, 0.01), (28.0, 0.1), (500.0, 0.1)])
def test_discrete_observer_is_unbiased_and_stable_for_a_constant_slip(library, rng, L, dt):
    """Constant d, varying held inputs: d_hat_k - d = a^k (d_hat_0 - d) with a = exp(-L dt)
    in (0, 1) for every L dt (even L dt = 50), so d_hat -> d without bias."""
    r, d = 1.0, rng.uniform(-1, 1, 2)
    a, beta = (float(v) for v in discrete_gains(L, dt))
    assert 0 <= a < 1
    xi, theta = rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi)
    z = -beta * xi  # d_hat_0 = 0 (reading R2)
    for k in range(STEPS):
        u = rng.uniform(-3, 3, 2)
        z_next, d_hat = library.ndob_discrete(z, xi, theta, u, r, L, dt)
        np.testing.assert_allclose(d_hat - d, a**k * (0.0 - d), rtol=0, atol=ITERATED)
        xi, theta = _exact_motion(xi, theta, u, r, d, dt)
        z = z_next
    np.testing.assert_allclose(z + beta * xi - d, a**STEPS * (0.0 - d), rtol=0, atol=ITERATED)


def test_ndob_component_gain_by_mode():
    """p(xi) = gain xi: L in continuous mode, beta = (1 - exp(-L dt)) / dt in zoh."""
    p = Values({GAIN.key: ca.SX(28.0)})
    observer = NDOB()
    assert float(ca.evalf(observer.gain(p, "continuous", 0.01))) == 28.0
    assert float(ca.evalf(observer.gain(p, "zoh", 0.01))) == pytest.approx(
        (1 - math.exp(-0.28)) / 0.01, rel=EPS)
    assert GAIN.default == 28.0 and observer.n_states == 2


@pytest.mark.parametrize("mode", ["continuous", "zoh"])
def test_ndob_component_starts_with_a_zero_estimate(mode):
    """z0 = -gain xi0, so d_hat(0) = 0 (reading R2), in either mode."""
    p = Values({GAIN.key: ca.SX(28.0)})
    observer, xi0 = NDOB(), ca.DM([15.0, 13.0])
    z0 = observer.initial_state(xi0, p, mode, 0.01)
    d_hat0 = np.asarray(ca.evalf(observer.estimate(z0, xi0, p, mode, 0.01))).ravel()
    np.testing.assert_allclose(d_hat0, 0.0, atol=CANCEL)


def test_ndob_component_is_the_model_functions():
    """rate is eq (9) and update the discrete step, with r and L read from the values."""
    z, pose, u, dt = ca.SX.sym("z", 2), ca.SX.sym("pose", 3), ca.SX.sym("u", 2), ca.SX.sym("dt")
    r, L = ca.SX.sym("r"), ca.SX.sym("L")
    p, observer = Values({"robot.r": r, GAIN.key: L}), NDOB()
    differences = ca.Function("d", [z, pose, u, r, L, dt], [
        observer.rate(z, pose, u, p) - z_rate(z, pose[0:2], pose[2], u, r, L),
        observer.update(z, pose, u, p, dt) - discrete_update(z, pose[0:2], pose[2], u, r, L, dt)])
    for difference in differences([3.0, -2.0], [15.0, 13.0, 0.3], [2.0, 0.7], 1.0, 28.0, 0.01):
        np.testing.assert_array_equal(np.asarray(difference).ravel(), 0.0)


@pytest.mark.parametrize("a, expected", [(0.0, 1.0), (5e-324, 1.0), (1e-8, 1.0),
                                         (math.pi / 2, 2 / math.pi), (-math.pi, 0.0)])
def test_sinc(a, expected):
    assert float(ca.evalf(sinc(ca.SX(a)))) == pytest.approx(expected, abs=EPS)


# -- the bounded estimate (observer.bounded) -------------------------------------------------

def test_the_projection_keeps_the_estimate_inside_and_bounds_it_outside():
    from wmrgen.model._observer import projected
    inside = ca.DM([0.3, -0.4])
    assert np.array_equal(np.array(projected(inside, 1.0)), np.array(inside))  # bit for bit
    outside = np.array(projected(ca.DM([3.0, 4.0]), 1.0)).ravel()
    np.testing.assert_allclose(outside, [0.6, 0.8], rtol=1e-15)
    d = ca.SX.sym("d", 2)
    jac = ca.Function("j", [d], [ca.jacobian(projected(d, 1.0), d)])
    assert np.all(np.isfinite(np.array(jac(ca.DM([0.0, 0.0])))))  # no NaN at 0


def test_a_bound_never_reached_changes_no_bit_of_the_run():
    import wmrgen
    base = wmrgen.Scenario(values={"time.t_end": 10.0})
    plain = wmrgen.simulate(base)
    wide = wmrgen.simulate(base.with_values({"observer.bounded": True, "observer.d_max": 1e6}))
    assert np.array_equal(plain.signals, wide.signals)
    tight = wmrgen.simulate(base.with_values({"observer.bounded": True, "observer.d_max": 0.1}))
    assert not np.array_equal(plain.v, tight.v)
    # the observer's own estimate is not bounded, only what the controller uses of it
    assert np.max(np.hypot(tight.d_hat_x, tight.d_hat_y)) > 0.1


def test_a_compensation_that_can_wind_up_is_warned_about_before_the_run():
    import wmrgen
    from wmrgen.sim._simulate import foreseen_instabilities
    lagging = wmrgen.Scenario(values={"time.control": "zoh", "plant.kind": "actuated"})
    (line,) = foreseen_instabilities(lagging)
    assert "observer.C = 1.3 > 1 on the actuated plant" in line and "23%" in line
    assert foreseen_instabilities(lagging.with_values({"observer.bounded": True})) == []
    assert foreseen_instabilities(lagging.with_values({"observer.C": [1.0, 1.0]})) == []
    assert foreseen_instabilities(wmrgen.Scenario()) == []  # the kinematic plant achieves u


# -- the observer's input (observer.input) ---------------------------------------------------

#: With the achieved input and no slip the estimate is what the observer cannot explain:
#: on the actuated plant eq (1) is driven by exactly the mean it reads (rounding only);
#: on the dynamic plant w varies within a sample while G_k holds it (measured 7e-4 m/s).
NO_SLIP_ESTIMATE = {"actuated": 1e-6, "dynamic": 2e-3}
#: What docs/PLANTS.md says the commanded input books there ("up to 20 m/s"), and how
#: near the largest |d_hat| of each plant must be to it (measured 20.4 and 19.7 m/s).
COMMANDED_ESTIMATE, COMMANDED_ESTIMATE_ATOL = 20.0, 1.0


@pytest.mark.parametrize("control", ["zoh", "continuous"])
def test_the_achieved_input_on_the_kinematic_plant_is_the_commanded_one_exactly(control):
    import wmrgen
    base = wmrgen.Scenario(values={"time.control": control, "time.t_end": 10.0})
    commanded = wmrgen.simulate(base)
    achieved = wmrgen.simulate(base.with_values({"observer.input": "achieved"}))
    assert np.array_equal(commanded.signals, achieved.signals)


@pytest.mark.parametrize("plant", sorted(NO_SLIP_ESTIMATE))
def test_the_achieved_input_books_no_unachieved_command_as_slip(plant):
    import wmrgen
    base = wmrgen.Scenario(values={"time.control": "zoh", "plant.kind": plant,
                                   "disturbance.model": "none", "controller.ndob": False})
    largest = {}
    for source in ("commanded", "achieved"):
        run = wmrgen.simulate(base.with_values({"observer.input": source}))
        largest[source] = float(np.max(np.hypot(run.d_hat_x, run.d_hat_y)))
    print(f"{plant}, no slip: max |d_hat| {largest}")
    assert largest["achieved"] <= NO_SLIP_ESTIMATE[plant] < 1.0 < largest["commanded"]
    assert abs(largest["commanded"] - COMMANDED_ESTIMATE) <= COMMANDED_ESTIMATE_ATOL


@pytest.mark.parametrize("plant", ["actuated", "dynamic"])
def test_with_the_achieved_input_the_papers_law_tracks_on_a_plant_that_lags(plant):
    import wmrgen
    run = wmrgen.simulate(wmrgen.Scenario(values={"time.control": "zoh", "plant.kind": plant,
                                                  "observer.input": "achieved"}))
    assert run.status == "ok"
