"""The closed loop of one structure and its fixed-step RK4 integrator (reading R6).

The state is X = (x, y, theta, s, z) with s the plant's own states (none for
the kinematic plant) and z the observer's; the parameters are the
structure's runtime vector p. The plant moves point C by eq (1) with the
velocity it achieves (the command itself on the kinematic plant). Time is t = k dt with the step counter
k carried through the integrator, so the grid is exact and time cannot stand
still inside a horizon.

``continuous``: control and observer are re-evaluated at every RK4 stage (RK4
of the whole closed-loop ODE). ``zoh``: at each sample the controller reads the
pose, computes u from the current estimate and holds it while RK4 integrates
the plant (or the plant solves its states over the sample itself,
``Plant.held``); the observer takes its discrete update at the same samples.
"""

from __future__ import annotations

import casadi as ca

from ..errors import ComponentError
from ..spec import Signal
from . import _time
from ._component import LawContext, Values
from ._structure import Assembly
from ._plant import DISTURBANCE_SCALE, R, disturbance, plant_rhs
from .plants import R_OFFSET
from ._reference import REFERENCE_NAMES, reference
from ._tracking import posture_error_along

#: Horizon chunk lengths generated per structure; a run of any length is a sum of these.
CHUNK_LENGTHS = (1000, 100, 10, 1)


def _scale(a: Assembly, prm: Values):
    return prm[DISTURBANCE_SCALE] if a.structure.slip else 0.0


def control(a: Assembly, t, pose, d_hat, prm: Values, state=None, ref=None) -> dict:
    """Control u = eta (+ mu d_hat, eq 11), shaped by eq (S1)-(S3) where the structure
    shapes its command, and the signals it uses.

    ``state`` holds the controller's own states (:attr:`Assembly.controller_states`:
    the law's, then the shaper's). Returns a dict with ``u`` (2), ``ref`` (a
    Reference), ``e`` (3), ``recorded`` (the law's and the shaper's own signals by
    name, their states among them), ``context`` (the :class:`LawContext`, for the
    law's state rate or update) and ``shaped`` (the shaper's next state, or empty).
    ``ref``: a :class:`Reference` given from outside (a planner's) instead of the path's.
    """
    ref = reference(a.path, t, prm) if ref is None else ref
    e, cos_e, sin_e = posture_error_along(pose, ref.position, ref.velocity)
    d_hat = a.observer.used(d_hat, prm)
    state = ca.SX(0, 1) if state is None else state
    n_law = len(a.law.states)
    context = LawContext(t, pose, ref, e, cos_e, sin_e, d_hat, a.structure.compensate, prm,
                         state=state[:n_law])
    u = law_output(a.law, context)
    if a.composite is not None:
        u = u + a.composite.compensation(pose[2], d_hat, prm)
    recorded = dict(context.recorded)
    shaped = ca.SX(0, 1)
    if a.shaper is not None:
        recorded.update({"v_demand": u[0], "w_demand": u[1]})
        u, shaped = a.shaper.shape(u, state[n_law:], prm)
    recorded.update({s.name: state[i] for i, s in enumerate(a.controller_states)})
    return {"u": u, "ref": ref, "e": e, "recorded": recorded, "context": context,
            "shaped": shaped}


def law_states_value(law, method: str, value) -> ca.SX:
    """``value``, what the law's ``method`` returned, checked: one value per state."""
    n = len(law.states)
    if isinstance(value, (ca.SX, ca.DM, int, float)) and ca.SX(value).shape == (n, 1):
        return ca.SX(value)
    got = getattr(value, "shape", type(value).__name__)
    raise ComponentError(f"law {law.name}: {method}() must return {n} value(s), one per "
                         f"state ({', '.join(s.name for s in law.states)}), got {got}")


def law_state_rate(a: Assembly, c: dict) -> ca.SX:
    """The law's state rate at the evaluation of ``c`` (continuous mode), checked."""
    if not a.law.states:
        return ca.SX(0, 1)
    return law_states_value(a.law, "state_rate", a.law.state_rate(c["context"]))


def controller_state_next(a: Assembly, c: dict, dt) -> ca.SX:
    """The controller's own states after the sample of ``c`` (:func:`control`): the
    law's update, then the shaper's (the wheel speeds it sent)."""
    law = (law_states_value(a.law, "state_update", a.law.state_update(c["context"], dt))
           if a.law.states else ca.SX(0, 1))
    return ca.vertcat(law, c["shaped"])


