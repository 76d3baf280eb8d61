"""The generated, compiled closed loop against an independent numpy model.

``tests/reference_model.py`` re-implements the model in plain numpy; here
whole runs of the compiled simulator of each structure are compared with it
column by column, and the integrator and the two observers are checked for
the properties they claim: RK4 order 4, time that advances, d_hat -> d at
rate L (continuous) and by a factor exp(-L dt) per sample (discrete,
unbiased). The per-structure graphs are checked to hold only what their
structure chose: the chosen law's gains, no slip terms without slip.
"""

from __future__ import annotations

import math
from collections import Counter

import casadi as ca
import numpy as np
import pytest

from reference_model import model_from_scenario, path_position, simulate_numpy
from wmrgen.codegen import instructions, load_library
from wmrgen.errors import ComponentError
from wmrgen.model import Structure, library_functions
from wmrgen.model import _closed_loop as loop
from wmrgen.scenario import Scenario
from wmrgen.sim import simulate
from wmrgen.spec import NORMALISED_ERROR, Signal, elements
from tiers import exhaustive

# ----------------------------------------------------------------------------- tolerances

#: Compiled vs numpy, per column, relative to max(1, largest |value| of the column):
#: both sum the same RK4 stages in a different order, so they differ by rounding only
#: (~1e-16 per operation, ~1e-13 per step once d_hat = z + L xi cancels |z| ~ L |xi|
#: ~ 400); over 4000 steps of a contracting loop that stays below ~4e-10, and any
#: modelling difference (a sign, a stage time, O(dt) sampling) is above 1e-4.
RUN_TOLERANCE = 1e-9
#: The t column must be k * dt bit for bit (time is k dt with an integer counter k).
TIME_TOLERANCE = 0.0
#: x_d, y_d against the path formula evaluated in Python: C and Python sin/cos may differ
#: by an ulp or two of the ~30 m positions.
PATH_TOLERANCE = 1e-12
#: Fitted global order of continuous-mode RK4 from dt = 0.02, 0.01, 0.005 (measured 4.02
#: without, 4.33 with disturbance: the observer transient at L dt up to 0.56 is still
#: pre-asymptotic); an order-3 or order-5 scheme would fall outside.
RK4_ORDER_BAND = (3.7, 4.5)
#: Fitted order of the one-step (local) error of the held-input plant RK4: 5 for RK4
#: (global 4); measured 4.99 at w ~ 7 rad/s, dt = 0.04 ... 0.01.
LOCAL_ORDER_BAND = (4.7, 5.3)
#: Continuous observer: fitted log-slope of |d_hat - d| relative to -L. RK4's factor per
#: step differs from exp(-L dt) by (L dt)^4 / 120 ~ 5e-9 relative; rounding of errors
#: fitted down to ~1e-7 |d| adds less than 1e-7.
OBSERVER_RATE_RTOL = 1e-6
#: Discrete observer: |e_{k+1} - a e_k| and the final |d_hat - d| [m/s]; the update is
#: exact for a constant d, so only rounding of z ~ beta |xi| ~ 200 (~1e-13) remains.
DISCRETE_OBSERVER_TOLERANCE = 1e-12

# ----------------------------------------------------------------------------- scenarios

PAPER = Scenario()
LINE = Scenario("straight", values={"path.kind": "line", "path.start": (10.0, 10.0),
                                    "path.velocity": (1.0, 0.0),
                                    "robot.initial_pose": (0.0, 0.0, 0.0)})
BC = {"controller.law": "bc", "controller.ndob": False}
BC_NDOB = {"controller.law": "bc", "controller.ndob": True}
NO_DISTURBANCE = {"disturbance.model": "none"}
UNICYCLE = {"robot.r": 0.0, "controller.ndob": False}  # the composite law needs r != 0
ZOH = {"time.control": "zoh"}
POINT = {"controller.law": "point", "gains.kP": 2.0}


def variant(base: Scenario, *updates: dict) -> Scenario:
    """``base`` with the merged ``updates`` (validated like a file)."""
    merged: dict = {}
    for update in updates:
        merged.update(update)
    return base.with_values(merged)


