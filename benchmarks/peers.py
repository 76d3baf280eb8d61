"""Peer baselines: the best a capable Python user would write with each tool, on the
benchmark workload only (benchmarks/test_bench.py).

Workload: scenarios/circle_proposed.toml -- bounded fuzzy backstepping (BFLBC, eq 6)
with composite compensation (eq 11-13) and the continuous NDOB (eq 8-9) on a circle
with the "paper" slip, ``continuous`` mode: classical RK4 of the closed loop
X = (x, y, theta, z_x, z_y) at dt = 0.01 s, 4000 steps, t_k = k dt. The equations are
those of benchmarks/hand_written.c (use_bflbc = 1, compensate = 1) and of
tests/reference_model.py, specialised by hand to this one structure.

One right-hand side, :func:`rhs_scalar`, serves every baseline, so they all integrate
the same equations and differ only in how they run them:

* ``python_rk4``: a plain RK4 loop on Python floats. Scalar ``math`` calls on floats
  are the fastest pure-Python form for a 5-state ODE; numpy on 5-element arrays pays
  ~1 us per call on dispatch alone.
* ``scipy_lsoda`` / ``scipy_rk45``: ``solve_ivp`` is what most users reach for; the
  RHS converts the state with ``tolist()`` once and returns a list (numpy scalars are
  slower than floats in scalar arithmetic: RK45 takes ~25% longer on ``*X``). No
  ``t_eval``: only the final state is needed.
* ``python_control``: ``ct.nlsys`` + ``ct.input_output_response`` over the grid
  (its default RK45 via solve_ivp), the control engineer's tool.
* ``numba_rk4`` / ``numba_batch``: the same ``rhs_scalar`` source compiled by
  ``numba.njit`` (fastmath off), RK4 in nopython mode; the batch runs one RK4 loop per
  run under ``prange``, the natural way to use both cores.
* ``jax_rk4`` / ``jax_batch``: the same source traced with ``jax.numpy`` in float64,
  RK4 in ``lax.fori_loop`` under ``jit``; the batch is ``jit(vmap(...))``.
* ``diffrax_single`` / ``diffrax_batch``: ``diffrax.diffeqsolve`` with classical RK4
  (a ButcherTableau solver: diffrax 0.7 has none built in) and ``ConstantStepSize``
  (dt0 = dt), saving t1 only; the batch is ``jit(vmap(...))``, the idiomatic diffrax
  ensemble.

Compiled callables are built once (``functools.cache`` builders) so a timed call
measures execution, not compilation or tracing; :func:`warm_up` compiles them all.
Every baseline returns the final state only: unlike ``wmrgen.simulate`` and
hand_written.c it records no signals per grid point.
numba, jax, diffrax, scipy and control are imported only inside the functions that
need them, so ``import peers`` works without any of them (see :func:`available`).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import types
from typing import ClassVar, NamedTuple  # ClassVar: module-level for dataclass fields

import numpy as np


class Params(NamedTuple):
    """The floats :func:`rhs_scalar` reads (circle, BFLBC, compensation, NDOB, slip)."""

    r: float
    kD: float
    kL: float
    ktheta: float
    inv_T: float
    half_E: float  # E / 2
    half_slope: float  # a / 2
    centre: float  # normaliser centre c, n'(0) = 1
    L: float
    cx: float
    cy: float
    scale: float
    x0: float  # circle centre
    y0: float
    radius: float
    omega: float
    phase: float
    v_r: float  # |radius omega|: the reference speed of a circle
    inv_v_r: float


def params(scenario) -> Params:
    """:class:`Params` of a scenario with this benchmark's structure (ValueError otherwise)."""
    s = scenario.structure
    if (s.law, s.compensate, s.path, s.control, s.disturbance) != (
            "bflbc", True, "circle", "continuous", "paper"):
        raise ValueError(f"peers.py is specialised to bflbc+ndob circle continuous paper, got {s}")
    E, a = scenario["normaliser.E"], scenario["normaliser.slope"]
    cx, cy = scenario["observer.C"]
    x0, y0 = scenario["path.center"]
    radius, omega = scenario["path.radius"], scenario["path.omega"]
    v_r = abs(radius * omega)
    return Params(
        r=scenario["robot.r"], kD=scenario["gains.kD"], kL=scenario["gains.kL"],
        ktheta=scenario["gains.ktheta"], inv_T=1.0 / scenario["gains.T"], half_E=0.5 * E,
        half_slope=0.5 * a, centre=2.0 / a * math.acosh(math.sqrt(0.5 * E * a)),
        L=scenario["observer.L"], cx=cx, cy=cy, scale=scenario["disturbance.scale"],
        x0=x0, y0=y0, radius=radius, omega=omega, phase=scenario["path.phase"],
        v_r=v_r, inv_v_r=1.0 / v_r)


