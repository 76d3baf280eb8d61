"""Independent plain-numpy model of the wmrgen closed loop, for cross-checks.

Written from the equations of the paper and readings R1-R8 (equation
numbers are the paper's), not from the CasADi graphs: the reference
derivatives are differentiated by hand, the normaliser centre is re-derived
from its defining property n'(0) = 1, and the compensation solves g x = C d_hat
instead of writing out g^-1. It imports no CasADi and no wmrgen module; it
reads a ``wmrgen.Scenario`` through ``scenario[key]`` and the five fields of
``scenario.structure`` (law, compensate, path, control, disturbance) only, and
reads only the keys the chosen structure uses (the other law's gains, C
without compensation and the slip scale without slip stay NaN, so a model
that used one would show it at once).

:func:`simulate_numpy` follows the conventions of ``wmrgen.simulate``:
grid t_k = k dt, row k = state at grid point k plus the control evaluated
there (in ``zoh`` the value held over the step that starts there), the
disturbance at (theta_k, u_k) and the estimate d_hat_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NAN = float("nan")

#: Columns every run records, before and after the law's own (CSV order of wmrgen).
CORE_BEFORE: tuple[str, ...] = (
    "t", "x", "y", "theta", "v", "w",
    "x_d", "y_d", "theta_d", "v_r", "w_r",
    "e_D", "e_L", "e_theta",
)
CORE_AFTER: tuple[str, ...] = ("d_x", "d_y", "d_hat_x", "d_hat_y")
#: The law's own recorded signals: BFLBC records n(e_D), BC and the point law nothing.
LAW_COLUMNS: dict[str, tuple[str, ...]] = {"bflbc": ("e_D_norm",), "bc": (), "point": ()}


def columns(law: str) -> tuple[str, ...]:
    """Columns of :func:`simulate_numpy` for a run of ``law``."""
    return (*CORE_BEFORE, *LAW_COLUMNS[law], *CORE_AFTER)


# --------------------------------------------------------------------------- parameters

@dataclass(frozen=True)
class Path:
    """x_d = x0 + vx t - R cos(w t + phi), y_d = y0 + vy t - R sin(w t + phi) [m]."""

    x0: float
    y0: float
    vx: float
    vy: float
    radius: float
    omega: float
    phase: float


@dataclass(frozen=True)
class Model:
    """Every number of one run, read from a Scenario; NaN where the structure has none."""

    path: Path
    r: float
    law: str  # "bflbc", "bc" or "point"
    compensate: bool
    slip: bool  # False for disturbance.model = "none"
    control: str  # "continuous" or "zoh"
    dt: float
    n_steps: int
    initial_pose: tuple[float, float, float]
    L: float
    scale: float = NAN
    k1: float = NAN
    k2: float = NAN
    k3: float = NAN
    kD: float = NAN
    kL: float = NAN
    ktheta: float = NAN
    T: float = NAN
    kP: float = NAN
    E: float = NAN
    slope: float = NAN
    cx: float = NAN
    cy: float = NAN

    @property
    def columns(self) -> tuple[str, ...]:
        return columns(self.law)


def path_from_scenario(scenario, kind: str) -> Path:
    """The :class:`Path` of a scenario whose structure has path kind ``kind``."""
    if kind == "circle":
        cx, cy = scenario["path.center"]
        return Path(cx, cy, 0.0, 0.0, scenario["path.radius"], scenario["path.omega"],
                    scenario["path.phase"])
    if kind == "line":
        (x0, y0), (vx, vy) = scenario["path.start"], scenario["path.velocity"]
        return Path(x0, y0, vx, vy, 0.0, 0.0, 0.0)
    raise ValueError(f"unknown path kind {kind!r}")


def model_from_scenario(scenario) -> Model:
    """The :class:`Model` of a ``wmrgen.Scenario`` (``scenario[key]`` and ``scenario.structure``)."""
    structure = scenario.structure
    if structure.control not in ("continuous", "zoh"):
        raise ValueError(f"unknown control mode {structure.control!r}")
    if structure.disturbance not in ("paper", "none"):
        raise ValueError(f"unknown disturbance model {structure.disturbance!r}")
    slip = structure.disturbance == "paper"
    numbers: dict[str, float] = {}
    if structure.law == "bflbc":
        for key in ("kD", "kL", "ktheta", "T"):
            numbers[key] = scenario[f"gains.{key}"]
        numbers["E"], numbers["slope"] = scenario["normaliser.E"], scenario["normaliser.slope"]
    elif structure.law == "bc":
        for key in ("k1", "k2", "k3"):
            numbers[key] = scenario[f"gains.{key}"]
    elif structure.law == "point":
        numbers["kP"] = scenario["gains.kP"]
        numbers["E"], numbers["slope"] = scenario["normaliser.E"], scenario["normaliser.slope"]
    else:
        raise ValueError(f"unknown law {structure.law!r}")
    if structure.compensate and structure.law != "point":  # the point law has no C
        numbers["cx"], numbers["cy"] = scenario["observer.C"]
    if slip:
        numbers["scale"] = scenario["disturbance.scale"]
    dt = scenario["time.dt"]
    return Model(
        path=path_from_scenario(scenario, structure.path), r=scenario["robot.r"],
        law=structure.law, compensate=structure.compensate, slip=slip,
        control=structure.control, dt=dt, n_steps=int(round(scenario["time.t_end"] / dt)),
        initial_pose=tuple(float(q) for q in scenario["robot.initial_pose"]),
        L=scenario["observer.L"], **numbers,
    )


# --------------------------------------------------------------------------- reference

def path_position(t: float, path: Path) -> tuple[float, float]:
    """Desired position (x_d, y_d) [m] at time t [s]."""
    angle = path.omega * t + path.phase
    return (path.x0 + path.vx * t - path.radius * math.cos(angle),
            path.y0 + path.vy * t - path.radius * math.sin(angle))


def reference(t: float, path: Path) -> tuple[float, float, float, float, float]:
    """(x_d, y_d, theta_d, v_r, w_r) at time t (reading R4).

    Hand-differentiated path: x_d' = vx + R w sin(a), y_d' = vy - R w cos(a),
    x_d'' = R w^2 cos(a), y_d'' = R w^2 sin(a) with a = w t + phi; then
    theta_d = atan2(y_d', x_d'), v_r = |(x_d', y_d')|,
    w_r = (x_d' y_d'' - y_d' x_d'') / v_r^2.
    """
    angle = path.omega * t + path.phase
    c, s = math.cos(angle), math.sin(angle)
    rw, rw2 = path.radius * path.omega, path.radius * path.omega ** 2
    dx, dy = path.vx + rw * s, path.vy - rw * c
    ddx, ddy = rw2 * c, rw2 * s
    speed_sq = dx * dx + dy * dy
    x_d, y_d = path_position(t, path)
    return (x_d, y_d, math.atan2(dy, dx), math.sqrt(speed_sq),
            (dx * ddy - dy * ddx) / speed_sq)


def wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi] as atan2(sin, cos)."""
    return math.atan2(math.sin(angle), math.cos(angle))


