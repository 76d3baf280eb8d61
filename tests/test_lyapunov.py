"""wmrgen.model._lyapunov: V of eq (14) (and Kanayama's, the same form with weight
1/k2) at hand-computed errors, its gradient by AD, and the laws' candidates built on it."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from wmrgen.model._lyapunov import lyapunov, lyapunov_function
from wmrgen.verify import Configuration, Setting

EXACT = 1e-12  # closed form evaluated in double precision
CODEGEN = 1e-14  # compiled C vs CasADi VM: same graph, same operations


@pytest.mark.parametrize("e, weight, V", [
    ((0, 0, 0), 1.0, 0.0),
    ((3, 4, 0), 1.0, 12.5),  # (9 + 16) / 2
    ((0, 0, math.pi), 2.0, 1.0),  # (1 - (-1)) / 2
    ((1, -1, math.pi / 2), 1.0, 2.0),  # 1 + (1 - 0) / 1
    ((0, 0, math.pi / 3), 0.25, 2.0),  # (1 - 1/2) / 0.25
    ((15, 12.4, 0), 1.0, 0.5 * (225 + 153.76)),  # circle start, R8
])
def test_eq14(library, e, weight, V):
    assert library.lyapunov(e, weight) == pytest.approx(V, abs=EXACT)


def test_positive_definite_and_2pi_periodic(library, rng):
    """V > 0 away from e = 0 (mod 2 pi in e_theta), and V(e_theta + 2 pi) = V(e_theta)."""
    e, weight = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    shifted = e + np.array([0, 0, 2 * math.pi])
    V = library.lyapunov(e, weight)
    assert V > 0
    assert library.lyapunov(shifted, weight) == pytest.approx(V, abs=EXACT)
    assert library.lyapunov([0, 0, 2 * math.pi], weight) == pytest.approx(0.0, abs=EXACT)


def test_gradient_by_ad(rng):
    """dV/de = (e_D, e_L, sin(e_theta) / weight)."""
    e, weight = ca.SX.sym("e", 3), ca.SX.sym("weight")
    grad = ca.Function("grad", [e, weight], [ca.gradient(lyapunov(e, weight), e)])
    point, gain = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    expected = (point[0], point[1], math.sin(point[2]) / gain)
    assert np.asarray(grad(point, gain)).ravel() == pytest.approx(expected, abs=EXACT)


def test_compiled_matches_symbolic(library, rng):
    e, weight = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    symbolic = float(library.symbolic("lyapunov")(e, weight))
    assert library.lyapunov(e, weight) == pytest.approx(symbolic, rel=CODEGEN, abs=CODEGEN)


def test_block_is_the_expression(rng):
    """The generated ``lyapunov(e, weight)`` block is :func:`lyapunov` itself."""
    function = lyapunov_function()
    assert function.name_in() == ["e", "weight"] and function.name_out() == ["V"]
    e, weight = rng.uniform(-5, 5, 3), rng.uniform(0.1, 5)
    direct = 0.5 * (e[0] ** 2 + e[1] ** 2) + (1 - math.cos(e[2])) / weight
    assert float(function(e, weight)) == pytest.approx(direct, abs=EXACT)


@pytest.mark.parametrize(("law", "weight"), [("bflbc", "gains.kL"), ("bc", "gains.k2")],
                         ids=["bflbc-eq14", "bc-kanayama"])
def test_law_candidates_use_the_block(library, rng, law, weight):
    """Each law's own candidate is V with its weight: kL for eq (6), k2 for eq (5)."""
    setting = Setting(Configuration(law=law))
    candidate = setting.config.component.candidates[0]
    V = setting.function("V", [candidate.lyapunov(setting.context())], ["V"])
    names = setting.names
    point = dict(zip(names, rng.uniform(0.5, 3.0, len(names))))
    point.update(e_D=rng.uniform(-5, 5), e_L=rng.uniform(-5, 5), e_theta=rng.uniform(-3, 3))
    value = float(V(*[point[n] for n in names]))
    expected = library.lyapunov([point["e_D"], point["e_L"], point["e_theta"]], point[weight])
    assert value == pytest.approx(expected, rel=CODEGEN, abs=EXACT)
