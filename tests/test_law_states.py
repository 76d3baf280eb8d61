"""Laws with states of their own (Law.states): an integral of e_D joins the closed-loop
state, is recorded, runs in sim and sweeps, and is refused where it is not built yet."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import wmrgen
from sweep_helpers import batch_and_scalar
from wmrgen.components import (NONNEGATIVE, Candidate, ConventionalBackstepping, Law, Parameter,
                               State)
from wmrgen.errors import ComponentError
from wmrgen.model import LAWS
from wmrgen.model import _closed_loop as loop
from wmrgen.model._registry import _instance
from tiers import slow

KI = Parameter("gains.ki", 0.5, "1/s^2", "integral gain on e_D", rule=NONNEGATIVE)
#: The batch against the scalar simulator: tests/test_batch.py's bound and reason.
BATCH_ATOL = 1e-10


class IntegralBC(ConventionalBackstepping):
    """Eq (5) with integral action on the forward error: v += ki q, q' = e_D."""

    name = "bc_integral"
    description = "conventional backstepping with integral action on e_D"
    parameters = (*ConventionalBackstepping.parameters, KI)
    candidates = ()
    states = (State("integral_e_D", "m s", "integral of e_D"),)

    def control(self, c):
        u = super().control(c)
        return ca.vertcat(u[0] + c.p[KI] * c.state[0], u[1])

    def state_rate(self, c):
        return c.e[0]


@pytest.fixture
def integral_law(monkeypatch):
    monkeypatch.setitem(LAWS.all(), IntegralBC.name, _instance(IntegralBC, Law))
    return wmrgen.Scenario(values={"controller.law": "bc_integral", "controller.ndob": False,
                                   "time.t_end": 10.0})


def test_the_state_is_recorded_and_moves_by_its_update_in_zoh(integral_law):
    run = wmrgen.simulate(integral_law.with_values({"time.control": "zoh"}))
    q, e_D, dt = run.integral_e_D, run.e_D, integral_law.dt
    assert q[0] == 0.0
    np.testing.assert_array_equal(q[1:], q[:-1] + dt * e_D[:-1])  # forward Euler, exactly


#: Each step's increment of q against the trapezoid rule on e_D, once e_D is smooth
#: (after 1 s): the rule's own error, dt^3 |e_D''| / 12, is below 1e-7 there.
TRAPEZOID_ATOL = 1e-6


def test_the_state_is_integrated_with_the_loop_in_the_continuous_mode(integral_law):
    run = wmrgen.simulate(integral_law)
    dt, later = integral_law.dt, run.t[:-1] >= 1.0
    increments = np.diff(run.integral_e_D)
    trapezoid = dt * (run.e_D[1:] + run.e_D[:-1]) / 2
    assert np.max(np.abs(increments - trapezoid)[later]) < TRAPEZOID_ATOL


def test_with_no_integral_gain_the_law_is_eq_5(integral_law):
    plain = wmrgen.simulate(integral_law.with_values({"controller.law": "bc"}))
    none = wmrgen.simulate(integral_law.with_values({"gains.ki": 0.0}))
    np.testing.assert_array_equal(none.x, plain.x)
    assert wmrgen.simulate(integral_law).x[-1] != plain.x[-1]


def test_the_simd_batch_runs_the_law_state_as_the_scalar_simulator(integral_law, tmp_path):
    batch, scalar = batch_and_scalar(integral_law.with_values({"time.control": "zoh"}), tmp_path)
    assert np.max(np.abs(batch - scalar)) <= BATCH_ATOL


def _augmented(c):
    """Kanayama's V plus ki q^2 / 2: the integral's energy."""
    return ConventionalBackstepping.candidates[0].lyapunov(c) + c.p[KI] * c.state[0] ** 2 / 2


def _augmented_claim(c):
    """V' = -k1 e_D^2 - (k3 / k2) v_r sin^2 e_theta: the integral's terms, -ki q e_D from
    e_D' and +ki q q' from the state, cancel."""
    return ConventionalBackstepping.candidates[0].claim(c)


class CertifiedIntegralBC(IntegralBC):
    name = "bc_integral_certified"
    candidates = (Candidate("Kanayama + ki q^2 / 2", _augmented, _augmented_claim),)


class WrongClaimIntegralBC(IntegralBC):
    """The same V, but the state's rate is -e_D: the terms add instead of cancelling."""
    name = "bc_integral_wrong"
    candidates = CertifiedIntegralBC.candidates

    def state_rate(self, c):
        return -c.e[0]


@pytest.mark.parametrize("law, identity", [(CertifiedIntegralBC, "proved"),
                                           pytest.param(WrongClaimIntegralBC, "remainder",
                                                        marks=slow)])