def controller_initial_state(a: Assembly, prm: Values) -> ca.SX:
    """The controller's own states at t = 0: the law's, then the shaper's."""
    shaper = a.shaper.initial_state(prm) if a.shaper is not None else ca.SX(0, 1)
    law = (law_states_value(a.law, "initial_state", a.law.initial_state(prm))
           if a.law.states else ca.SX(0, 1))
    return ca.vertcat(law, shaper)


def law_output(law, context: LawContext) -> ca.SX:
    """The law's u at ``context``, checked: a 2 x 1 expression, and every declared
    signal recorded (and no other)."""
    u = law.control(context)
    if not isinstance(u, (ca.SX, ca.DM)) or u.shape != (2, 1):
        shape = getattr(u, "shape", type(u).__name__)
        raise ComponentError(f"law {law.name}: control() must return a 2 x 1 casadi.SX "
                             f"(v, w), got {shape}")
    declared = [s.name for s in law.signals]
    if sorted(context.recorded) != sorted(declared):
        raise ComponentError(f"law {law.name}: recorded signals {sorted(context.recorded)} "
                             f"differ from its declared signals {declared}")
    return ca.SX(u)


def pose_rate(a: Assembly, pose, u_achieved, prm: Values):
    """Point C's pose rate, eq (1), with the achieved velocity and its slip, eq (2)-(4)."""
    return plant_rhs(pose, u_achieved, plant_r(a, prm), _scale(a, prm), a.structure.slip)


def plant_r(a: Assembly, prm: Values):
    """The robot's own r [m]: robot.r (the controller's) plus the plant's offset, where
    the plant declares one (model mismatch; the kinematic plant is the paper's model)."""
    return prm[R] + prm[R_OFFSET] if R_OFFSET in a.plant.parameters else prm[R]


def closed_loop_rhs(a: Assembly, t, X, prm: Values):
    """X' of the continuous closed loop: plant eq (1), the plant's states, observer eq (9)."""
    pose, s, z, q, _ = a.split(X)  # no sensor in this mode (Sensor.validate)
    d_hat = a.observer.estimate(z, pose[0:2], prm, "continuous", prm[_time.DT])
    c = control(a, t, pose, d_hat, prm, q)  # no shaper in this mode (CommandShaper.validate)
    u = c["u"]
    achieved = a.plant.achieved(s, u, prm)
    observed = achieved if a.structure.observer_input == "achieved" else u
    q_rate = law_state_rate(a, c)
    return ca.vertcat(pose_rate(a, pose, achieved, prm),
                      a.plant.rate(s, u, prm), a.observer.rate(z, pose, observed, prm), q_rate)


def rk4(f, t, x, dt, t_next=None):
    """One classical RK4 step of x' = f(t, x); ``t_next`` is the time of the last stage
    (default t + dt: the closed loop's grid gives (k + 1) dt, the next step's t)."""
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt if t_next is None else t_next, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def sample(a: Assembly, k, X, prm: Values, t=None) -> dict:
    """The loop at grid point k (t = k dt): ``y``, the signals in :func:`graph_signals`
    order (each read from its declared source, :func:`read`); ``u``, the control;
    ``measured``, the pose the controller read; ``buffer``, the sensor's delayed
    measurements after this sample.

    The controller (law, compensation, observer) sees the measured pose; the
    recorded pose and posture errors are the true ones. ``t`` given (continuous mode,
    no sensor) replaces k dt.
    """
    t = k * prm[_time.DT] if t is None else t
    pose, s, z, q, buffer = a.split(X)
    measured, buffer = a.sensor.read(pose, buffer, k, prm) if a.sensor.active else (pose, buffer)
    d_hat = a.observer.estimate(z, measured[0:2], prm, a.structure.control, prm[_time.DT])
    c = control(a, t, measured, d_hat, prm, q)
    q_next = controller_state_next(a, c, prm[_time.DT])
    e = c["e"] if not a.sensor.active else posture_error_along(pose, c["ref"].position,
                                                               c["ref"].velocity)[0]
    achieved = achieved_at(a, s, c["u"], prm)
    d = (disturbance(pose[2], achieved, prm[DISTURBANCE_SCALE]) if a.structure.slip
         else ca.SX.zeros(2))
    values = {"t": t, "pose": pose, "u": c["u"], "ref": c["ref"].vector(), "e": e,
              "d": d, "d_hat": d_hat, "sensor": measured}
    recorded = {"law": c["recorded"], "plant": a.plant.recorded(s, c["u"], achieved, prm)}
    y = ca.vertcat(*(read(sig, values, recorded) for sig in graph_signals(a)))
    return {"y": y, "u": c["u"], "measured": measured, "buffer": ca.vertcat(q_next, buffer)}


