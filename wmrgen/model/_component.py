"""What a component is: a path, a control law, the observer, a compensation.

A component declares its parameters (:class:`~wmrgen.spec.Parameter`) and
builds CasADi expressions from them; the closed loop is assembled from the
components a scenario chooses (:mod:`wmrgen.model._structure`). Third-party
laws and paths follow the same protocol (``docs/EXTENDING.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import casadi as ca

from ..errors import UndeclaredParameter
from ..spec import Constraint, Parameter, Signal


class Values(Mapping):
    """Parameter values inside a graph: ``p[KD]`` or ``p["gains.kD"]`` -> SX
    (a scalar, or a column for a list parameter); a key the graph's components do not
    declare raises :class:`~wmrgen.errors.UndeclaredParameter`."""

    def __init__(self, table: dict[str, object]):
        self._table = dict(table)

    def __getitem__(self, key):
        name = key.key if isinstance(key, Parameter) else key
        try:
            return self._table[name]
        except KeyError:
            raise UndeclaredParameter(name, tuple(self._table)) from None

    def __iter__(self):
        return iter(self._table)

    def __len__(self):
        return len(self._table)


class Component:
    """Base of every component: a name, a description, its parameters and constraints.

    ``validate(value_of)`` may refuse a combination of values that a rule or a
    constraint cannot state (raise :class:`~wmrgen.errors.InvalidValue` naming the key).
    """

    name: str = ""
    description: str = ""
    parameters: tuple[Parameter, ...] = ()
    constraints: tuple[Constraint, ...] = ()

    def validate(self, value_of) -> None:
        """Check the scenario's values (``value_of(key)``); the default accepts all."""


@dataclass(frozen=True)
class Reference:
    """The reference at one time: position [m], its first two derivatives, and
    theta_d [rad], v_r [m/s], w_r [rad/s] derived from them (reading R4)."""

    position: ca.SX
    velocity: ca.SX
    acceleration: ca.SX
    theta_d: ca.SX
    v_r: ca.SX
    w_r: ca.SX

    def vector(self) -> ca.SX:
        """(x_d, y_d, theta_d, v_r, w_r)."""
        return ca.vertcat(self.position, self.theta_d, self.v_r, self.w_r)


@dataclass
class LawContext:
    """Everything a control law may read at one evaluation.

    ``e`` = (e_D, e_L, e_theta) are the Kanayama errors, with ``cos_e``,
    ``sin_e`` their heading error's cosine and sine (computed once, shared
    with the rest of the graph). ``d_hat`` is the observer's estimate; a law
    reads it only when it handles compensation itself and ``compensate`` is
    set. ``p`` holds the parameter values of the graph.
    """

    t: ca.SX
    pose: ca.SX
    ref: Reference
    e: ca.SX
    cos_e: ca.SX
    sin_e: ca.SX
    d_hat: ca.SX
    compensate: bool
    p: Values
    recorded: dict = field(default_factory=dict)
    #: The law's own states (``Law.states``, in order), an empty SX for a law without any.
    state: ca.SX = field(default_factory=lambda: ca.SX(0, 1))

    def record(self, name: str, value) -> None:
        """Record a law signal declared in the law's ``signals`` (e.g. ``e_D_norm``)."""
        self.recorded[name] = value


SQUARE = "square"
INDEFINITE = "indefinite"


@dataclass(frozen=True)
class Sector:
    """A factor x f(x) >= 0: f odd and increasing through 0 (certified by intervals).

    ``variable`` names the verification variable x (e.g. ``e_D``); ``function``
    maps an SX x to f(x), with the law's parameters already bound. With
    ``argument``, x is that expression of a :class:`LawContext` instead (e.g. the
    length |(e_D, e_L)|) and ``variable`` is its name in the certificate.
    """

    variable: str
    function: Callable[[ca.SX], ca.SX]
    argument: Callable[["LawContext"], ca.SX] | None = None


@dataclass(frozen=True)
class EstimationError:
    """A factor w . (d_hat - d): linear in the observer's error, zero where d_hat = d.

    ``weight(c)`` gives w (2 x 1) from a :class:`LawContext`. ``uses_estimate``
    false: the law ignores d_hat and the factor is w . (0 - d). The verifier checks
    the factor against its own d and certifies V_dot <= 0 where the estimate is
    exact (and outright where there is no disturbance: then d = d_hat = 0).
    """

    weight: Callable[["LawContext"], ca.SX]
    uses_estimate: bool = True


@dataclass(frozen=True)
class Term:
    """coefficient x factor, one term of a claimed closed form of V_dot.

    ``sign`` says why the factor is >= 0: :data:`SQUARE` (checked by intervals),
    a :class:`Sector` (the factor must be x f(x), checked exactly), an
    :class:`EstimationError` (zero where the observer's estimate is exact), or
    :data:`INDEFINITE` (no sign, so the claim cannot be certified).
    """

    name: str
    coefficient: ca.SX
    factor: ca.SX
    sign: object


@dataclass(frozen=True)
class Candidate:
    """A Lyapunov candidate V(e) of a law and, optionally, the closed form it
    claims for V_dot in the nominal unicycle setting (r = 0, no slip).

    ``lyapunov(c)`` and ``claim(c)`` read the errors and parameters from a
    :class:`LawContext`; ``claim`` returns the list of :class:`Term` whose sum
    is the closed form, or is None when the law makes no claim. ``parameters``
    are those V reads beyond the law's own (eq (14) applied to another law
    brings kL).
    """

    name: str
    lyapunov: Callable[[LawContext], ca.SX]
    claim: Callable[[LawContext], list[Term]] | None = None
    parameters: tuple[Parameter, ...] = ()