def posture_error(pose, x_d: float, y_d: float, theta_d: float) -> tuple[float, float, float]:
    """Kanayama error (e_D, e_L, e_theta) in the robot frame."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    ex, ey = x_d - x, y_d - y
    return c * ex + s * ey, -s * ex + c * ey, wrap(theta_d - theta)


# --------------------------------------------------------------------------- normaliser

def logistic(x: float) -> float:
    """sigma(x) = 1 / (1 + exp(-x)), in the overflow-free tanh form."""
    return 0.5 * (1.0 + math.tanh(0.5 * x))


def normaliser_centre(E: float, slope: float) -> float:
    """Centre c [m] of the N and P memberships (reading R5).

    n(e) = E (P - N) gives n'(0) = 2 E a sigma'(a c), and sigma'(x) =
    1 / (4 cosh^2(x / 2)); n'(0) = 1 is cosh^2(a c / 2) = E a / 2, hence
    c = (2 / a) arccosh(sqrt(E a / 2)), real for E a >= 2.
    """
    return 2.0 / slope * math.acosh(math.sqrt(0.5 * E * slope))


def normalise(e: float, E: float, slope: float) -> float:
    """Zero-order Takagi-Sugeno normaliser n(e) [m]: rules N, Z, P -> -E, 0, +E."""
    c = normaliser_centre(E, slope)
    negative = logistic(-slope * (e + c))
    positive = logistic(slope * (e - c))
    zero = logistic(slope * (e + c)) - positive
    return E * (positive - negative) / (negative + zero + positive)


# --------------------------------------------------------------------------- laws

def bc_law(e, v_r, w_r, k1, k2, k3) -> tuple[float, float]:
    """Conventional backstepping, eq (5)."""
    e_D, e_L, e_theta = e
    return (k1 * e_D + v_r * math.cos(e_theta),
            w_r + k2 * v_r * e_L + k3 * v_r * math.sin(e_theta))


def bflbc_law(t, e, e_D_norm, v_r, w_r, kD, kL, ktheta, T) -> tuple[float, float]:
    """Bounded fuzzy-logic backstepping, eq (6)."""
    _, e_L, e_theta = e
    return (kD * (1.0 - math.exp(-t / T)) * e_D_norm + v_r * math.cos(e_theta),
            w_r + kL * v_r * e_L + ktheta * math.sin(e_theta))


def point_law(pose, ref, d_hat, compensate: bool, r: float, kP: float, E: float,
              slope: float) -> np.ndarray:
    """Point C tracks the path: solve g(theta) u = p_d' + kP n_vec(eps) - d_hat, with
    eps = p_d - (x, y) and n_vec(eps) = n(|eps|) eps / |eps| (0 at eps = 0), in the
    world frame. p_d' = v_r (cos theta_d, sin theta_d)."""
    x_d, y_d, theta_d, v_r, _ = ref
    eps = np.array([x_d - pose[0], y_d - pose[1]])
    length = math.hypot(eps[0], eps[1])
    n_vec = eps * (normalise(length, E, slope) / length) if length > 0 else np.zeros(2)
    q = v_r * np.array([math.cos(theta_d), math.sin(theta_d)]) + kP * n_vec
    if compensate:
        q = q - d_hat
    return np.linalg.solve(input_matrix(pose[2], r), q)