RUNS = {
    "circle_bflbc_ndob": PAPER,
    "circle_bc": variant(PAPER, BC),
    "circle_bc_ndob": variant(PAPER, BC_NDOB),
    "line_bflbc_ndob": LINE,
    "line_bc": variant(LINE, BC),
    "circle_bflbc_ndob_zoh": variant(PAPER, ZOH),
    "circle_bc_zoh": variant(PAPER, BC, ZOH),
    "line_bflbc_ndob_zoh": variant(LINE, ZOH),
    "circle_bflbc_ndob_no_disturbance": variant(PAPER, NO_DISTURBANCE),
    "circle_bc_no_disturbance_zoh": variant(PAPER, BC, NO_DISTURBANCE, ZOH),
    "line_bc_ndob_no_disturbance": variant(LINE, BC_NDOB, NO_DISTURBANCE),
    "circle_bflbc_r0": variant(PAPER, UNICYCLE),
    "circle_bc_r0_zoh": variant(PAPER, BC, UNICYCLE, ZOH),
    "circle_point_ndob": variant(PAPER, POINT),
    "circle_point_ndob_zoh": variant(PAPER, POINT, ZOH),
    "circle_point_no_disturbance": variant(PAPER, POINT, NO_DISTURBANCE),
    "circle_point_no_ndob": variant(PAPER, POINT, {"controller.ndob": False}),
    "line_point_ndob": variant(LINE, POINT),
    # the robot starts with point C on the path: eps = 0 exactly at t = 0
    "line_point_on_the_path": variant(LINE, POINT, {"robot.initial_pose": (10.0, 10.0, 0.3)}),
}