def graph_signals(a: Assembly) -> tuple[Signal, ...]:
    """The signals the graphs compute: all, but an external plant's own (the
    simulator reads those from the plant; they come last)."""
    return tuple(s for s in a.signals if not (a.plant.external and s.source == "plant"))


def controller_sample_function(a: Assembly) -> ca.Function:
    """``controller_sample(X, k, p) -> (state_next, y)``: the sampled controller at grid
    point k from X = (pose, z, delayed measurements): the controller's next state (the
    observer's and the sensor's, X[3:] of the next sample) and the graph's signals
    there (:func:`graph_signals`), for a plant simulated outside the graphs."""
    X, k = ca.SX.sym("X", a.n_states), ca.SX.sym("k")
    p, prm = a.symbols()
    at = sample(a, k, X, prm)
    _, _, z, _, _ = a.split(X)
    z_next = a.observer.update(z, at["measured"], at["u"], prm, prm[_time.DT])
    outputs = ca.cse([ca.densify(ca.vertcat(z_next, at["buffer"])), ca.densify(at["y"])])
    return ca.Function("controller_sample", [X, k, p], outputs, ["X", "k", "p"],
                       ["state_next", "y"])


def controller_observe_function(a: Assembly) -> ca.Function:
    """``controller_observe(X, k, u_obs, p) -> state_next``: the controller's next state
    as :func:`controller_sample_function` gives it, with the observer reading ``u_obs``,
    the velocity the robot achieved over the sample (``observer.input = "achieved"``
    on a plant simulated outside the graphs: its measured wheel speeds)."""
    X, k, u_obs = ca.SX.sym("X", a.n_states), ca.SX.sym("k"), ca.SX.sym("u_obs", 2)
    p, prm = a.symbols()
    at = sample(a, k, X, prm)
    _, _, z, _, _ = a.split(X)
    z_next = a.observer.update(z, at["measured"], u_obs, prm, prm[_time.DT])
    return ca.Function("controller_observe", [X, k, u_obs, p],
                       [ca.densify(ca.vertcat(z_next, at["buffer"]))],
                       ["X", "k", "u_obs", "p"], ["state_next"])


def achieved_at(a: Assembly, s, u, prm: Values):
    """The velocity the plant achieves from a grid point: at that instant (continuous
    mode), or its mean over the sample that starts there (zoh mode, where the plant
    solves the sample itself): the velocity eq (1) and the slip act with."""
    if a.structure.control == "zoh":
        held = a.plant.held(s, u, prm, prm[_time.DT])
        if held is not None:
            return held[0]
    return a.plant.achieved(s, u, prm)


def read(signal: Signal, values: dict, recorded: dict):
    """The expression of ``signal``: element ``index`` of ``values[source]`` (the
    closed loop's quantities by :data:`~wmrgen.spec.SOURCES` name), the scalar
    ``values["t"]``, or the value the law or the plant recorded under the
    signal's name (``recorded[source][name]``)."""
    if signal.source in ("law", "plant"):
        if signal.name not in recorded[signal.source]:
            raise ComponentError(f"{signal.source} signal {signal.name} is declared but not "
                                 "recorded")
        return recorded[signal.source][signal.name]
    value = values[signal.source]
    if signal.index is None:
        return value
    if signal.index >= value.numel():
        raise ComponentError(f"signal {signal.name} is element {signal.index} of "
                             f"{signal.source}, which has {value.numel()}")
    return value[signal.index]