def input_matrix(theta: float, r: float) -> np.ndarray:
    """g(theta) of eq (1)/(7), shape (2, 2)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -r * s], [s, r * c]])


def compensation(theta: float, d_hat: np.ndarray, r: float, cx: float, cy: float) -> np.ndarray:
    """mu d_hat = -g^-1 C d_hat, eq (12)-(13), by solving g x = C d_hat (needs r != 0)."""
    return -np.linalg.solve(input_matrix(theta, r), np.array([cx, cy]) * d_hat)


def control(t: float, pose, d_hat: np.ndarray, m: Model):
    """u = eta + mu d_hat, eq (11) (eta alone without compensation); eta is eq (6) or eq (5);
    or the point law.

    Returns (u[2], reference (x_d, y_d, theta_d, v_r, w_r), e[3], the law's own
    signals as a tuple in :data:`LAW_COLUMNS` order).
    """
    ref = reference(t, m.path)
    x_d, y_d, theta_d, v_r, w_r = ref
    e = posture_error(pose, x_d, y_d, theta_d)
    if m.law == "point":  # handles its compensation itself (C = I)
        return point_law(pose, ref, d_hat, m.compensate, m.r, m.kP, m.E, m.slope), ref, e, ()
    if m.law == "bflbc":
        n = normalise(e[0], m.E, m.slope)
        eta, own = bflbc_law(t, e, n, v_r, w_r, m.kD, m.kL, m.ktheta, m.T), (n,)
    else:
        eta, own = bc_law(e, v_r, w_r, m.k1, m.k2, m.k3), ()
    u = np.array(eta)
    if m.compensate:
        u = u + compensation(pose[2], d_hat, m.r, m.cx, m.cy)
    return u, ref, e, own


# --------------------------------------------------------------------------- plant

def disturbance(theta: float, u: np.ndarray, scale: float) -> np.ndarray:
    """Slip (delta_x, delta_y) [m/s] of eq (2)-(4), times ``scale``."""
    delta_v = scale * math.tanh(u[0])
    delta_w = scale * 0.2 * math.tanh(u[1])
    c, s = math.cos(theta), math.sin(theta)
    return np.array([delta_v * c + delta_w * s, delta_v * s - delta_w * c])


def model_disturbance(theta: float, u: np.ndarray, m: Model) -> np.ndarray:
    """The run's slip: eq (2)-(4) with the model "paper", zero with "none"."""
    return disturbance(theta, u, m.scale) if m.slip else np.zeros(2)


def plant_rate(pose: np.ndarray, u: np.ndarray, m: Model) -> np.ndarray:
    """(x', y', theta') of eq (1): xi' = g(theta) u + d, theta' = w."""
    theta = pose[2]
    xi_rate = input_matrix(theta, m.r) @ u + model_disturbance(theta, u, m)
    return np.array([xi_rate[0], xi_rate[1], u[1]])


