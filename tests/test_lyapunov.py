"""Lyapunov candidate V of eq (14) at hand-computed errors, and its gradient by AD."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.lyapunov import lyapunov

EXACT = 1e-12  # closed form evaluated in double precision
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations


@pytest.mark.parametrize("e, kL, V", [
    ((0, 0, 0), 1.0, 0.0),
    ((3, 4, 0), 1.0, 12.5),  # (9 + 16) / 2
    ((0, 0, math.pi), 2.0, 1.0),  # (1 - (-1)) / 2
    ((1, -1, math.pi / 2), 1.0, 2.0),  # 1 + (1 - 0) / 1
    ((0, 0, math.pi / 3), 0.25, 2.0),  # (1 - 1/2) / 0.25
    ((15, 12.4, 0), 1.0, 0.5 * (225 + 153.76)),  # circle start, R8
])
def test_eq14(library, e, kL, V):
    assert library.lyapunov(e, kL) == pytest.approx(V, abs=EXACT)


def test_positive_definite_and_2pi_periodic(library, rng):
    """V > 0 away from e = 0 (mod 2 pi in e_theta), and V(e_theta + 2 pi) = V(e_theta)."""
    e, kL = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    assert library.lyapunov(e, kL) > 0
    shifted = e + np.array([0, 0, 2 * math.pi])
    assert library.lyapunov(shifted, kL) == pytest.approx(library.lyapunov(e, kL), abs=EXACT)
    assert library.lyapunov([0, 0, 2 * math.pi], kL) == pytest.approx(0.0, abs=EXACT)


def test_gradient_by_ad(rng):
    """dV/de = (e_D, e_L, sin(e_theta) / kL)."""
    e, kL = ca.SX.sym("e", 3), ca.SX.sym("kL")
    grad = ca.Function("grad", [e, kL], [ca.gradient(lyapunov(e, kL), e)])
    point, gain = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    expected = (point[0], point[1], math.sin(point[2]) / gain)
    assert np.asarray(grad(point, gain)).ravel() == pytest.approx(expected, abs=EXACT)


def test_compiled_matches_symbolic(library, rng):
    e, kL = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    symbolic = float(library.symbolic("lyapunov")(e, kL))
    assert library.lyapunov(e, kL) == pytest.approx(symbolic, rel=CODEGEN, abs=CODEGEN)