def held_plant_step(a: Assembly, pose, s, u, prm: Values, with_mean: bool = False):
    """(pose, plant state) after one step of length dt with u held (zoh mode): RK4 of
    eq (1) with the plant's mean achieved velocity where it solves its states over
    the sample (``Plant.held``), else RK4 of pose and state together. ``with_mean``
    adds the mean achieved velocity over the sample (what wheel encoders measure:
    the second element of ``held``, or RK4 of its integral alongside)."""
    dt = prm[_time.DT]
    held = a.plant.held(s, u, prm, dt)
    if held is not None:
        mean, s_next = held
        pose_next = rk4(lambda tau, x: pose_rate(a, x, mean, prm), 0, pose, dt)
        return (pose_next, s_next, mean) if with_mean else (pose_next, s_next)
    n = 3 + s.numel()

    def joint(tau, x):
        achieved = a.plant.achieved(x[3:n], u, prm)
        rate = ca.vertcat(pose_rate(a, x[0:3], achieved, prm), a.plant.rate(x[3:n], u, prm))
        return ca.vertcat(rate, achieved) if with_mean else rate

    X = ca.vertcat(pose, s, ca.SX.zeros(2)) if with_mean else ca.vertcat(pose, s)
    h = dt / a.plant.substeps
    for _ in range(a.plant.substeps):
        X = rk4(joint, 0, X, h)
    return (X[0:3], X[3:n], X[n:] / dt) if with_mean else (X[0:3], X[3:n])


def step(a: Assembly, X, k, prm: Values):
    """(X_{k+1}, signals at grid point k) for one step of length dt from t = k dt."""
    dt = prm[_time.DT]
    t = k * dt
    at = sample(a, k, X, prm)
    u_k = at["u"]
    if a.structure.control == "continuous":  # the last stage at the next grid time
        X_next = rk4(lambda tau, x: closed_loop_rhs(a, tau, x, prm), t, X, dt, (k + 1) * dt)
    else:
        pose, s, z, _, _ = a.split(X)
        if a.structure.observer_input == "achieved":
            pose_next, s_next, observed = held_plant_step(a, pose, s, u_k, prm, with_mean=True)
        else:
            (pose_next, s_next), observed = held_plant_step(a, pose, s, u_k, prm), u_k
        X_next = ca.vertcat(pose_next, s_next,
                            a.observer.update(z, at["measured"], observed, prm, dt), at["buffer"])
    return X_next, at["y"]


def step_function(a: Assembly) -> ca.Function:
    """``step(X, k, p) -> (X_next, y)``: one step from t = k dt."""
    X, k = ca.SX.sym("X", a.n_states), ca.SX.sym("k")
    p, prm = a.symbols()
    X_next, y = step(a, X, k, prm)
    outputs = ca.cse([ca.densify(X_next), ca.densify(y)])  # a line's w_r is a structural 0
    return ca.Function("step", [X, k, p], outputs, ["X", "k", "p"], ["X_next", "y"])


def timed_parts(a: Assembly, path_only: bool = False) -> tuple[ca.Function, ca.Function]:
    """``(timed(t, p) -> R, untimed(X, R, p) -> (X_dot, y))``: the continuous loop's rate
    and its signals at time t, split where they depend on t and p alone. ``R`` holds
    those parts (the reference and what the law derives from it: v_r, w_r, the heading
    of the path, the gain's ramp), found in the graph by CasADi's extract_parametric;
    ``untimed`` is the rest. In zoh mode R is empty (the reference is read once per
    sample anyway) and ``untimed`` is not used. ``path_only``: R holds only what
    depends on t and the path's parameters (the reference itself), so that runs that
    differ in any other key share it (the batch's tables)."""
    tau, X = ca.SX.sym("t"), ca.SX.sym("X", a.n_states)
    p, prm = a.symbols()
    empty = ca.SX(0, 1)
    if a.structure.control != "continuous":
        return (ca.Function("timed", [tau, p], [empty], ["t", "p"], ["R"]),
                ca.Function("untimed", [X, empty, p], [ca.SX(0, 1), ca.SX(0, 1)],
                            ["X", "R", "p"], ["X_dot", "y"]))
    rate, y = closed_loop_rhs(a, tau, X, prm), sample(a, None, X, prm, t=tau)["y"]
    joint = ca.cse(ca.vertcat(rate, y))  # one node per value, so each part is found once
    keys = {q.key for q in a.path.parameters}
    par = [p[i] for i, e in enumerate(a.entries) if e.parameter.key in keys] if path_only else [p]
    (rest,), symbols, parts = ca.extract_parametric([joint], ca.vertcat(tau, *par))
    timed = [ca.depends_on(part, tau) for part in parts]
    # the parts of p alone go back in place: the horizon hoists them once (see hoisted)
    rest = ca.substitute([rest], [s for s, t in zip(symbols, timed) if not t],
                         [e for e, t in zip(parts, timed) if not t])[0]
    if ca.depends_on(rest, tau):  # t itself (a signal), which is no operation to extract
        symbols, parts, timed = [*symbols, ca.SX.sym("t_")], [*parts, tau], [*timed, True]
        rest = ca.substitute(rest, tau, symbols[-1])
    R = ca.vertcat(*(s for s, t in zip(symbols, timed) if t)) if any(timed) else empty
    values = ca.vertcat(*(e for e, t in zip(parts, timed) if t)) if any(timed) else empty
    n = rate.numel()
    return (ca.Function("timed", [tau, p], [ca.densify(values)], ["t", "p"], ["R"]),
            ca.Function("untimed", [X, R, p], [ca.densify(rest[:n]), ca.densify(rest[n:])],
                        ["X", "R", "p"], ["X_dot", "y"]))


