"""Closed loop and its fixed-step RK4 integrator in the two modes of reading R6.

The closed-loop state is X = (x, y, theta, z_x, z_y) (:data:`STATE_NAMES`); the
parameters are the runtime vector p (:data:`PARAMETER_NAMES`). Time is
t = k dt with the step counter k carried through the integrator, so the grid
is exact and time cannot stand still inside a horizon.

``continuous``: control and observer are re-evaluated at every RK4 stage (RK4
of the whole closed-loop ODE). ``zoh``: at each sample the controller reads the
pose, computes u from the current estimate and holds it while RK4 integrates
the plant; the observer is the discrete update of :mod:`wmrgen.observer`.
"""

from __future__ import annotations

import casadi as ca

from . import laws, observer
from .normaliser import normalise
from .parameters import (CONTROL_MODES, N_PARAMETERS, PARAMETER_NAMES,
                         PATH_PARAMETER_NAMES, SIGNAL_NAMES, STATE_NAMES)
from .plant import disturbance, plant_rhs
from .reference import path_velocity, reference_from
from .tracking import posture_error_along

N_STATES = len(STATE_NAMES)
N_SIGNALS = len(SIGNAL_NAMES)
#: Horizon chunk lengths generated per mode; a run of any length is a sum of these.
CHUNK_LENGTHS = (1000, 100, 10, 1)


def unpack(p) -> dict:
    """Named scalars of the parameter vector p."""
    return {name: p[i] for i, name in enumerate(PARAMETER_NAMES)}


def path_vector(prm: dict):
    return ca.vertcat(*(prm[name] for name in PATH_PARAMETER_NAMES))


def control(t, pose, d_hat, prm: dict) -> dict:
    """Control u = eta + compensate * mu d_hat (eq 11) and the signals it uses.

    eta is eq (6) when use_bflbc = 1 and eq (5) when it is 0. Returns a dict
    with ``u`` (2), ``ref`` (x_d, y_d, theta_d, v_r, w_r), ``e`` (3), ``e_D_norm``.
    """
    t_sym = ca.SX.sym("t_ref")  # AD needs a symbol; substitute the stage time after
    position, velocity, acceleration = (ca.substitute(x, t_sym, t)
                                        for x in path_velocity(t_sym, path_vector(prm)))
    ref = reference_from(position, velocity, acceleration)
    v_r, w_r = ref[3], ref[4]
    e, cos_e, sin_e = posture_error_along(pose, ref[0:2], velocity)  # = posture_error(pose, ref[0:3])
    n = normalise(e[0], prm["E"], prm["slope"])
    eta_bflbc = laws.bflbc_law(t, e, n, v_r, w_r, prm["kD"], prm["kL"], prm["ktheta"], prm["T"],
                               (cos_e, sin_e))
    eta_bc = laws.bc_law(e, v_r, w_r, prm["k1"], prm["k2"], prm["k3"], (cos_e, sin_e))
    eta = prm["use_bflbc"] * eta_bflbc + (1 - prm["use_bflbc"]) * eta_bc
    u = eta + laws.compensation(pose[2], d_hat, prm["r"], prm["cx"], prm["cy"], prm["compensate"])
    return {"u": u, "ref": ref, "e": e, "e_D_norm": n}


def observer_gain(mode: str, prm: dict):
    """p(xi) = gain xi: L in continuous mode, beta = (1 - exp(-L dt)) / dt in zoh."""
    if mode == "continuous":
        return prm["L"]
    return observer.discrete_gains(prm["L"], prm["dt"])[1]


def closed_loop_rhs(t, X, prm: dict):
    """X' of the continuous closed loop: plant eq (1) and observer eq (9)."""
    pose, z = X[0:3], X[3:5]
    d_hat = observer.estimate(z, pose[0:2], prm["L"])
    u = control(t, pose, d_hat, prm)["u"]
    return ca.vertcat(plant_rhs(pose, u, prm["r"], prm["disturbance_scale"]),
                      observer.z_rate(z, pose[0:2], pose[2], u, prm["r"], prm["L"]))


def rk4(f, t, x, dt):
    """One classical RK4 step of x' = f(t, x)."""
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def signals(t, X, mode: str, prm: dict):
    """Signals at one grid point, in :data:`SIGNAL_NAMES` order, and the control u."""
    pose, z = X[0:3], X[3:5]
    d_hat = observer.estimate(z, pose[0:2], observer_gain(mode, prm))
    c = control(t, pose, d_hat, prm)
    d = disturbance(pose[2], c["u"], prm["disturbance_scale"])
    y = ca.vertcat(t, pose, c["u"], c["ref"], c["e"], c["e_D_norm"], d, d_hat)
    return y, c["u"]


def held_plant_step(pose, u, prm: dict):
    """Pose after one RK4 step of length dt of the plant with u held (zoh mode)."""
    plant = lambda tau, s: plant_rhs(s, u, prm["r"], prm["disturbance_scale"])
    return rk4(plant, 0, pose, prm["dt"])


def sampled_observer_update(z, pose, u, prm: dict):
    """z_{k+1} of the discrete observer from the sample's pose and held input (zoh mode)."""
    return observer.discrete_update(z, pose[0:2], pose[2], u, prm["r"], prm["L"], prm["dt"])


