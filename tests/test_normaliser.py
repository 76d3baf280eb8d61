"""Fuzzy normaliser of reading R5: odd, strictly increasing, |n| < E, n'(0) = 1,
smooth, memberships a partition of unity; for several (E, slope)."""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen.model import Values
from wmrgen.model._normaliser import (BOUND, REACHABLE, SLOPE, membership_centre, memberships,
                                     normalise, normalised, weighted_average)

AD_TOL = 1e-12  # n'(0) = 2 E a sigma'(a c) = 1 in closed form; a few roundings in c and tanh
ODD = 4e-16  # tanh is odd in libm; only the order of the final sum can differ (1-2 ulps of E)
SUM = 4e-16  # N + Z + P = 1 up to the rounding of two additions
ORIGIN = 2e-15  # relative to E: n = E (P - N) with P, N near 1/2 rounds to a few ulps of E
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations
ORDER = 4  # highest derivative checked for finiteness ("infinitely smooth" in practice)

#: (E [m], slope [1/m]): the default, E = 2.5, both boundaries slope E = 2, a steep one.
PAIRS = [(1.0, 4.0), (2.5, 4.0), (2.5, 1.0), (1.0, 2.0), (2.5, 0.8), (0.5, 10.0), (10.0, 0.3)]
ids = [f"E={E}-slope={a}" for E, a in PAIRS]
pairs = pytest.mark.parametrize("E, slope", PAIRS, ids=ids)


@lru_cache(maxsize=1)
def derivatives() -> ca.Function:
    """(e, E, slope) -> (n, n', ..., n^(ORDER)) by repeated AD in e."""
    e, E, slope = ca.SX.sym("e"), ca.SX.sym("E"), ca.SX.sym("slope")
    out = [normalise(e, E, slope)]
    for _ in range(ORDER):
        out.append(ca.jacobian(out[-1], e))
    return ca.Function("n_derivatives", [e, E, slope], out)


@lru_cache(maxsize=1)
def membership_function() -> ca.Function:
    e, E, slope = ca.SX.sym("e"), ca.SX.sym("E"), ca.SX.sym("slope")
    return ca.Function("memberships", [e, E, slope], list(memberships(e, E, slope)))


def on_grid(function: ca.Function, grid, E, slope) -> list[np.ndarray]:
    """Each output of ``function`` on ``grid`` (E and slope broadcast)."""
    out = function.map(grid.size)(grid[None, :], E, slope)
    out = out if isinstance(out, tuple) else (out,)
    return [np.asarray(o).ravel() for o in out]


def centre(E, slope) -> float:
    return float(membership_centre(E, slope))


def moderate_grid(E, slope, width=10.0, n=4001):
    """|e| <= c + 2 width / slope: there a (|e| - c) / 2 <= width, far from tanh saturation."""
    half = centre(E, slope) + 2 * width / slope
    return np.linspace(-half, half, n)


def wide_grid():
    """0 and +-10^k for k in [-8, 6]: far beyond saturation, up to |e| = 1e6."""
    magnitudes = np.logspace(-8, 6, 141)
    return np.concatenate([-magnitudes[::-1], [0.0], magnitudes])


@pairs
def test_unit_slope_at_origin_by_ad(E, slope):
    e = ca.SX.sym("e")
    slope_at_0 = ca.Function("dn", [e], [ca.jacobian(normalise(e, E, slope), e)])
    assert float(slope_at_0(0.0)) == pytest.approx(1.0, abs=AD_TOL)


def test_unit_slope_at_origin_with_symbolic_parameters():
    """n'(0) = 1 as an identity in (E, slope), checked by AD on symbols."""
    e, E, slope = ca.SX.sym("e"), ca.SX.sym("E"), ca.SX.sym("slope")
    dn0 = ca.substitute(ca.jacobian(normalise(e, E, slope), e), e, 0)
    f = ca.Function("dn0", [E, slope], [dn0])
    values = np.asarray(f.map(len(PAIRS))(*np.array(PAIRS).T[:, None, :])).ravel()
    np.testing.assert_allclose(values, 1.0, atol=AD_TOL)


@pairs
def test_equals_natural_error_near_zero(E, slope):
    """Odd with n'(0) = 1: n''(0) = 0 and, by Taylor, |n(e) - e| <= max|n^(3)| |e|^3 / 6."""
    grid = np.linspace(-1e-3, 1e-3, 21)
    n, _, n2, n3, _ = on_grid(derivatives(), grid, E, slope)
    taylor = np.max(np.abs(n3)) * np.abs(grid) ** 3 / 6
    assert np.all(np.abs(n - grid) <= taylor + ORIGIN * E)
    assert abs(n2[10]) <= AD_TOL


@pairs
def test_odd(E, slope):
    grid = np.concatenate([moderate_grid(E, slope), wide_grid()])
    n = on_grid(derivatives(), grid, E, slope)[0]
    n_minus = on_grid(derivatives(), -grid, E, slope)[0]
    np.testing.assert_allclose(n_minus, -n, rtol=0, atol=ODD * E)


@pairs
def test_strictly_increasing_on_dense_grid(E, slope):
    n = on_grid(derivatives(), moderate_grid(E, slope), E, slope)[0]
    assert np.all(np.diff(n) > 0)


@pairs
def test_positive_derivative_by_ad(E, slope):
    """n' > 0 wherever it is representable (a (|e| - c) / 2 <= 15), n' >= 0 up to 1e6."""
    _, dn, *_ = on_grid(derivatives(), moderate_grid(E, slope, width=15.0), E, slope)
    assert np.all(dn > 0)
    _, dn_wide, *_ = on_grid(derivatives(), wide_grid(), E, slope)
    assert np.all(np.isfinite(dn_wide)) and np.all(dn_wide >= 0)


