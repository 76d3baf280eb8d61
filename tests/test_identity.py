"""wmrgen.identity: V_dot of the generated graphs against the closed forms of Theorem 1.

The identity holds for the theorem's own setting (unicycle r = 0, no slip) and
is checked the same way for eq (5) with its own closed form; the paper's
eq (19) as printed, and every configuration beyond the theorem's, fail it with
an exact remainder that is checked here against a hand derivation.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from wmrgen.error_dynamics import Configuration
from wmrgen.identity import check_identity, reduce_trig, symbols, vdot_sympy

#: Numeric comparison of a remainder with its hand-derived form: both evaluate
#: ~20 double operations on O(10) values.
REMAINDER_RTOL = 1e-12
N_POINTS = 50


@pytest.fixture(scope="module")
def s():
    return symbols()


def ramp(s):
    return 1 - sp.exp(-s["t"] / s["T"])


def bflbc_input(s):
    """(v, w) of eq (6) with the free normalised error n."""
    v = s["kD"] * ramp(s) * s["n"] + s["v_r"] * sp.cos(s["e_theta"])
    w = s["w_r"] + s["kL"] * s["v_r"] * s["e_L"] + s["ktheta"] * sp.sin(s["e_theta"])
    return v, w


def reduced_difference(config: Configuration, closed, s):
    """V_dot(config) - closed, reduced modulo sin^2 + cos^2 = 1 (numerator, back-substitution)."""
    num, den, back = reduce_trig(vdot_sympy(config, s) - closed, [s["theta_d"], s["e_theta"]])
    return sp.expand(num), den, back


def test_nominal_bflbc_identity_is_proved():
    result = check_identity(Configuration())
    assert result.proved
    assert result.remainder == 0


def test_bc_identity_with_its_own_closed_form(s):
    """eq (5): V' = -k1 e_D^2 + (1 - k2/kL) v_r e_L sin e_theta - (k3/kL) v_r sin^2 e_theta."""
    sin_e = sp.sin(s["e_theta"])
    mine = (-s["k1"] * s["e_D"] ** 2 + (1 - s["k2"] / s["kL"]) * s["v_r"] * s["e_L"] * sin_e
            - s["k3"] / s["kL"] * s["v_r"] * sin_e**2)
    result = check_identity(Configuration(law="bc"))
    assert result.proved and result.remainder == 0
    assert sp.expand(result.closed_form - mine) == 0
    num, _, _ = reduced_difference(Configuration(law="bc"), mine, s)
    assert num == 0


def test_bc_cross_term_is_not_zero(s):
    """Dropping the cross term (the paper's k2 = kL case) is not an identity for symbolic gains."""
    sin_e = sp.sin(s["e_theta"])
    without_cross = -s["k1"] * s["e_D"] ** 2 - s["k3"] / s["kL"] * s["v_r"] * sin_e**2
    num, _, _ = reduced_difference(Configuration(law="bc"), without_cross, s)
    assert num != 0


def test_paper_eq19_as_written_is_not_an_identity(s):
    """eq (19) writes e_D^2 where the derivation gives e_D n(e_D): the check must fail."""
    as_printed = -s["kD"] * ramp(s) * s["e_D"] ** 2 - s["ktheta"] / s["kL"] * sp.sin(s["e_theta"]) ** 2
    num, den, back = reduced_difference(Configuration(), as_printed, s)
    assert num != 0
    difference = (num / den).xreplace(back).xreplace(back)
    expected = -s["kD"] * ramp(s) * s["e_D"] * (s["n"] - s["e_D"])
    assert sp.simplify(difference - expected) == 0


@pytest.mark.parametrize("r", [1.0, 0.5, -2.0])
def test_offset_r_leaves_the_exact_remainder(r, s):
    """r != 0: V_dot - closed form = -r e_L w, w = w_r + kL v_r e_L + ktheta sin e_theta."""
    result = check_identity(Configuration(r=r))
    assert not result.proved
    _, w = bflbc_input(s)
    expected = -sp.nsimplify(r) * s["e_L"] * w
    assert sp.expand(result.remainder - expected) == 0


def test_disturbance_leaves_the_slip_remainder(s, rng):
    """Slip eq (2)-(4): remainder = -e_D tanh(v) + e_L tanh(w) / 5, (v, w) of eq (6)."""
    result = check_identity(Configuration(disturbance=True))
    assert not result.proved
    names = sorted(result.remainder.free_symbols, key=str)
    remainder = sp.lambdify(names, result.remainder, "numpy")
    values = {str(n): rng.uniform(-3.0, 3.0, N_POINTS) for n in names}
    for positive in ("kD", "kL", "ktheta", "T", "v_r"):
        if positive in values:
            values[positive] = np.abs(values[positive]) + 0.1
    values["t"] = np.abs(values["t"])
    v_of, w_of = (sp.lambdify(names, x, "numpy") for x in bflbc_input(s))
    args = [values[str(n)] for n in names]
    expected = -values["e_D"] * np.tanh(v_of(*args)) + values["e_L"] * np.tanh(w_of(*args)) / 5
    np.testing.assert_allclose(remainder(*args), expected, rtol=REMAINDER_RTOL, atol=REMAINDER_RTOL)


@pytest.mark.parametrize("disturbance", [False, True], ids=["nominal", "disturbed"])
def test_composite_law_leaves_a_remainder(disturbance, s):
    result = check_identity(Configuration(law="bflbc", ndob=True, r=1.0, disturbance=disturbance))
    assert not result.proved
    assert result.remainder != 0
    assert result.remainder.has(s["d_hat_x"]) and result.remainder.has(s["cx"])


def test_composite_law_needs_an_offset():
    with pytest.raises(ValueError, match=r"composite law needs r != 0"):
        check_identity(Configuration(ndob=True, r=0.0))


def test_unknown_law_is_refused():
    with pytest.raises(ValueError, match="unknown law 'pid'"):
        check_identity(Configuration(law="pid"))