def step(X, k, prm: dict, mode: str):
    """(X_{k+1}, signals at grid point k) for one step of length dt from t = k dt."""
    dt = prm["dt"]
    t = k * dt
    y, u_k = signals(t, X, mode, prm)
    if mode == "continuous":
        X_next = rk4(lambda tau, x: closed_loop_rhs(tau, x, prm), t, X, dt)
    else:
        pose, z = X[0:3], X[3:5]
        X_next = ca.vertcat(held_plant_step(pose, u_k, prm), sampled_observer_update(z, pose, u_k, prm))
    return X_next, y


def _symbols():
    X = ca.SX.sym("X", N_STATES)
    k = ca.SX.sym("k")
    p = ca.SX.sym("p", N_PARAMETERS)
    return X, k, p


def step_function(mode: str) -> ca.Function:
    """``step_<mode>(X[5], k, p) -> (X_next[5], y[19])``: one step from t = k dt."""
    if mode not in CONTROL_MODES:
        raise ValueError(f"unknown control mode {mode!r}; expected one of {CONTROL_MODES}")
    X, k, p = _symbols()
    X_next, y = step(X, k, unpack(p), mode)
    return ca.Function(f"step_{mode}", [X, k, p], ca.cse([X_next, y]),
                       ["X", "k", "p"], ["X_next", "y"])


def simulator_function(inner: ca.Function, n: int, m: int, name: str) -> ca.Function:
    """``name(X0, k0, p) -> (X[5 x n], y[19 x n])`` from ``inner``, the m-step
    simulator (or the step itself, m = 1), called n / m times.

    Column j of y holds the signals at grid point k0 + j; column j of X the
    state at grid point k0 + j + 1. Every call reads the one parameter vector
    p: no per-step copy or broadcast of it.
    """
    X0, k0, p = ca.MX.sym("X0", N_STATES), ca.MX.sym("k0"), ca.MX.sym("p", N_PARAMETERS)
    X, states, outputs = X0, [], []
    for j in range(n // m):
        chunk_states, chunk_signals = inner(X, k0 + j * m, p)
        X = chunk_states[:, -1]
        states.append(chunk_states)
        outputs.append(chunk_signals)
    return ca.Function(name, [X0, k0, p], [ca.horzcat(*states), ca.horzcat(*outputs)],
                       ["X0", "k0", "p"], ["X", "y"])


def simulator_functions(step_fn: ca.Function) -> list[ca.Function]:
    """The horizon simulators of :data:`CHUNK_LENGTHS`, longest first, each
    nesting the next shorter one (1, 10, 100, 1000 steps), so the generated code
    holds each level once."""
    mode = step_fn.name().removeprefix("step_")
    simulators, inner, m = {}, step_fn, 1
    for n in sorted(CHUNK_LENGTHS):
        inner = simulators[n] = simulator_function(inner, n, m, f"simulate_{mode}_{n}")
        m = n
    return [simulators[n] for n in CHUNK_LENGTHS]


def initial_state_function(mode: str) -> ca.Function:
    """``initial_state_<mode>(pose0[3], p) -> X0[5]`` with z0 = -p(xi0), so d_hat(0) = 0 (R2)."""
    pose, p = ca.SX.sym("pose0", 3), ca.SX.sym("p", N_PARAMETERS)
    z0 = -observer_gain(mode, unpack(p)) * pose[0:2]
    return ca.Function(f"initial_state_{mode}", [pose, p], [ca.vertcat(pose, z0)],
                       ["pose0", "p"], ["X0"])


def closed_loop_function() -> ca.Function:
    """``closed_loop(t, X[5], p) -> X_dot[5]``, the continuous closed-loop ODE."""
    t = ca.SX.sym("t")
    X, _, p = _symbols()
    return ca.Function("closed_loop", [t, X, p], [closed_loop_rhs(t, X, unpack(p))],
                       ["t", "X", "p"], ["X_dot"])


def closed_loop_jacobian_function() -> ca.Function:
    """``closed_loop_jacobian(t, X[5], p) -> A_cl[5x5]`` = d X_dot / d X (continuous loop)."""
    t = ca.SX.sym("t")
    X, _, p = _symbols()
    jacobian = ca.densify(ca.jacobian(closed_loop_rhs(t, X, unpack(p)), X))
    return ca.Function("closed_loop_jacobian", [t, X, p], [jacobian], ["t", "X", "p"], ["A_cl"])


def control_function() -> ca.Function:
    """``control(t, pose[3], d_hat[2], p) -> (u[2], e[3], e_D_norm)``, eq (5)/(6) + (11)."""
    t, pose, d_hat = ca.SX.sym("t"), ca.SX.sym("pose", 3), ca.SX.sym("d_hat", 2)
    p = ca.SX.sym("p", N_PARAMETERS)
    c = control(t, pose, d_hat, unpack(p))
    return ca.Function("control", [t, pose, d_hat, p], [c["u"], c["e"], c["e_D_norm"]],
                       ["t", "pose", "d_hat", "p"], ["u", "e", "e_D_norm"])