# --------------------------------------------------------------------------- observer

def observer_rate(z: np.ndarray, xi: np.ndarray, theta: float, u: np.ndarray,
                  r: float, L: float) -> np.ndarray:
    """Continuous NDOB, eq (9) with p(xi) = L xi (R1, R2): z' = -L z - L (L xi + g u)."""
    return -L * z - L * (L * xi + input_matrix(theta, r) @ u)


def discrete_gains(L: float, dt: float) -> tuple[float, float]:
    """(a, beta) = (exp(-L dt), (1 - a) / dt) of the sampled observer (R6)."""
    a = math.exp(-L * dt)
    return a, (1.0 - a) / dt


def step_input_matrix(theta: float, w: float, r: float, dt: float) -> np.ndarray:
    """G = integral_0^dt g(theta + w tau) dtau = dt sinc(w dt/2) R(theta + w dt/2) diag(1, r)."""
    half = 0.5 * w * dt
    sinc = np.sinc(half / math.pi)  # numpy's sinc is sin(pi x) / (pi x)
    return dt * sinc * input_matrix(theta + half, r)


def discrete_observer_update(z: np.ndarray, xi: np.ndarray, theta: float, u: np.ndarray,
                             r: float, L: float, dt: float) -> np.ndarray:
    """z_{k+1} = a d_hat_k - beta (xi_k + G_k u_k) with d_hat_k = z_k + beta xi_k (R6)."""
    a, beta = discrete_gains(L, dt)
    d_hat = z + beta * xi
    return a * d_hat - beta * (xi + step_input_matrix(theta, u[1], r, dt) @ u)


# --------------------------------------------------------------------------- closed loop

def observer_gain(m: Model) -> float:
    """Gain of p(xi) = gain xi: L (continuous) or beta (zoh)."""
    return m.L if m.control == "continuous" else discrete_gains(m.L, m.dt)[1]


def closed_loop_rate(t: float, X: np.ndarray, m: Model) -> np.ndarray:
    """X' for X = (x, y, theta, z_x, z_y): plant eq (1) and observer eq (9) under eq (11)."""
    pose, z = X[:3], X[3:]
    d_hat = z + m.L * pose[:2]
    u = control(t, pose, d_hat, m)[0]
    return np.concatenate([plant_rate(pose, u, m),
                           observer_rate(z, pose[:2], pose[2], u, m.r, m.L)])


def rk4_step(f, t: float, x: np.ndarray, dt: float) -> np.ndarray:
    """One classical fourth-order Runge-Kutta step of x' = f(t, x)."""
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def signal_row(t: float, X: np.ndarray, m: Model):
    """(row of ``m.columns``, u) at one grid point of state X."""
    pose, z = X[:3], X[3:]
    d_hat = z + observer_gain(m) * pose[:2]
    u, ref, e, own = control(t, pose, d_hat, m)
    d = model_disturbance(pose[2], u, m)
    return np.array([t, *pose, *u, *ref, *e, *own, *d, *d_hat]), u


def simulate_numpy(scenario) -> np.ndarray:
    """Closed-loop run of ``scenario``: array (n_steps + 1, len(columns)) in
    ``model_from_scenario(scenario).columns`` order.

    ``continuous``: RK4 of the whole closed-loop ODE. ``zoh``: per sample, u from
    the pose and the current estimate, RK4 of the plant with u held, then the
    discrete observer update. z(0) = -gain xi(0), so d_hat(0) = 0 (R2).
    """
    m = model_from_scenario(scenario)
    pose0 = np.array(m.initial_pose)
    X = np.concatenate([pose0, -observer_gain(m) * pose0[:2]])
    out = np.empty((m.n_steps + 1, len(m.columns)))
    for k in range(m.n_steps + 1):
        t = k * m.dt
        out[k], u = signal_row(t, X, m)
        if k == m.n_steps:
            break
        if m.control == "continuous":
            X = rk4_step(lambda tau, x: closed_loop_rate(tau, x, m), t, X, m.dt)
        else:
            pose, z = X[:3], X[3:]
            pose_next = rk4_step(lambda tau, s, u=u: plant_rate(s, u, m), t, pose, m.dt)
            z_next = discrete_observer_update(z, pose[:2], pose[2], u, m.r, m.L, m.dt)
            X = np.concatenate([pose_next, z_next])
    return out