def rk4_given(untimed: ca.Function, X, R, p, dt):
    """(X_next, y): one RK4 step of :func:`rk4` with the time-only parts R = (R at t, at
    t + dt/2, at (k + 1) dt) given (:func:`timed_parts`), the signals from stage 1."""
    R_t, R_h, R_n = R
    f = lambda x, r: untimed(x, r, p)[0]
    k1, y = untimed(X, R_t, p)
    k2 = f(X + dt / 2 * k1, R_h)
    k3 = f(X + dt / 2 * k2, R_h)
    k4 = f(X + dt * k3, R_n)
    return X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), y


def carried_step_functions(a: Assembly) -> tuple[ca.Function, ca.Function]:
    """``(timed_at(k, p) -> R, carried_step(X, R, k, p) -> (X_next, R_next, y))``: the
    step of :func:`step_function` with the parts of the loop that depend on time alone
    (:func:`timed_parts`) evaluated once per distinct time: R at t = k dt comes in,
    R at t + dt/2 serves stages 2 and 3, and R at (k + 1) dt serves stage 4 and goes
    out for the next step's stage 1 and signals. Two evaluations per step where the
    plain step makes three; the same operations on the same values otherwise, so
    the simulators stay bit-identical to ``step``. In zoh mode R is empty."""
    timed, untimed = timed_parts(a)
    X, k = ca.SX.sym("X", a.n_states), ca.SX.sym("k")
    R = ca.SX.sym("R", timed.size1_out(0))
    p, prm = a.symbols()
    dt = prm[_time.DT]
    at_grid = ca.Function("timed_at", [k, p], [timed(k * dt, p)], ["k", "p"], ["R"])
    if a.structure.control != "continuous":
        X_next, y = step(a, X, k, prm)
        R_next = ca.SX(0, 1)
    else:
        R_half, R_next = timed(k * dt + dt / 2, p), timed((k + 1) * dt, p)
        X_next, y = rk4_given(untimed, X, (R, R_half, R_next), p, dt)
    outputs = ca.cse([ca.densify(X_next), ca.densify(R_next), ca.densify(y)])
    return at_grid, ca.Function("carried_step", [X, R, k, p], outputs, ["X", "R", "k", "p"],
                                ["X_next", "R_next", "y"])


def table_step_functions(a: Assembly) -> tuple[ca.Function, ca.Function]:
    """``(tables(k, p) -> (R_grid, R_half), given_step(X, R_t, R_h, R_n, k, p) -> (X_next,
    y))``: the continuous step with the reference (:func:`timed_parts`, path only) read
    from tables of the grid times k dt and the half steps k dt + dt/2, for a batch
    whose runs share the path: the kernel tabulates it once per call for all runs.
    The same operations on the same values as :func:`step_function`'s step, so a
    batch is bit-identical whether it reads the tables or not. Continuous mode only."""
    timed, untimed = timed_parts(a, path_only=True)
    X, k = ca.SX.sym("X", a.n_states), ca.SX.sym("k")
    n = timed.size1_out(0)
    R_t, R_h, R_n = (ca.SX.sym(name, n) for name in ("R_t", "R_h", "R_n"))
    p, prm = a.symbols()
    dt = prm[_time.DT]
    tables = ca.Function("tables", [k, p], [timed(k * dt, p), timed(k * dt + dt / 2, p)],
                         ["k", "p"], ["R_grid", "R_half"])
    X_next, y = rk4_given(untimed, X, (R_t, R_h, R_n), p, dt)
    outputs = ca.cse([ca.densify(X_next), ca.densify(y)])
    return tables, ca.Function("given_step", [X, R_t, R_h, R_n, k, p], outputs,
                               ["X", "R_t", "R_h", "R_n", "k", "p"], ["X_next", "y"])