def rhs_scalar(t, x, y, th, zx, zy, P):
    """Closed-loop X' = (x', y', theta', z_x', z_y') on floats; returns a 5-tuple.

    Circle specialisations, all exact: w_r = omega, v_r = |R omega| (constants), and
    e_theta enters only through cos/sin, so v_r cos(e_theta) and sin(e_theta) come
    from the path tangent (dx, dy) without atan2 or wrapping. The normaliser
    E (sigma(a (e - c)) - sigma(-a (e + c))) is written with tanh; its rule weights
    sum to 1.
    """
    c = math.cos(th)
    s = math.sin(th)
    angle = P.omega * t + P.phase
    ca = math.cos(angle)
    sa = math.sin(angle)
    rw = P.radius * P.omega
    dx = rw * sa  # path velocity (x_d', y_d')
    dy = -rw * ca
    ex = P.x0 - P.radius * ca - x
    ey = P.y0 - P.radius * sa - y
    e_D = c * ex + s * ey
    e_L = c * ey - s * ex
    vr_cos_eth = dx * c + dy * s  # v_r cos(theta_d - theta)
    sin_eth = (dy * c - dx * s) * P.inv_v_r  # sin(theta_d - theta)
    n = P.half_E * (math.tanh(P.half_slope * (e_D - P.centre))
                    + math.tanh(P.half_slope * (e_D + P.centre)))
    # eta (eq 6) plus mu d_hat = -g^-1 C d_hat (eq 12-13), d_hat = z + L xi.
    cdx = P.cx * (zx + P.L * x)
    cdy = P.cy * (zy + P.L * y)
    v = P.kD * (1.0 - math.exp(-t * P.inv_T)) * n + vr_cos_eth - (c * cdx + s * cdy)
    w = P.omega + P.kL * P.v_r * e_L + P.ktheta * sin_eth + (s * cdx - c * cdy) / P.r
    # Plant (eq 1-4) and NDOB (eq 9).
    gx = c * v - P.r * s * w
    gy = s * v + P.r * c * w
    dv = P.scale * math.tanh(v)
    dw = 0.2 * P.scale * math.tanh(w)
    return (gx + dv * c + dw * s,
            gy + dv * s - dw * c,
            w,
            -P.L * zx - P.L * (P.L * x + gx),
            -P.L * zy - P.L * (P.L * y + gy))


def initial_state(scenario, pose=None) -> np.ndarray:
    """X0 = (pose, -L pose[:2]): z(0) = -L xi(0), so d_hat(0) = 0."""
    pose = np.asarray(scenario.initial_pose if pose is None else pose, dtype=float)
    return np.concatenate([pose, -scenario["observer.L"] * pose[:2]])


def initial_states(scenario, poses) -> np.ndarray:
    """X0 for each row of ``poses`` (n, 3): array (n, 5)."""
    poses = np.asarray(poses, dtype=float)
    return np.column_stack([poses, -scenario["observer.L"] * poses[:, :2]])


def available(name: str) -> bool:
    """Whether the optional package ``name`` (numba, jax, diffrax, scipy, control) imports."""
    return importlib.util.find_spec(name) is not None


# --------------------------------------------------------------------------- pure Python

def python_rk4(scenario) -> np.ndarray:
    """Scalar RK4 loop over :func:`rhs_scalar` on Python floats; final state (5,)."""
    P, f = params(scenario), rhs_scalar
    dt, n_steps = scenario.dt, scenario.n_steps
    h, h6 = 0.5 * dt, dt / 6.0
    x, y, th, zx, zy = initial_state(scenario).tolist()
    for k in range(n_steps):
        t = k * dt
        a1, b1, c1, d1, e1 = f(t, x, y, th, zx, zy, P)
        a2, b2, c2, d2, e2 = f(t + h, x + h * a1, y + h * b1, th + h * c1, zx + h * d1,
                               zy + h * e1, P)
        a3, b3, c3, d3, e3 = f(t + h, x + h * a2, y + h * b2, th + h * c2, zx + h * d2,
                               zy + h * e2, P)
        a4, b4, c4, d4, e4 = f(t + dt, x + dt * a3, y + dt * b3, th + dt * c3, zx + dt * d3,
                               zy + dt * e3, P)
        x += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        y += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        th += h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        zx += h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
        zy += h6 * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
    return np.array([x, y, th, zx, zy])


# --------------------------------------------------------------------------- scipy, control

def _list_rhs(P):
    """solve_ivp-style f(t, X) -> list, unpacking X to floats once."""
    return lambda t, X: list(rhs_scalar(t, *X.tolist(), P))


