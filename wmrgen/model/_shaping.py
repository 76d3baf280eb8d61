"""Command shaping: the sampled command limited to what the wheels can do (eq (S1)-(S3)).

A law asks for u_d = (v_d, w_d); a differential drive turns it into wheel
speeds omega_d = (omega_R, omega_L) by eq (W1). The shaper sends, at sample k,

    omega_s = s_1 omega_d,          s_1 = min(1, omega_max / max|omega_d|)      (S1)
    omega_k = omega_{k-1} + s_2 (omega_s - omega_{k-1}),
                                    s_2 = min(1, a_max dt / max|omega_s - omega_{k-1}|)  (S2)
    u_k = (v, w) of omega_k, the inverse of eq (W1)                             (S3)

(S1) scales both wheels alike, so the command keeps its curvature w / v; (S2)
moves both wheels towards it along a straight line in wheel space, by at most
a_max dt each. omega_k is a convex combination of two points of the box
|omega| <= omega_max, so no wheel is ever asked beyond omega_max, and no
wheel's request changes by more than a_max dt in one sample. The filter's state
is omega_{k-1}, the wheel speeds last sent; it starts at 0 (the robot at rest).

Everything downstream sees u_k: the plant, the observer's commanded input
(so the observer no longer books a command the wheels cannot follow as slip)
and the recorded v, w. The law's own demand is recorded as v_demand, w_demand.
Shaping acts at the controller's samples: it needs ``time.control = "zoh"``.
"""

from __future__ import annotations

import casadi as ca

from ..errors import InvalidValue
from ..spec import POSITIVE, Parameter, Signal
from . import _time
from ._component import Component, State, Values
from .plants import TRACK, WHEEL_RADIUS
from .plants._wheels import achieved_velocity, wheel_commands

SHAPING = Parameter("command.shaping", False, "-", "limit the wheel speeds and accelerations "
                    "the command asks for (a command filter with the last sent wheel speeds "
                    "as its state)", "docs/PLANTS.md (command shaping)", role="structural")
#: Half the servo's limit (plant.wheel_speed_max, 40 rad/s), so that a servo behind on
#: its command still has room to catch up.
WHEEL_SPEED_MAX = Parameter("command.wheel_speed_max", 20.0, "rad/s", "the largest wheel speed "
                            "the command may ask for, eq (S1)",
                            "docs/PLANTS.md (command shaping)", POSITIVE)
#: The actuated plant's servo limit (plant.wheel_accel_max): ask no faster change than it makes.
WHEEL_ACCEL_MAX = Parameter("command.wheel_accel_max", 60.0, "rad/s^2", "the largest change of "
                            "a wheel's requested speed per second, eq (S2)",
                            "docs/PLANTS.md (command shaping)", POSITIVE)
STATES = (State("command_wheel_R", "rad/s", "the speed the shaper last asked of the right wheel, "
                "eq (S2)"),
          State("command_wheel_L", "rad/s", "the speed the shaper last asked of the left wheel, "
                "eq (S2)"))
SIGNALS = (Signal("v_demand", "m/s", "forward velocity the law asks for, before shaping",
                  r"$v_d$", "law"),
           Signal("w_demand", "rad/s", "turn rate the law asks for, before shaping",
                  r"$\omega_d$", "law"))


def _limited(step, bound):
    """``step`` scaled by min(1, bound / max|step|): a bound > 0 on both elements."""
    largest = ca.fmax(ca.fabs(step[0]), ca.fabs(step[1]))
    return step * (bound / ca.fmax(largest, bound))


class CommandShaper(Component):
    """Eq (S1)-(S3): the command limited to the wheels' speed and acceleration."""

    name = "command"
    description = "command shaping: wheel speed and acceleration limits"
    parameters = (WHEEL_SPEED_MAX, WHEEL_ACCEL_MAX, WHEEL_RADIUS, TRACK)
    states = STATES
    signals = SIGNALS

    def initial_state(self, p: Values) -> ca.SX:
        """The robot at rest: no wheel speed sent yet."""
        return ca.SX.zeros(2)

    def shape(self, u_demand, last, p: Values) -> tuple[ca.SX, ca.SX]:
        """(u_k, omega_k): the command sent at this sample and the wheel speeds it asks for,
        eq (S1)-(S3), from the law's ``u_demand`` and the wheel speeds ``last`` sent."""
        rho, track = p[WHEEL_RADIUS], p[TRACK]
        target = _limited(wheel_commands(u_demand, rho, track), p[WHEEL_SPEED_MAX])  # (S1)
        sent = last + _limited(target - last, p[WHEEL_ACCEL_MAX] * p[_time.DT])  # (S2)
        return achieved_velocity(sent, rho, track), sent  # (S3)

    def validate(self, value_of) -> None:
        if value_of(_time.CONTROL.key) != "zoh":
            raise InvalidValue(SHAPING.key, "the command filter acts at the controller's "
                                            "samples: set time.control = \"zoh\"")