def column_errors(compiled: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-column max |difference| / max(1, max |reference|)."""
    scale = np.maximum(1.0, np.abs(reference).max(axis=0))
    return np.abs(compiled - reference).max(axis=0) / scale


@pytest.mark.parametrize("scenario", RUNS.values(), ids=RUNS.keys())
def test_reference_model_columns_are_the_signal_order(scenario):
    columns = model_from_scenario(scenario).columns
    assert columns == scenario.assembly.signal_names
    # the law's own signal: BFLBC records n(e_D), BC runs have no such column
    assert ("e_D_norm" in columns) == (scenario.structure.law == "bflbc")


@pytest.mark.parametrize("scenario", exhaustive(RUNS, fast={"circle_bflbc_ndob", "circle_bflbc_ndob_zoh"}))
def test_compiled_run_matches_numpy_model(scenario):
    result = simulate(scenario)  # the compiled library of the scenario's own structure
    assert result.backend == "compiled"
    compiled, reference = result.signals, simulate_numpy(scenario)
    names = scenario.assembly.signal_names
    assert compiled.shape == reference.shape == (scenario.n_steps + 1, len(names))
    errors = column_errors(compiled, reference)
    worst = {name: f"{e:.2e}" for name, e in zip(names, errors) if e > RUN_TOLERANCE}
    assert not worst, f"columns differing beyond {RUN_TOLERANCE:g}: {worst}"


def test_run_tolerance_separates_control_modes(library):
    """The comparison is not vacuous: zoh and continuous differ far beyond it."""
    continuous = simulate(PAPER, library).signals
    sampled = simulate(variant(PAPER, ZOH)).signals
    assert column_errors(sampled, continuous).max() > 1e4 * RUN_TOLERANCE


# ----------------------------------------------------------------------------- structures

#: Keys of each law's own parameters (gains, and BFLBC's normaliser).
LAW_KEYS = {"bflbc": {"gains.kD", "gains.kL", "gains.ktheta", "gains.T", "normaliser.E",
                      "normaliser.slope"},
            "bc": {"gains.k1", "gains.k2", "gains.k3"}}
STRUCTURES = {
    "bflbc+ndob": Structure(),
    "bc": Structure(law="bc", compensate=False),
    "bc+ndob": Structure(law="bc"),
    "bflbc no-slip": Structure(disturbance="none"),
    "bc no-slip zoh": Structure(law="bc", compensate=False, disturbance="none", control="zoh"),
    "bflbc+ndob line zoh": Structure(path="line", control="zoh"),
}


def step_of(structure: Structure) -> ca.Function:
    return {f.name(): f for f in library_functions(structure)}["step"]


def op_counts(function: ca.Function) -> Counter:
    return Counter(ins.op_name for ins in instructions(function))


def dependence(function: ca.Function, output: int, input_: int) -> np.ndarray:
    """0/1 array (nnz_out x nnz_in): which output entries depend on which input entries."""
    return np.array(ca.DM(function.jac_sparsity(output, input_), 1))


@pytest.mark.parametrize("structure", STRUCTURES.values(), ids=STRUCTURES.keys())
def test_parameter_vector_holds_only_the_chosen_components(structure):
    a = structure.assemble()
    keys = {p.key for p in a.parameters}
    other = "bc" if structure.law == "bflbc" else "bflbc"
    assert LAW_KEYS[structure.law] <= keys and not LAW_KEYS[other] & keys
    assert ("observer.C" in keys) == structure.compensate
    assert ("disturbance.scale" in keys) == structure.slip
    assert step_of(structure).size_in(2) == (len(a.entries), 1)


def test_laws_give_different_vector_layouts():
    bflbc, bc = (Structure(law=law, compensate=False).assemble() for law in ("bflbc", "bc"))
    assert [e.name for e in bflbc.entries] != [e.name for e in bc.entries]
    assert "gains.k1" not in [e.name for e in bflbc.entries]
    assert "gains.kD" not in [e.name for e in bc.entries]


@pytest.mark.parametrize("structure", STRUCTURES.values(), ids=STRUCTURES.keys())
def test_every_parameter_entry_reaches_the_step(structure):
    """No dead entry in p: each scalar shapes X_next or a recorded signal."""
    step = step_of(structure)
    used = dependence(step, 0, 2).sum(axis=0) + dependence(step, 1, 2).sum(axis=0)
    unused = [e.name for e, n in zip(structure.assemble().entries, used) if n == 0]
    assert not unused, f"{structure.label}: entries the step never reads: {unused}"


@pytest.mark.parametrize("control", ["continuous", "zoh"])
def test_unused_law_is_not_in_the_step_graph(control):
    """BC's step has no normaliser (its centre is the graph's only atanh) and, in
    continuous mode, no ramp 1 - exp(-t/T) of eq (6) (the graph's only exp there);
    it is the smaller graph."""
    bflbc = step_of(Structure(compensate=False, control=control))
    bc = step_of(Structure(law="bc", compensate=False, control=control))
    assert op_counts(bflbc)["OP_ATANH"] > 0 and op_counts(bc)["OP_ATANH"] == 0
    if control == "continuous":
        assert op_counts(bflbc)["OP_EXP"] > 0 and op_counts(bc)["OP_EXP"] == 0
    assert bc.n_instructions() < bflbc.n_instructions()


@pytest.mark.parametrize("law", ["bflbc", "bc"])
def test_no_slip_structure_has_no_slip_terms(law):
    """With disturbance.model = "none", d_x and d_y are constant zeros of the graph and
    the slip's tanh of eq (2)-(4) is gone (BC without slip has no tanh at all)."""
    structure = Structure(law=law, compensate=False, disturbance="none")
    step, names = step_of(structure), structure.assemble().signal_names
    rows = [names.index("d_x"), names.index("d_y")]
    for input_ in (0, 1, 2):  # X, k, p
        assert dependence(step, 1, input_)[rows].sum() == 0
    slip = step_of(Structure(law=law, compensate=False))
    assert op_counts(step)["OP_TANH"] < op_counts(slip)["OP_TANH"]
    if law == "bc":
        assert op_counts(step)["OP_TANH"] == 0


@pytest.mark.parametrize("base, unused", [(PAPER, {"gains.k1": 9.0, "gains.k3": 0.1}),
                                          (variant(PAPER, BC), {"gains.kD": 9.0,
                                                                "normaliser.E": 3.0})],
                         ids=["bflbc_with_bc_gains", "bc_with_bflbc_gains"])
def test_unused_law_gains_do_not_reach_the_run(base, unused):
    changed = base.with_values(unused)
    assert changed.structure == base.structure
    np.testing.assert_array_equal(changed.parameter_vector(), base.parameter_vector())
    t_end = {"time.t_end": 2.0}
    np.testing.assert_array_equal(simulate(changed.with_values(t_end)).signals,
                                  simulate(base.with_values(t_end)).signals)


# ----------------------------------------------------------------------------- time grid

#: 11.12 s at dt = 0.01 is 1113 points: every chunk length 1000, 100, 10, 1 is used.
@pytest.mark.parametrize("control", ["continuous", "zoh"])
@pytest.mark.parametrize("base", [PAPER, LINE], ids=["circle", "line"])
def test_time_advances_and_reference_follows_path(base, control):
    scenario = base.with_values({"time.t_end": 11.12, "time.dt": 0.01, "time.control": control})
    result = simulate(scenario)
    k = np.arange(scenario.n_steps + 1, dtype=float)
    np.testing.assert_allclose(result.t, k * scenario.dt, rtol=0, atol=TIME_TOLERANCE)
    path = model_from_scenario(scenario).path
    expected = np.array([path_position(t, path) for t in result.t])
    np.testing.assert_allclose(result.x_d, expected[:, 0], rtol=0, atol=PATH_TOLERANCE)
    np.testing.assert_allclose(result.y_d, expected[:, 1], rtol=0, atol=PATH_TOLERANCE)
    # the reference moves: consecutive desired positions differ at every step
    assert np.all(np.hypot(np.diff(result.x_d), np.diff(result.y_d)) > 0.5 * scenario.dt)


# ----------------------------------------------------------------------------- RK4 order

NEAR_PATH = {"robot.initial_pose": (14.0, 12.5, 0.3)}  # 1 m off the circle's start (15, 13, 0)
SMOOTH = {
    "near_no_disturbance": variant(PAPER, NEAR_PATH, NO_DISTURBANCE),
    "near_disturbance_ndob": variant(PAPER, NEAR_PATH),
}
ORDER_STEPS = (0.02, 0.01, 0.005)
FINAL_STATE = ("x", "y", "theta", "d_hat_x", "d_hat_y")


def fitted_order(values_by_step: list[np.ndarray]) -> float:
    """Order p from solutions at steps h, h/2, h/4: log2 of the ratio of successive differences."""
    d = [np.max(np.abs(a - b)) for a, b in zip(values_by_step, values_by_step[1:])]
    return math.log2(d[0] / d[1])


@pytest.mark.parametrize("scenario", SMOOTH.values(), ids=SMOOTH.keys())
def test_continuous_mode_is_fourth_order(scenario):
    columns = [scenario.assembly.signal_names.index(n) for n in FINAL_STATE]
    finals = [simulate(scenario.with_values({"time.t_end": 2.0, "time.dt": dt}))
              .signals[-1, columns] for dt in ORDER_STEPS]
    order = fitted_order(finals)
    assert RK4_ORDER_BAND[0] < order < RK4_ORDER_BAND[1], f"fitted order {order:.3f}"


def exact_held_motion(pose, v: float, w: float, r: float, h: float) -> np.ndarray:
    """Exact pose after time h of eq (1) without slip for a constant input (v, w != 0)."""
    x, y, theta = pose
    end = theta + w * h
    sin_gain, cos_gain = math.sin(end) - math.sin(theta), math.cos(end) - math.cos(theta)
    return np.array([x + v / w * sin_gain + r * cos_gain,
                     y - v / w * cos_gain + r * sin_gain, end])


def test_zoh_held_step_is_rk4():
    """One step of the zoh structure's step against the exact held-input solution:
    local error O(h^5).

    The sampled controller itself changes with dt, so a global order is not defined
    for zoh; what must be fourth order is the plant integration over one held step.
    The step starts at the same t = 2 s and pose for every h, with d_hat = 0, so the
    held u is the same and only h changes.
    """
    pose, t0, steps = (14.0, 12.5, 0.3), 2.0, (0.04, 0.02, 0.01)
    errors = []
    for h in steps:
        scenario = variant(PAPER, NO_DISTURBANCE, ZOH, {"time.dt": h})
        library = load_library(scenario)
        names = scenario.assembly.signal_names
        beta = (1 - math.exp(-scenario["observer.L"] * h)) / h
        X = np.array([*pose, -beta * pose[0], -beta * pose[1]])  # d_hat = 0
        X_next, y = library.step(X, float(round(t0 / h)), scenario.parameter_vector())
        v, w = y[names.index("v")], y[names.index("w")]
        exact = exact_held_motion(pose, v, w, scenario["robot.r"], h)
        errors.append(np.max(np.abs(X_next[:3] - exact)))
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert LOCAL_ORDER_BAND[0] < order < LOCAL_ORDER_BAND[1], f"local order {order:.3f}"


# ----------------------------------------------------------------------------- observers

CONSTANT_D = np.array([0.3, -0.2])  # world-frame disturbance [m/s]
HELD_U = np.array([1.5, 2.0])  # (v [m/s], w [rad/s])
OBSERVER_R = 0.7


def input_matrix(theta: float, r: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -r * s], [s, r * c]])