def _solve_ivp(scenario, method, rtol, atol) -> np.ndarray:
    from scipy.integrate import solve_ivp

    t_end = scenario.n_steps * scenario.dt
    solution = solve_ivp(_list_rhs(params(scenario)), (0.0, t_end), initial_state(scenario),
                         method=method, rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"{method} failed: {solution.message}")
    return solution.y[:, -1]


def scipy_lsoda(scenario, rtol: float = 1e-8, atol: float = 1e-10) -> np.ndarray:
    """``solve_ivp(method="LSODA")`` over (0, t_end), final state only."""
    return _solve_ivp(scenario, "LSODA", rtol, atol)


def scipy_rk45(scenario, rtol: float = 1e-8, atol: float = 1e-10) -> np.ndarray:
    """``solve_ivp(method="RK45")`` (the default) over (0, t_end), final state only."""
    return _solve_ivp(scenario, "RK45", rtol, atol)


def python_control(scenario, rtol: float = 1e-8, atol: float = 1e-10) -> np.ndarray:
    """python-control ``nlsys`` with the scalar RHS, ``input_output_response`` over the
    grid (its default solve_ivp RK45); final state."""
    import control as ct

    P = params(scenario)
    system = ct.nlsys(lambda t, X, u, p: rhs_scalar(t, *X.tolist(), P), None,
                      states=5, inputs=0, outputs=5, name="wmr")
    t = np.arange(scenario.n_steps + 1) * scenario.dt
    response = ct.input_output_response(system, t, 0, initial_state(scenario),
                                        solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    return np.asarray(response.states)[:, -1]


# --------------------------------------------------------------------------- numba

@functools.cache
def _numba_kernels():
    """(single, batch) njit kernels over ``njit(rhs_scalar)``, compiled on first call."""
    import numba

    f = numba.njit(rhs_scalar)

    @numba.njit
    def rk4(X0, P, dt, n_steps):
        h, h6 = 0.5 * dt, dt / 6.0
        x, y, th, zx, zy = X0[0], X0[1], X0[2], X0[3], X0[4]
        for k in range(n_steps):
            t = k * dt
            a1, b1, c1, d1, e1 = f(t, x, y, th, zx, zy, P)
            a2, b2, c2, d2, e2 = f(t + h, x + h * a1, y + h * b1, th + h * c1, zx + h * d1,
                                   zy + h * e1, P)
            a3, b3, c3, d3, e3 = f(t + h, x + h * a2, y + h * b2, th + h * c2, zx + h * d2,
                                   zy + h * e2, P)
            a4, b4, c4, d4, e4 = f(t + dt, x + dt * a3, y + dt * b3, th + dt * c3,
                                   zx + dt * d3, zy + dt * e3, P)
            x += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            y += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            th += h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
            zx += h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            zy += h6 * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
        return np.array([x, y, th, zx, zy])

    @numba.njit(parallel=True)
    def batch(X0s, P, dt, n_steps):
        out = np.empty_like(X0s)
        for i in numba.prange(X0s.shape[0]):
            out[i] = rk4(X0s[i], P, dt, n_steps)
        return out

    return rk4, batch


def numba_rk4(scenario) -> np.ndarray:
    """One run: RK4 in ``@njit`` over ``njit(rhs_scalar)``; final state (5,)."""
    rk4, _ = _numba_kernels()
    return rk4(initial_state(scenario), params(scenario), scenario.dt, scenario.n_steps)


def numba_batch(scenario, X0s, threads: int | None = None) -> np.ndarray:
    """Runs from each row of ``X0s`` (n, 5) under ``prange``; final states (n, 5).
    ``threads`` goes to ``numba.set_num_threads`` (process-wide, it persists)."""
    import numba

    if threads is not None:
        numba.set_num_threads(threads)
    _, batch = _numba_kernels()
    return batch(np.ascontiguousarray(X0s, dtype=float), params(scenario), scenario.dt,
                 scenario.n_steps)


# --------------------------------------------------------------------------- JAX

def _jax():
    import jax

    jax.config.update("jax_enable_x64", True)
    return jax


@functools.cache
def _jax_rhs():
    """:func:`rhs_scalar` with ``math`` bound to jax.numpy: the same source, traceable."""
    import jax.numpy as jnp

    ns = types.SimpleNamespace(cos=jnp.cos, sin=jnp.sin, tanh=jnp.tanh, exp=jnp.exp)
    return types.FunctionType(rhs_scalar.__code__, {**rhs_scalar.__globals__, "math": ns},
                              "rhs_jax")


def _jax_params(P: Params):
    import jax.numpy as jnp

    return Params(*(jnp.float64(v) for v in P))


@functools.cache
def _jax_solvers(dt: float, n_steps: int):
    """(single, batch): jitted RK4 of one X0 (5,) and jit(vmap) over X0s (n, 5)."""
    jax = _jax()
    import jax.numpy as jnp

    f = _jax_rhs()
    h, h6 = 0.5 * dt, dt / 6.0

    def rate(t, X, P):
        return jnp.stack(f(t, *X, P))

    def step(k, X, P):
        t = k * dt
        k1 = rate(t, X, P)
        k2 = rate(t + h, X + h * k1, P)
        k3 = rate(t + h, X + h * k2, P)
        k4 = rate(t + dt, X + dt * k3, P)
        return X + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    # The carry is one (5,) array: a tuple of five scalars is ~7x slower on XLA:CPU,
    # and unroll > 1 compiles for minutes and runs slower.
    def run(X0, P):
        return jax.lax.fori_loop(0, n_steps, lambda k, X: step(jnp.float64(k), X, P), X0)

    return jax.jit(run), jax.jit(jax.vmap(run, in_axes=(0, None)))


def _final(solver, scenario, X0) -> np.ndarray:
    """A jitted solver's final state(s) from ``X0`` (5,) or (n, 5), waited for."""
    out = solver(np.asarray(X0, dtype=float), _jax_params(params(scenario)))
    return np.asarray(out.block_until_ready())


def jax_rk4(scenario) -> np.ndarray:
    """One run: jitted RK4 in ``lax.fori_loop`` (float64); final state (5,)."""
    return _final(_jax_solvers(scenario.dt, scenario.n_steps)[0], scenario,
                  initial_state(scenario))


def jax_batch(scenario, X0s) -> np.ndarray:
    """``jit(vmap(RK4))`` over the rows of ``X0s`` (n, 5); final states (n, 5)."""
    return _final(_jax_solvers(scenario.dt, scenario.n_steps)[1], scenario, X0s)


# --------------------------------------------------------------------------- diffrax

@functools.cache
def _diffrax_rk4_class():
    """Classical RK4 as a diffrax solver: diffrax 0.7 ships no RK4, and a ButcherTableau
    on ``AbstractERK`` is its documented way to add an explicit Runge-Kutta method
    (no embedded error estimate: b_error = 0, for ConstantStepSize only)."""
    import diffrax

    class RK4(diffrax.AbstractERK):
        tableau: ClassVar[diffrax.ButcherTableau] = diffrax.ButcherTableau(
            c=np.array([0.5, 0.5, 1.0]), b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
            b_error=np.zeros(4),
            a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])))
        interpolation_cls: ClassVar = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

        def order(self, terms):
            return 4

    return RK4


