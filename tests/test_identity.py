"""wmrgen.verify._identity: V_dot of the graphs against the closed forms the laws claim.

The identity holds for the theorem's own setting (unicycle r = 0, no slip),
with the real fuzzy normaliser of reading R5 inside V_dot, and for eq (5)
against Kanayama's closed form; the paper's eq (19) as printed, and every
configuration beyond the theorem's, fail it with an exact remainder that is
checked here against a hand derivation.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from wmrgen.model import SQUARE, Candidate, Term
from wmrgen.model._lyapunov import lyapunov
from wmrgen.verify import (Configuration, Setting, check_identity, reduce_trig, residual,
                           sympy_symbols, vdot_function)

#: Numeric comparison of a remainder with its hand-derived form: both evaluate
#: ~20 double operations on O(10) values.
REMAINDER_RTOL = 1e-12
#: V_dot graph (AD of the posture error) against the closed form in numpy:
#: ~50 rounded operations on terms of size O(100) that cancel.
VDOT_RTOL = 1e-10
N_POINTS = 50

#: Sampling ranges of the inputs for the numeric checks, inside the model's
#: domain (t >= 0, v_r > 0, positive gains, E slope >= 2).
RANGES = {"e_D": (-3.0, 3.0), "e_L": (-3.0, 3.0), "e_theta": (-3.0, 3.0), "t": (0.0, 10.0),
          "v_r": (0.1, 3.0), "w_r": (-2.0, 2.0), "theta_d": (-3.0, 3.0), "d_hat_x": (-1.0, 1.0),
          "d_hat_y": (-1.0, 1.0), "kD": (0.5, 4.0), "kL": (0.5, 3.0), "ktheta": (0.5, 3.0),
          "T": (0.5, 2.0), "E": (0.8, 1.2), "slope": (3.5, 5.0)}


def hand_normaliser(e, E, a, lib=sp):
    """n(e) = E (P(e) - N(e)) of reading R5, written out from its definition:
    sigma(x) = (1 + tanh(x/2)) / 2, centre c = (2/a) artanh(sqrt(1 - 2/(E a)))."""
    atanh = np.arctanh if lib is np else sp.atanh

    def sigma(x):
        return (1 + lib.tanh(x / 2)) / 2
    c = 2 / a * atanh(lib.sqrt(1 - 2 / (E * a)))
    return E * (sigma(a * (e - c)) - sigma(-a * (e + c)))


@pytest.fixture(scope="module")
def nominal():
    """(V_dot - closed form, closed form, symbols by name) of BFLBC on the nominal unicycle."""
    difference, closed, symbols = residual(Configuration())
    return difference, closed, {s.name: s for s in symbols}


def sym_ramp(s):
    return 1 - sp.exp(-s["t"] / s["T"])


def bflbc_input(s, lib=sp):
    """(v, w) of eq (6) with the real normaliser."""
    n = hand_normaliser(s["e_D"], s["E"], s["slope"], lib)
    ramp_ = 1 - lib.exp(-s["t"] / s["T"])
    v = s["kD"] * ramp_ * n + s["v_r"] * lib.cos(s["e_theta"])
    w = s["w_r"] + s["kL"] * s["v_r"] * s["e_L"] + s["ktheta"] * lib.sin(s["e_theta"])
    return v, w


def eq14(c):
    return lyapunov(c.e, c.p["gains.kL"])


def eq19_as_printed(c):
    """eq (19) as the paper prints it: e_D^2 where the derivation gives e_D n(e_D)."""
    p = c.p
    ramp = 1 - ca.exp(-c.t / p["gains.T"])
    return [Term("e_D^2", -p["gains.kD"] * ramp, c.e[0] ** 2, SQUARE),
            Term("sin^2(e_theta)", -p["gains.ktheta"] / p["gains.kL"], ca.sin(c.e[2]) ** 2,
                 SQUARE)]


def unit_weight(c):
    """V of eq (14) with the weight fixed at 1 (the paper's kL): not BC's own candidate."""
    return lyapunov(c.e, 1.0)


def bc_without_cross_term(c):
    """Kanayama's closed form for weight 1, the cross term (1 - k2) v_r e_L sin e_theta dropped."""
    p, v_r, sin_e = c.p, c.ref.v_r, ca.sin(c.e[2])
    return [Term("e_D^2", -p["gains.k1"], c.e[0] ** 2, SQUARE),
            Term("v_r sin^2(e_theta)", -p["gains.k3"] * v_r, sin_e**2, SQUARE)]


def random_point(names, rng) -> dict[str, np.ndarray]:
    return {n: rng.uniform(*RANGES[n], N_POINTS) for n in names}


def test_nominal_bflbc_identity_is_proved(nominal):
    result = check_identity(Configuration())
    assert result.claimed and result.proved
    assert result.remainder == 0
    difference, _, s = nominal
    num, _, _ = reduce_trig(difference, [s["theta_d"], s["e_theta"]])
    assert sp.expand(num) == 0


def test_nominal_closed_form_carries_the_real_normaliser(nominal):
    """The identity is proved with n(e_D) the fuzzy normaliser of the graph (its E and
    slope appear), not a free symbol n standing for it."""
    _, closed, s = nominal
    assert {s["E"], s["slope"]} <= closed.free_symbols
    assert "n" not in {x.name for x in closed.free_symbols}
    n = hand_normaliser(s["e_D"], s["E"], s["slope"])
    expected = (-s["kD"] * sym_ramp(s) * s["e_D"] * n
                - s["ktheta"] / s["kL"] * sp.sin(s["e_theta"]) ** 2)
    assert sp.expand(closed - expected) == 0


def test_nominal_vdot_matches_the_closed_form_numerically(rng):
    """Cross-check of the proof: the V_dot graph against the closed form in numpy."""
    config = Configuration()
    vdot = vdot_function(config)
    short = [n.rpartition(".")[2] for n in vdot.name_in()]  # gains.kD -> kD, normaliser.E -> E
    p = random_point(short, rng)
    graph = np.array(vdot(*[p[n] for n in short])[0]).ravel()  # CasADi maps over the columns
    assert np.all(np.isfinite(graph))
    n = hand_normaliser(p["e_D"], p["E"], p["slope"], np)
    terms = np.array([-p["kD"] * (1 - np.exp(-p["t"] / p["T"])) * p["e_D"] * n,
                      -p["ktheta"] / p["kL"] * np.sin(p["e_theta"]) ** 2])
    scale = np.maximum(np.abs(terms).sum(axis=0), 1.0)
    assert np.all(np.abs(graph - terms.sum(axis=0)) <= VDOT_RTOL * scale)


def test_bc_identity_against_kanayama():
    """eq (5) with Kanayama's V (weight 1/k2): V' = -k1 e_D^2 - (k3/k2) v_r sin^2 e_theta.

    Changed on purpose: BC used to be checked against eq (14) with kL, which left
    an indefinite cross term; now against its own candidate, and it is proved."""
    config = Configuration(law="bc")
    result = check_identity(config)
    assert result.proved and result.remainder == 0
    s = {x.name: x for x in sympy_symbols(Setting(config))}
    sin_e = sp.sin(s["e_theta"])
    mine = -s["k1"] * s["e_D"] ** 2 - s["k3"] / s["k2"] * s["v_r"] * sin_e**2
    assert sp.expand(result.closed_form - mine) == 0


def test_bc_cross_term_is_not_zero():
    """Another weight than 1/k2 (here 1, the paper's kL) leaves the cross term:
    dropping it is not an identity for symbolic gains, and the remainder is exactly
    (1 - k2) v_r e_L sin e_theta."""
    candidate = Candidate("weight 1", unit_weight, bc_without_cross_term)
    result = check_identity(Configuration(law="bc"), candidate)
    assert result.claimed and not result.proved
    s = {x.name: x for x in result.remainder.free_symbols}
    expected = (1 - s["k2"]) * s["v_r"] * s["e_L"] * sp.sin(s["e_theta"])
    assert sp.expand(result.remainder - expected) == 0


def test_paper_eq19_as_printed_is_not_an_identity(nominal):
    """eq (19) writes e_D^2 where the derivation gives e_D n(e_D): the check must fail,
    and the remainder is -kD (1 - exp(-t/T)) e_D (n(e_D) - e_D)."""
    candidate = Candidate("eq (19) as printed", eq14, eq19_as_printed)
    result = check_identity(Configuration(), candidate)
    assert result.claimed and not result.proved
    _, _, s = nominal
    n = hand_normaliser(s["e_D"], s["E"], s["slope"])
    expected = -s["kD"] * sym_ramp(s) * s["e_D"] * (n - s["e_D"])
    assert sp.expand(result.remainder - expected) == 0
    # the same from the raw residual of that candidate
    difference, closed, symbols = residual(Configuration(), candidate)
    by_name = {x.name: x for x in symbols}
    assert sp.expand(closed - (-s["kD"] * sym_ramp(s) * s["e_D"] ** 2
                               - s["ktheta"] / s["kL"] * sp.sin(s["e_theta"]) ** 2)) == 0
    num, _, _ = reduce_trig(difference - expected, [by_name["theta_d"], by_name["e_theta"]])
    assert sp.expand(num) == 0


def test_r1_remainder_is_exact():
    """r = 1: V_dot - closed form = -e_L (kL v_r e_L + ktheta sin e_theta + w_r)."""
    result = check_identity(Configuration(r=1.0))
    assert result.claimed and not result.proved
    s = {x.name: x for x in result.remainder.free_symbols}
    expected = -s["e_L"] * (s["kL"] * s["v_r"] * s["e_L"] + s["ktheta"] * sp.sin(s["e_theta"])
                            + s["w_r"])
    assert sp.expand(result.remainder - expected) == 0


@pytest.mark.parametrize("r", [1.0, 0.5, -2.0])
def test_offset_r_leaves_the_exact_remainder(r, nominal):
    """r != 0: V_dot - closed form = -r e_L w, w = w_r + kL v_r e_L + ktheta sin e_theta."""
    result = check_identity(Configuration(r=r))
    assert not result.proved
    _, _, s = nominal
    _, w = bflbc_input(s)
    expected = -sp.nsimplify(r) * s["e_L"] * w
    assert sp.expand(result.remainder - expected) == 0


def test_disturbance_leaves_the_slip_remainder(rng):
    """Slip eq (2)-(4): remainder = -e_D tanh(v) + e_L tanh(w) / 5, (v, w) of eq (6)."""
    result = check_identity(Configuration(disturbance=True))
    assert not result.proved
    names = sorted(result.remainder.free_symbols, key=str)
    remainder = sp.lambdify(names, result.remainder, "numpy")
    values = random_point([str(n) for n in names], rng)
    v, w = bflbc_input(values, np)
    expected = -values["e_D"] * np.tanh(v) + values["e_L"] * np.tanh(w) / 5
    got = remainder(*[values[str(n)] for n in names])
    np.testing.assert_allclose(got, expected, rtol=REMAINDER_RTOL, atol=REMAINDER_RTOL)


@pytest.mark.parametrize("disturbance", [False, True], ids=["nominal", "disturbed"])
def test_composite_law_leaves_a_remainder(disturbance):
    result = check_identity(Configuration(law="bflbc", ndob=True, r=1.0, disturbance=disturbance))
    assert not result.proved
    assert result.remainder != 0
    names = {x.name for x in result.remainder.free_symbols}
    assert {"d_hat_x", "C_0"} <= names  # the compensation's estimate and gain (observer.C[0])


def test_no_claim_is_reported_as_unclaimed():
    result = check_identity(Configuration(), Candidate("no claim", eq14))
    assert (result.claimed, result.proved, result.remainder, result.closed_form) == \
        (False, False, None, None)
    assert residual(Configuration(), Candidate("no claim", eq14)) is None


def test_composite_law_needs_an_offset():
    with pytest.raises(ValueError, match=r"composite law needs r != 0"):
        check_identity(Configuration(ndob=True, r=0.0))


def test_unknown_law_is_refused():
    # the registry names the known laws and the plug-in entry-point group
    with pytest.raises(KeyError, match=r"no law named 'pid' \(known: bflbc, bc.*wmrgen\.laws"):
        check_identity(Configuration(law="pid"))


def test_sympy_symbols_carry_the_declared_signs():
    by_name = {s.name: s for s in sympy_symbols(Setting(Configuration()))}
    assert by_name["v_r"].is_positive and by_name["t"].is_nonnegative
    assert by_name["kL"].is_positive and by_name["T"].is_positive  # rule > 0
    assert by_name["kD"].is_nonnegative and by_name["kD"].is_positive is None  # rule >= 0
    assert by_name["e_D"].is_real and by_name["e_D"].is_positive is None