class Law(Component):
    """A tracking law u = (v [m/s], w [rad/s]).

    ``control(c)`` returns u as a 2x1 SX from a :class:`LawContext`.
    ``signals`` declares extra signals the law records with ``c.record``.
    ``candidates`` lists its Lyapunov candidates, the first its own.
    ``states`` declares states of its own (an integral of e_D, a filter), read
    as ``c.state``: they start at ``initial_state(p)`` (zeros by default), move
    by ``state_rate(c)`` in the continuous mode (integrated with the loop) and by
    ``state_update(c, dt)`` at each sample in the zoh mode (by default one
    forward-Euler step of ``state_rate``); they are recorded as signals of their
    own names.
    With ``controller.ndob = true`` the loop adds the composite compensation
    of eq (13) to u, unless ``own_compensation`` is set: then the law uses
    ``c.d_hat`` itself when ``c.compensate`` is true. ``unicycle`` false: the
    law needs r != 0 (it declares a constraint on ``robot.r``); ``wmrgen verify``
    then checks it for r in a box around the scenario's value, not at r = 0.
    """

    signals: tuple[Signal, ...] = ()
    candidates: tuple[Candidate, ...] = ()
    own_compensation: bool = False
    unicycle: bool = True
    states: tuple["State", ...] = ()

    def control(self, c: LawContext) -> ca.SX:
        raise NotImplementedError

    def initial_state(self, p: Values) -> ca.SX:
        return ca.SX.zeros(len(self.states))

    def state_rate(self, c: LawContext) -> ca.SX:
        return ca.SX.zeros(len(self.states))

    def state_update(self, c: LawContext, dt) -> ca.SX:
        """The state at the next sample (zoh): forward Euler of ``state_rate``."""
        return c.state + dt * self.state_rate(c)

    def velocity_parts(self, c: LawContext) -> list[tuple[str, ca.SX, ca.SX]] | None:
        """Optional: (v, r w), the commanded velocity of point C in the robot frame, as
        a sum of parts (name, 2 x 1 vector, its length). ``wmrgen verify`` proves the
        sum and the lengths exactly and bounds |v| and |w| a priori from them."""
        return None


class Path(Component):
    """A reference path p_d(t) = (x_d, y_d) [m]; heading and speeds follow by AD.

    Parameters are keys of the ``[path]`` table and belong to this kind only.
    Runtime parameters reach ``position`` through ``p``. Structural ones (the
    points of a spline, the text of an expression) shape the graph: ``shape``
    gathers them into a hashable value, which becomes part of the structure
    (one build per shape), and ``configured(shape)`` returns the component that
    draws that shape. A setting may stand in for a runtime key: ``resolve``
    returns the runtime values it implies (the circle's ``speed`` gives its
    ``omega``).
    """

    def position(self, t: ca.SX, p: Values) -> ca.SX:
        raise NotImplementedError

    def shape(self, value_of) -> tuple:
        """The structural values of this path (empty for a path without any)."""
        return ()

    def configured(self, shape: tuple) -> "Path":
        """The component drawing ``shape`` (``self`` for a path without structure)."""
        return self

    def resolve(self, value_of, given) -> dict:
        """Runtime values implied by settings: {key: value}; ``given`` holds the keys the
        scenario sets itself."""
        return {}


@dataclass(frozen=True)
class State:
    """One internal state of a component: its name, unit and meaning."""

    name: str
    unit: str
    meaning: str


class Plant(Component):
    """The robot a command u = (v [m/s], w [rad/s]) drives.

    Point C's pose moves by eq (1) with the velocity the robot *achieves*,
    u_a, and the slip of eq (2)-(4) at u_a. ``states`` declares the plant's own
    states (wheel speeds, ...), which follow the pose in the closed-loop state;
    ``signals`` the values it records by name (``recorded``).

    - ``achieved(s, u, p)``: u_a at plant state s under command u.
    - ``rate(s, u, p)``: s' (the ``continuous`` mode, and ``zoh`` unless ``held``).
    - ``held(s, u, p, dt)``: (u_mean, s_next), the mean achieved velocity over one
      sample with u held and the state after it, where the plant can solve its
      states exactly over a sample (``zoh``); None: the loop integrates pose and
      state together by RK4, in ``substeps`` steps of dt / substeps.
    - ``mode_constraints(mode)``: constraints that hold only in one control mode.

    The ``kinematic`` plant is eq (1) itself: no state, u_a = u.
    """

    states: tuple[State, ...] = ()
    signals: tuple[Signal, ...] = ()
    substeps: int = 1
    #: True for a plant simulated outside the graphs (MuJoCo): the library then holds
    #: the sampled controller only, and the plant records its signals itself.
    external: bool = False

    def initial_state(self, p: Values) -> ca.SX:
        """s(0): the robot at rest (all states 0) unless a plant says otherwise."""
        return ca.SX.zeros(len(self.states))

    def achieved(self, s, u, p: Values):
        return u

    def rate(self, s, u, p: Values):
        return ca.SX(0, 1)

    def held(self, s, u, p: Values, dt):
        return None

    def recorded(self, s, u, u_achieved, p: Values) -> dict:
        """The values of ``signals`` by name at state s under command u, where the
        loop's achieved velocity is ``u_achieved`` (in zoh mode, for a plant with
        ``held``, the mean over the coming sample)."""
        return {}

    def mode_constraints(self, mode: str) -> tuple[Constraint, ...]:
        return ()