@pytest.mark.parametrize("L", [5.0, 28.0])
def test_continuous_observer_converges_at_rate_L(library, L):
    """RK4 of xi' = g u + d (d constant), theta' = w, z' = ndob_rate: |d_hat - d| ~ exp(-L t)."""
    dt, n = 1e-3, int(round(14.0 / L / 1e-3))  # down to exp(-14) ~ 1e-6 of the start

    def rate(X):
        xi, theta, z = X[0:2], X[2], X[3:5]
        z_dot, _ = library.ndob_rate(z, xi, theta, HELD_U, OBSERVER_R, L)
        return np.concatenate([input_matrix(theta, OBSERVER_R) @ HELD_U + CONSTANT_D,
                               [HELD_U[1]], z_dot])

    xi0 = np.array([3.0, -2.0])
    X = np.concatenate([xi0, [0.4], -L * xi0])  # d_hat(0) = 0
    errors = []
    for _ in range(n + 1):
        _, d_hat = library.ndob_rate(X[3:5], X[0:2], X[2], HELD_U, OBSERVER_R, L)
        errors.append(np.linalg.norm(d_hat - CONSTANT_D))
        k1 = rate(X)
        k2 = rate(X + dt / 2 * k1)
        k3 = rate(X + dt / 2 * k2)
        k4 = rate(X + dt * k3)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    slope = np.polyfit(dt * np.arange(n + 1), np.log(errors), 1)[0]
    assert errors[0] == pytest.approx(np.linalg.norm(CONSTANT_D), rel=OBSERVER_RATE_RTOL)  # d_hat(0) = 0
    assert abs(slope + L) < OBSERVER_RATE_RTOL * L, f"fitted rate {slope:.9g}, L = {L}"