def test_verify_proves_a_candidate_over_the_laws_state(law, identity, monkeypatch):
    from wmrgen.verify import verify
    from wmrgen.verify._verify import LAW_STATE_RANGE
    monkeypatch.setitem(LAWS.all(), law.name, _instance(law, Law))
    scenario = wmrgen.Scenario(values={"controller.law": law.name, "controller.ndob": False,
                                       "disturbance.model": "none", "time.t_end": 10.0})
    rows = [r for r in verify([scenario], progress=None) if r.config.law == law.name]
    # the claim is the unicycle's (r = 0, no slip: the theorem's setting), as for eq (5)
    own = [r for r in rows if r.lyapunov == "Kanayama + ki q^2 / 2" and r.config.r == 0]
    assert own and all(r.identity == identity for r in own)
    assert all(r.box["integral_e_D"] == LAW_STATE_RANGE for r in own)
    if identity == "proved":
        assert all(r.certificate == "proved" for r in own)
    else:  # the remainder is the two terms that no longer cancel, -2 ki q e_D
        assert all("integral_e_D" in r.remainder and r.certificate == "failed" for r in own)
        assert any(r.counterexample is not None for r in own)


def test_a_state_named_like_a_signal_is_refused():
    class Clash(IntegralBC):
        states = (State("e_D", "m", "clashes with the core signal"),)
    with pytest.raises(ComponentError, match=r"state name 'e_D' clashes"):
        _instance(Clash, Law)


@slow  # an export build; the FMUs' law state runs in the fast tier
def test_the_exported_controller_holds_the_law_state_and_matches_the_simulator(integral_law,
                                                                               tmp_path):
    import subprocess

    from wmrgen.codegen._export import export_c
    scenario = integral_law.with_values({"time.control": "zoh", "time.t_end": 5.0})
    export_c(scenario, tmp_path / "c")
    subprocess.run(["make", "-C", str(tmp_path / "c"), "run"], check=True, capture_output=True)
    exported = np.loadtxt(tmp_path / "c" / "trajectory.csv", delimiter=",", skiprows=1)
    run = wmrgen.simulate(scenario)
    header = (tmp_path / "c" / "trajectory.csv").read_text().splitlines()[0]
    assert header == ",".join(run.names) and "integral_e_D" in header
    assert np.max(np.abs(exported - run.signals)) <= 1e-12  # the bound
    assert "double z[3];" in (tmp_path / "c" / "wmr.h").read_text()  # 2 observer + 1 law


def test_the_controller_fmu_and_the_closed_loop_fmu_carry_the_law_state(integral_law, tmp_path):
    fmpy = pytest.importorskip("fmpy")
    from wmrgen.codegen._fmu import export_fmu
    scenario = integral_law.with_values({"time.control": "zoh", "time.t_end": 3.0})
    fmu = export_fmu(scenario, tmp_path / "loop.fmu", closed_loop=True)
    result = fmpy.simulate_fmu(str(fmu), stop_time=3.0, step_size=scenario.dt,
                               output_interval=scenario.dt)
    run = wmrgen.simulate(scenario)
    assert np.max(np.abs(result["integral_e_D"] - run.integral_e_D)) <= 1e-12


@pytest.mark.parametrize("name", ["gains.kD", "e_D", "v demand"])
def test_a_state_named_like_a_key_or_a_signal_is_refused(name):
    class Clash(IntegralBC):
        states = (State(name, "m", "clashes"),)
    with pytest.raises(ComponentError, match=f"state name {name!r} clashes") as caught:
        _instance(Clash, Law)
    assert "\n" not in str(caught.value)


#: Which graph of the closed loop evaluates each of the law's state methods.
BUILDS = {"initial_state": ("zoh", loop.initial_state_function),
          "state_rate": ("continuous", loop.closed_loop_function),
          "state_update": ("zoh", loop.controller_sample_function)}


@pytest.mark.parametrize("method", sorted(BUILDS))
def test_a_state_method_that_returns_no_value_per_state_is_named(method, monkeypatch):
    class Broken(IntegralBC):
        name = f"bc_broken_{method}"  # its own name: assemblies are cached by structure
    setattr(Broken, method, lambda self, *args: ca.SX.zeros(2))
    monkeypatch.setitem(LAWS.all(), Broken.name, _instance(Broken, Law))
    control, build = BUILDS[method]
    scenario = wmrgen.Scenario(values={"controller.law": Broken.name, "controller.ndob": False,
                                       "time.control": control})
    with pytest.raises(ComponentError, match=rf"law {Broken.name}: {method}\(\) must return 1 "
                                             r"value\(s\), one per state \(integral_e_D\)"):
        build(scenario.assembly)
