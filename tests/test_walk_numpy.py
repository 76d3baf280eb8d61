"""A graph evaluated on numpy arrays (``codegen._walk.evaluate_arrays``: the reference
checks of ``simulate`` and ``sweep``) against CasADi's VM on the same points."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import wmrgen
from wmrgen.codegen._walk import NUMPY_OPS, evaluate_arrays
from wmrgen.model._closed_loop import reference_function

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: numpy's sin, cos, exp and atan2 and libm's may differ by an ulp or two; on values
#: of a few metres and radians (measured 4.4e-16), 1e-13 is far above that and far
#: below anything the checks read (a standstill is 1e-9 of the path's speed).
NUMPY_ATOL = 1e-13


@pytest.mark.parametrize("name", ["circle_proposed", "waypoints_loop", "expression_wave",
                                  "lemniscate_proposed", "straight_proposed"])
def test_the_reference_on_arrays_is_the_vms(name, rng):
    scenario = wmrgen.load_scenario(SCENARIOS / f"{name}.toml")
    function = reference_function(scenario.assembly)
    n = 500
    t = rng.uniform(0.0, scenario["time.t_end"], n)
    P = np.tile(scenario.parameter_vector(), (n, 1)) * rng.uniform(0.9, 1.1, (n, 1))
    got = evaluate_arrays(function, [t[None, :], P.T], n)
    expected = function.map(n)(t[None, :], P.T)
    for g, e in zip(got, expected, strict=True):
        np.testing.assert_allclose(g, np.asarray(e), rtol=0, atol=NUMPY_ATOL)


def test_a_shared_input_broadcasts_and_a_bad_point_is_nan():
    x, y = ca.SX.sym("x"), ca.SX.sym("y", 2)
    f = ca.Function("f", [x, y], [ca.vertcat(ca.sqrt(x) * y[0], ca.copysign(y[1], x), 3.0)])
    (out,) = evaluate_arrays(f, [np.array([[4.0, -1.0, 0.0]]), np.array([2.0, 5.0])], 3)
    np.testing.assert_array_equal(out[0][[0, 2]], [4.0, 0.0])
    assert np.isnan(out[0][1])  # sqrt(-1): NaN, and no warning
    np.testing.assert_array_equal(out[1], [5.0, -5.0, 5.0])
    np.testing.assert_array_equal(out[2], [3.0, 3.0, 3.0])  # a constant, at every point


def test_every_opcode_the_c_emitter_knows_has_a_numpy_form():
    from wmrgen.codegen._batch import C_OPS
    assert set(C_OPS) <= set(NUMPY_OPS)
