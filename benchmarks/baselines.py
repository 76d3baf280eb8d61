"""What a user would pick instead of wmrgen, on the same model (benchmark baselines).

The right-hand side is the independent plain-numpy model of the tests
(tests/reference_model.py), so every baseline integrates the same equations.
"""

from __future__ import annotations

import numpy as np
import reference_model as rm


def initial_state(scenario) -> np.ndarray:
    pose = np.array(scenario.initial_pose, dtype=float)
    return np.concatenate([pose, -scenario["observer.L"] * pose[:2]])


def grid(scenario) -> np.ndarray:
    return np.arange(scenario.n_steps + 1) * scenario.dt


def python_rk4(scenario) -> np.ndarray:
    """Idiomatic Python RK4 at the scenario's dt; returns the final state."""
    model = rm.model_from_scenario(scenario)
    x, dt = initial_state(scenario), scenario.dt
    f = lambda t, X: rm.closed_loop_rate(t, X, model)
    for k in range(scenario.n_steps):
        x = rm.rk4_step(f, k * dt, x, dt)
    return x


def scipy_lsoda(scenario, rtol: float = 1e-8, atol: float = 1e-10) -> np.ndarray:
    """scipy.integrate.solve_ivp with LSODA; returns the final state."""
    from scipy.integrate import solve_ivp

    model = rm.model_from_scenario(scenario)
    t = grid(scenario)
    solution = solve_ivp(lambda tau, X: rm.closed_loop_rate(tau, X, model), (t[0], t[-1]),
                         initial_state(scenario), method="LSODA", t_eval=t, rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"LSODA failed: {solution.message}")
    return solution.y[:, -1]


def python_control(scenario, rtol: float = 1e-8, atol: float = 1e-10) -> np.ndarray:
    """python-control's input_output_response of a nonlinear system with a Python
    right-hand side (its default RK45); returns the final state."""
    import control as ct

    model = rm.model_from_scenario(scenario)
    system = ct.nlsys(lambda t, X, u, params: rm.closed_loop_rate(t, X, model), None,
                      states=5, inputs=0, outputs=5, name="wmr")
    t = grid(scenario)
    response = ct.input_output_response(system, t, 0, initial_state(scenario),
                                        solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    return np.asarray(response.states)[:, -1]
