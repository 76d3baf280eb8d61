"""Control laws: conventional backstepping eq (5), BFLBC eq (6) and the
disturbance compensation mu d_hat = -g^-1 C d_hat of eq (13)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.laws import compensation

EXACT = 1e-12  # closed form evaluated in double precision
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations

PAPER = dict(k1=4.0, k2=2.5, k3=1.0, kD=3.0, kL=1.0, ktheta=1.5, T=1.0, cx=1.3, cy=1.3)
BC_GAINS = (PAPER["k1"], PAPER["k2"], PAPER["k3"])
BFLBC_GAINS = (PAPER["kD"], PAPER["kL"], PAPER["ktheta"], PAPER["T"])


@pytest.mark.parametrize("e, v_r, w_r, expected", [
    ((0, 0, 0), 2.0, 1.0, (2.0, 1.0)),  # on the reference: feed-forward only
    ((1, 2, math.pi / 2), 2.0, 1.0, (4.0, 13.0)),  # 4*1 + 2*0 ; 1 + 2.5*2*2 + 1*2*1
    ((-0.5, 0, math.pi), 1.0, 0.0, (-3.0, 0.0)),  # 4*(-0.5) - 1 ; sin(pi) = 0
    ((15, 12.4, 0), 2.0, 1.0, (62.0, 63.0)),  # circle start, rounded errors of R8
    ((0, -1, -math.pi / 6), 1.0, 0.5, (math.sqrt(3) / 2, 0.5 - 2.5 - 0.5)),
])
def test_bc_eq5(library, e, v_r, w_r, expected):
    assert library.bc_law(e, v_r, w_r, *BC_GAINS) == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("e, e_D_norm", [((15, 12.4, 0), 1.0), ((-3, 1, 0.5), -0.9),
                                         ((0, 0, 0), 0)])
def test_bflbc_eq6_at_start_ramp_vanishes(library, e, e_D_norm):
    """t = 0: 1 - e^0 = 0, so v = v_r cos e_theta whatever e_D_norm is."""
    v_r, w_r = 2.0, 1.0
    expected = (v_r * math.cos(e[2]),
                w_r + PAPER["kL"] * v_r * e[1] + PAPER["ktheta"] * math.sin(e[2]))
    got = library.bflbc_law(0.0, e, e_D_norm, v_r, w_r, *BFLBC_GAINS)
    assert got == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("t, ramp", [(1.0, 1 - math.exp(-1)), (2.0, 1 - math.exp(-2)),
                                     (math.log(2), 0.5), (40.0, 1 - math.exp(-40))])
def test_bflbc_eq6_after_start(library, t, ramp):
    e, e_D_norm, v_r, w_r = (0.7, -0.4, math.pi / 2), 0.6, 2.0, 1.0
    expected = (3.0 * ramp * 0.6 + 0.0, 1.0 + 1.0 * 2.0 * (-0.4) + 1.5 * 1.0)
    got = library.bflbc_law(t, e, e_D_norm, v_r, w_r, *BFLBC_GAINS)
    assert got == pytest.approx(expected, abs=EXACT)


@pytest.mark.parametrize("T", [0.5, 1.0, 4.0])
def test_bflbc_ramp_time_constant(library, T):
    """At t = T the ramp is 1 - 1/e for any T."""
    kD, kL, ktheta = 2.0, 1.0, 1.5
    v = library.bflbc_law(T, (0, 0, 0), 1.0, 0.0, 0.0, kD, kL, ktheta, T)[0]
    assert v == pytest.approx(kD * (1 - math.exp(-1)), abs=EXACT)


def test_bflbc_w_does_not_scale_heading_term_by_v_r(library):
    """Eq (6) has k_theta sin e_theta, unlike eq (5)'s k3 v_r sin e_theta."""
    w = library.bflbc_law(5.0, (0, 0, math.pi / 2), 0.0, 10.0, 0.0, *BFLBC_GAINS)[1]
    assert w == pytest.approx(PAPER["ktheta"], abs=EXACT)


def numpy_g(theta, r):
    return np.array([[math.cos(theta), -r * math.sin(theta)],
                     [math.sin(theta), r * math.cos(theta)]])


@pytest.mark.parametrize("r", [1.0, 0.5, 2.0, 1e-3])
def test_compensation_inverts_g(library, rng, r):
    """mu d_hat = -g^-1 C d_hat  <=>  g(theta) mu d_hat = -C d_hat."""
    theta, d_hat = rng.uniform(-math.pi, math.pi), rng.normal(size=2)
    cx, cy = rng.uniform(0.5, 2, 2)
    mu_d_hat = library.compensation(theta, d_hat, r, cx, cy)
    np.testing.assert_allclose(numpy_g(theta, r) @ mu_d_hat, -np.array([cx, cy]) * d_hat,
                               atol=EXACT)


def test_compensation_at_theta_zero(library):
    """g(0) = diag(1, r): mu d_hat = (-cx dx, -cy dy / r)."""
    got = library.compensation(0.0, [0.2, -0.1], 2.0, 1.3, 1.3)
    assert got == pytest.approx((-0.26, 0.065), abs=EXACT)


def test_compensation_needs_r_nonzero(library):
    """reading R3: det g = r; at r = 0 the term is not finite, hence the scenario check."""
    assert not np.all(np.isfinite(library.compensation(0.3, [0.2, -0.1], 0.0, 1.3, 1.3)))


def test_disabled_compensation_is_finite_zero_for_a_unicycle():
    """enabled = 0 divides by 1, so r = 0 without compensation never forms 0/0."""
    theta, r, enabled = ca.SX.sym("theta"), ca.SX.sym("r"), ca.SX.sym("enabled")
    mu_d_hat = compensation(theta, [0.2, -0.1], r, 1.3, 1.3, enabled)
    f = ca.Function("c", [theta, r, enabled], [mu_d_hat])
    assert np.asarray(f(0.3, 0.0, 0.0)).ravel() == pytest.approx((0.0, 0.0), abs=0)


@pytest.mark.parametrize("name, args", [
    ("bc_law", ((0.3, -0.2, 1.1), 2.0, 1.0, *BC_GAINS)),
    ("bflbc_law", (0.4, (0.3, -0.2, 1.1), 0.25, 2.0, 1.0, *BFLBC_GAINS)),
    ("compensation", (0.7, (0.2, -0.3), 1.0, 1.3, 1.3)),
])
def test_compiled_matches_symbolic(library, name, args):
    symbolic = np.asarray(library.symbolic(name)(*args)).ravel()
    np.testing.assert_allclose(getattr(library, name)(*args), symbolic, rtol=CODEGEN, atol=CODEGEN)


@pytest.mark.parametrize("law", ["bc", "bflbc"])
def test_laws_take_precomputed_cos_and_sin(law, rng):
    import casadi as ca

    from wmrgen import laws

    e = rng.uniform(-3, 3, 3)
    trig = (math.cos(e[2]), math.sin(e[2]))
    if law == "bc":
        with_trig = laws.bc_law(ca.DM(e), 2.0, 1.0, 4.0, 2.5, 1.0, trig)
        without = laws.bc_law(ca.DM(e), 2.0, 1.0, 4.0, 2.5, 1.0)
    else:
        with_trig = laws.bflbc_law(1.3, ca.DM(e), 0.4, 2.0, 1.0, 3.0, 1.0, 1.5, 1.0, trig)
        without = laws.bflbc_law(1.3, ca.DM(e), 0.4, 2.0, 1.0, 3.0, 1.0, 1.5, 1.0)
    np.testing.assert_array_equal(np.asarray(with_trig), np.asarray(without))