def hoisted(step_fn: ca.Function) -> tuple[ca.Function, ca.Function]:
    """``(derived(p) -> q, step_core(..., p, q) -> outputs)``: ``step_fn`` (its last input
    is p) with its parameter-only subexpressions (the normaliser centre's atanh,
    dt / 6, ...) moved into ``derived``, evaluated once per horizon instead of once
    per step.

    The same operations on the same values: the simulators stay bit-identical.
    """
    inputs = step_fn.sx_in()
    p = inputs[-1]
    outputs, symbols, parametric = ca.extract_parametric(step_fn.call(inputs), p)
    q = ca.vertcat(*symbols) if symbols else ca.SX(0, 1)
    derived = ca.Function("derived", [p], [ca.densify(ca.vertcat(*parametric))
                                           if parametric else ca.SX(0, 1)], ["p"], ["q"])
    core = ca.Function("step_core", [*inputs, q], outputs, [*step_fn.name_in(), "q"],
                       step_fn.name_out())
    return derived, core


def simulation_functions(a: Assembly, hoist: bool = True) -> tuple[ca.Function, ...]:
    """``(timed_at(k, p) -> R, derived(p) -> q, step_core(X, R, k, p, q) -> (X_next, R_next,
    y))``: what a run is simulated from. :func:`carried_step_functions`' step with its
    parameter-only parts moved into ``derived`` (:func:`hoisted`), evaluated once per
    run. The compiled library loops over ``step_core`` in C (codegen's simulate
    template); CasADi's VM runs :func:`simulator_functions` of the same three.
    (``hoist=False`` keeps every parameter-only subexpression in the step: the
    benchmark's lever.)"""
    at_grid, step_fn = carried_step_functions(a)
    if hoist:
        derived, core = hoisted(step_fn)
    else:
        X, R, k, p = step_fn.sx_in()
        derived = ca.Function("derived", [p], [ca.SX(0, 1)], ["p"], ["q"])
        core = ca.Function("step_core", [X, R, k, p, ca.SX.sym("q", 0)],
                           step_fn.call([X, R, k, p]), [*step_fn.name_in(), "q"],
                           step_fn.name_out())
    return at_grid, derived, core