#: w dt / 2 = 1e-2 and 5e-4: a fast and a slow turn.
@pytest.mark.parametrize("w", [2.0, 0.1])
def test_discrete_observer_is_unbiased(library, w):
    """Exact motion, held u with w != 0, constant d: e_{k+1} = exp(-L dt) e_k and d_hat -> d."""
    L, dt, n = 28.0, 0.01, 150  # exp(-L dt n) = exp(-42): the error reaches rounding
    u = np.array([HELD_U[0], w])
    a = math.exp(-L * dt)
    xi, theta = np.array([3.0, -2.0]), 0.4
    z = -(1 - a) / dt * xi  # d_hat(0) = 0
    errors = []
    for _ in range(n):
        z_next, d_hat = library.ndob_discrete(z, xi, theta, u, OBSERVER_R, L, dt)
        errors.append(d_hat - CONSTANT_D)
        moved = exact_held_motion((*xi, theta), u[0], u[1], OBSERVER_R, dt)
        xi, theta, z = moved[:2] + CONSTANT_D * dt, moved[2], z_next
    errors = np.array(errors)
    np.testing.assert_allclose(errors[0], -CONSTANT_D, rtol=0, atol=DISCRETE_OBSERVER_TOLERANCE)
    np.testing.assert_allclose(errors[1:], a * errors[:-1], rtol=0,
                               atol=DISCRETE_OBSERVER_TOLERANCE)
    assert np.max(np.abs(errors[-1])) < DISCRETE_OBSERVER_TOLERANCE


# ----------------------------------------------------------------------------- signals

def test_a_signal_is_read_from_its_declared_source():
    values = {"t": ca.SX.sym("t"), "ref": ca.SX.sym("ref", 5)}
    assert str(loop.read(Signal("v_r", "m/s", "", source="ref", index=3), values, {})) == "ref_3"
    assert loop.read(Signal("t", "s", "", source="t"), values, {}) is values["t"]
    recorded = {"law": {"e_D_norm": ca.SX.sym("n")}, "plant": {"wheel": ca.SX.sym("w")}}
    assert loop.read(NORMALISED_ERROR, values, recorded) is recorded["law"]["e_D_norm"]
    wheel = Signal("wheel", "rad/s", "", source="plant")
    assert loop.read(wheel, values, recorded) is recorded["plant"]["wheel"]
    with pytest.raises(ComponentError, match="plant signal wheel is declared but not recorded"):
        loop.read(wheel, values, {"law": {}, "plant": {}})
    with pytest.raises(ComponentError, match="signal w_x is element 5 of ref, which has 5"):
        loop.read(Signal("w_x", "rad/s", "", source="ref", index=5), values, {})


@pytest.mark.parametrize("structure", [Structure(), Structure(law="bc", disturbance="none")],
                         ids=lambda s: s.label)
def test_the_declared_sources_have_the_sizes_of_the_loops_quantities(structure):
    a = structure.assemble()
    control = loop.control_function(a)
    for source in ("u", "e"):
        assert control.size1_out(control.index_out(source)) == len(elements(a.signals, source))
    assert loop.reference_function(a).n_out() == len(elements(a.signals, "ref"))
    assert len(elements(a.signals, "pose")) == 3  # the pose (x, y, theta) of X
    assert len(elements(a.signals, "d")) == len(elements(a.signals, "d_hat")) == 2
    assert [s.name for s in a.signals if s.source == "law"] == [s.name for s in a.law.signals]