#: At |e| = 1e6 the logistic memberships are 0 or 1 in double precision: n = +-E to rounding.
SATURATED = 1e-15


@pairs
def test_bounded_by_E(E, slope):
    """|n| < E strictly before saturation; in double precision n rounds to +-E beyond it."""
    n = on_grid(derivatives(), moderate_grid(E, slope), E, slope)[0]
    assert np.all(np.abs(n) < E)
    n_wide = on_grid(derivatives(), wide_grid(), E, slope)[0]
    assert np.all(np.isfinite(n_wide)) and np.all(np.abs(n_wide) <= E)
    assert n_wide[-1] == pytest.approx(E, rel=SATURATED) and n_wide[0] == pytest.approx(-E, rel=SATURATED)


@pytest.mark.parametrize("order", range(ORDER + 1))
@pairs
def test_smooth_derivatives_finite_everywhere(E, slope, order):
    grid = np.concatenate([moderate_grid(E, slope), wide_grid()])
    assert np.all(np.isfinite(on_grid(derivatives(), grid, E, slope)[order]))


@pairs
def test_memberships_partition_of_unity(E, slope):
    grid = np.concatenate([moderate_grid(E, slope), wide_grid()])
    degrees = np.stack(on_grid(membership_function(), grid, E, slope))  # rows N, Z, P
    assert np.all(np.isfinite(degrees)) and np.all((degrees >= 0) & (degrees <= 1))
    np.testing.assert_allclose(degrees.sum(axis=0), 1.0, rtol=0, atol=SUM)


@pairs
def test_memberships_symmetric(E, slope):
    """N(-e) = P(e), Z even: the rule base is symmetric, hence n odd."""
    grid = moderate_grid(E, slope, n=101)
    negative, zero, positive = on_grid(membership_function(), grid, E, slope)
    negative_m, zero_m, positive_m = on_grid(membership_function(), -grid, E, slope)
    np.testing.assert_allclose(negative_m, positive, atol=SUM)
    np.testing.assert_allclose(zero_m, zero, atol=SUM)


@pytest.mark.parametrize("E, slope, c", [
    (1.0, 4.0, 0.5 * math.atanh(math.sqrt(0.5))),  # (2 / 4) artanh(sqrt(1 - 2 / 4))
    (1.0, 2.0, 0.0),  # boundary: c = 0, the Z rule vanishes and n = E tanh(a e / 2)
    (2.5, 0.8, 0.0),
])
def test_membership_centre(E, slope, c):
    assert centre(E, slope) == pytest.approx(c, abs=AD_TOL)


@pytest.mark.parametrize("e", [-3.0, -0.2, 0.0, 0.7, 5.0])
def test_boundary_pair_is_tanh(e):
    """slope E = 2: n(e) = E tanh(slope e / 2) (then n'(0) = E slope / 2 = 1)."""
    assert float(normalise(e, 1.0, 2.0)) == pytest.approx(math.tanh(e), abs=CODEGEN)


def test_compiled_matches_symbolic(library):
    grid = np.concatenate([np.linspace(-5, 5, 11), [-1e6, 1e6]])
    symbolic = on_grid(library.symbolic("normaliser"), grid, 1.0, 4.0)[0]
    compiled = np.array([library.normaliser(e, 1.0, 4.0) for e in grid])
    np.testing.assert_allclose(compiled, symbolic, rtol=CODEGEN, atol=CODEGEN)


#: normalise() drops the denominator N + Z + P = 1; the two agree to rounding.
AVERAGE_ATOL = 1e-15


@pytest.mark.parametrize("E, slope", [(1.0, 4.0), (2.5, 3.0), (1.0, 2.0)])
def test_normalise_is_the_weighted_average(E, slope):
    e = ca.SX.sym("e")
    both = ca.Function("both", [e], [normalise(e, E, slope), weighted_average(e, E, slope)])
    grid = np.linspace(-50 * E, 50 * E, 2001)
    n, average = (np.array(v).ravel() for v in both.map(grid.size)(grid))
    np.testing.assert_allclose(n, average, rtol=0, atol=AVERAGE_ATOL * E)


def test_normalised_reads_E_and_slope_from_the_values():
    """normalised(e, p) is normalise(e, p["normaliser.E"], p["normaliser.slope"])."""
    e, E, slope = ca.SX.sym("e"), ca.SX.sym("E"), ca.SX.sym("slope")
    p = Values({BOUND.key: E, SLOPE.key: slope})
    difference = ca.Function("d", [e, E, slope], [normalised(e, p) - normalise(e, E, slope)])
    assert float(difference(0.7, 2.5, 3.0)) == 0.0


def test_declared_defaults_are_the_papers():
    """Reading R5: E = 1 m, slope 4 / m, both > 0."""
    assert (BOUND.default, SLOPE.default) == (1.0, 4.0)
    assert BOUND.rule.text == SLOPE.rule.text == "> 0"


@pytest.mark.parametrize("E, slope, reachable", [(1.0, 2.0, True), (1.0, 4.0, True),
                                                 (1.0, 1.9, False), (0.5, 3.0, False)])
def test_unit_slope_needs_E_slope_at_least_two(E, slope, reachable):
    """The centre c = (2/a) artanh(sqrt(1 - 2/(E a))) is real only for E a >= 2."""
    assert bool(REACHABLE.test(E, slope)) is reachable
    assert math.isfinite(centre(E, slope)) is reachable


def test_unreachable_pair_is_a_scenario_error():
    with pytest.raises(wmrgen.ScenarioError,
                       match=r"normaliser\.slope: must be >= 2 / E = 2 so that n'\(0\) = 1 is "
                             r"reachable, got 1\.5"):
        wmrgen.Scenario(values={"normaliser.slope": 1.5})