@functools.cache
def _diffrax_solvers(dt: float, n_steps: int):
    """(single, batch): jitted diffeqsolve(RK4, ConstantStepSize) saving t1, and its vmap."""
    jax = _jax()
    import diffrax
    import jax.numpy as jnp

    f = _jax_rhs()
    term = diffrax.ODETerm(lambda t, X, P: jnp.stack(f(t, *X, P)))
    solver = _diffrax_rk4_class()()

    def run(X0, P):
        solution = diffrax.diffeqsolve(
            term, solver, t0=0.0, t1=n_steps * dt, dt0=dt, y0=X0, args=P,
            stepsize_controller=diffrax.ConstantStepSize(), saveat=diffrax.SaveAt(t1=True),
            max_steps=n_steps + 1)
        return solution.ys[-1]

    return jax.jit(run), jax.jit(jax.vmap(run, in_axes=(0, None)))


def diffrax_single(scenario) -> np.ndarray:
    """One run of ``diffrax.diffeqsolve`` with RK4 at dt0 = dt; final state (5,)."""
    return _final(_diffrax_solvers(scenario.dt, scenario.n_steps)[0], scenario,
                  initial_state(scenario))


def diffrax_batch(scenario, X0s) -> np.ndarray:
    """``jit(vmap(diffeqsolve))`` over the rows of ``X0s`` (n, 5); final states (n, 5)."""
    return _final(_diffrax_solvers(scenario.dt, scenario.n_steps)[1], scenario, X0s)


# --------------------------------------------------------------------------- warm-up

def warm_up(scenario, X0s=None) -> None:
    """Compile every available compiled baseline for ``scenario`` (and the batch shape of
    ``X0s``, which jit specialises on), so timed calls measure execution only."""
    X0s = initial_state(scenario)[None, :] if X0s is None else X0s
    if available("numba"):
        numba_rk4(scenario)
        numba_batch(scenario, X0s[:2])
    if available("jax"):
        jax_rk4(scenario)
        jax_batch(scenario, X0s)
        if available("diffrax"):
            diffrax_single(scenario)
            diffrax_batch(scenario, X0s)