def simulator_function(inner: ca.Function, n: int, m: int, name: str) -> ca.Function:
    """``name(X0, R0, k0, p, q) -> (X[n_states x n], R, y[n_signals x n])`` from ``inner``,
    the m-step simulator (or the step core, m = 1), called n / m times.

    Column j of y holds the signals at grid point k0 + j; column j of X the
    state at grid point k0 + j + 1; R goes in at k0 and comes out at k0 + n (the
    parts of the loop that depend on time alone, :func:`carried_step_functions`).
    Every call reads the one parameter vector p and its derived values q: no
    per-step copy or broadcast of them.
    """
    X0 = ca.MX.sym("X0", inner.size1_in(0))
    R = ca.MX.sym("R0", inner.size1_in(1))
    k0, p, q = ca.MX.sym("k0"), ca.MX.sym("p", inner.size1_in(3)), ca.MX.sym("q", inner.size1_in(4))
    X, R0, states, outputs = X0, R, [], []
    for j in range(n // m):
        chunk_states, R, chunk_signals = inner(X, R, k0 + j * m, p, q)
        X = chunk_states[:, -1]
        states.append(chunk_states)
        outputs.append(chunk_signals)
    return ca.Function(name, [X0, R0, k0, p, q], [ca.horzcat(*states), R, ca.horzcat(*outputs)],
                       ["X0", "R0", "k0", "p", "q"], ["X", "R", "y"])


def chunk_plan(n_points: int) -> list[int]:
    """Chunk lengths, longest first, that add up to ``n_points``."""
    plan = []
    for length in CHUNK_LENGTHS:
        count, n_points = divmod(n_points, length)
        plan += [length] * count
    return plan


def simulator_name(n: int) -> str:
    """Name of the ``n``-step horizon simulator."""
    return f"simulate_{n}"


def simulator_functions(functions: tuple[ca.Function, ...]) -> list[ca.Function]:
    """The horizon simulators ``simulate_n(X0, k0, p) -> (X, y)`` of :data:`CHUNK_LENGTHS`,
    longest first, from :func:`simulation_functions`' ``(timed_at, derived, step_core)``:
    CasADi functions that nest the next shorter one (1, 10, 100, 1000 steps), for the
    VM, which would spend a Python call per step on ``step_core`` alone."""
    at_grid, derived, inner = functions
    cores, m = {}, 1
    for n in sorted(CHUNK_LENGTHS):
        inner = cores[n] = simulator_function(inner, n, m, f"{simulator_name(n)}_core")
        m = n
    X0, k0 = ca.MX.sym("X0", inner.size1_in(0)), ca.MX.sym("k0")
    p = ca.MX.sym("p", inner.size1_in(3))
    public = []
    for n in CHUNK_LENGTHS:
        X, _, y = cores[n](X0, at_grid(k0, p), k0, p, derived(p))
        public.append(ca.Function(simulator_name(n), [X0, k0, p], [X, y], ["X0", "k0", "p"],
                                  ["X", "y"]))
    return public


def initial_state_function(a: Assembly) -> ca.Function:
    """``initial_state(pose0[3], p) -> X0``: the plant's states at their start (the robot
    at rest) and the observer started so that d_hat(0) = 0 (R2)."""
    pose = ca.SX.sym("pose0", 3)
    p, prm = a.symbols()
    z0 = a.observer.initial_state(pose[0:2], prm, a.structure.control, prm[_time.DT])
    s0 = a.plant.initial_state(prm)
    X0 = ca.vertcat(pose, s0, z0, controller_initial_state(a, prm),
                    a.sensor.initial_state(pose))
    return ca.Function("initial_state", [pose, p], [ca.densify(X0)],
                       ["pose0", "p"], ["X0"])


def closed_loop_function(a: Assembly) -> ca.Function:
    """``closed_loop(t, X, p) -> X_dot``, the continuous closed-loop ODE."""
    t, X = ca.SX.sym("t"), ca.SX.sym("X", a.n_states)
    p, prm = a.symbols()
    return ca.Function("closed_loop", [t, X, p], [ca.densify(closed_loop_rhs(a, t, X, prm))],
                       ["t", "X", "p"], ["X_dot"])


def closed_loop_jacobian_function(a: Assembly) -> ca.Function:
    """``closed_loop_jacobian(t, X, p) -> A_cl`` = d X_dot / d X (continuous loop)."""
    t, X = ca.SX.sym("t"), ca.SX.sym("X", a.n_states)
    p, prm = a.symbols()
    jacobian = ca.densify(ca.jacobian(closed_loop_rhs(a, t, X, prm), X))
    return ca.Function("closed_loop_jacobian", [t, X, p], [jacobian], ["t", "X", "p"], ["A_cl"])


def control_function(a: Assembly) -> ca.Function:
    """``control(t, pose[3], d_hat[2], p) -> (u[2], e[3], ...)``: the law (+ eq 11) and
    its recorded signals; a controller with states (a law's, the shaper's) takes them
    too, ``control(t, pose, d_hat, law_state, p)``."""
    t, pose, d_hat = ca.SX.sym("t"), ca.SX.sym("pose", 3), ca.SX.sym("d_hat", 2)
    stateful = bool(a.controller_states)
    q = ca.SX.sym("law_state", len(a.controller_states))
    p, prm = a.symbols()
    c = control(a, t, pose, d_hat, prm, q if stateful else None)
    extra = [s.name for s in a.law.signals]
    outputs = [c["u"], c["e"], *(c["recorded"][n] for n in extra)]
    inputs, names = ([t, pose, d_hat, q, p], ["t", "pose", "d_hat", "law_state", "p"]) \
        if stateful else ([t, pose, d_hat, p], ["t", "pose", "d_hat", "p"])
    return ca.Function("control", inputs, [ca.densify(x) for x in outputs], names,
                       ["u", "e", *extra])


def reference_function(a: Assembly) -> ca.Function:
    """``reference(t, p) -> (x_d, y_d, theta_d, v_r, w_r)`` of the structure's path."""
    t = ca.SX.sym("t")
    p, prm = a.symbols()
    ref = ca.densify(reference(a.path, t, prm).vector())
    return ca.Function("reference", [t, p], [ref[i] for i in range(len(REFERENCE_NAMES))],
                       ["t", "p"], list(REFERENCE_NAMES))
