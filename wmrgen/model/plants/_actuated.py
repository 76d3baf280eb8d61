"""The kinematic robot behind wheel velocity servos: lag, speed and acceleration limits.

Each wheel follows its speed command c = clamp(omega_cmd, +-omega_max) with a
first-order lag whose acceleration is limited (docs/PLANTS.md, eq (A1)):

    omega' = clamp((c - omega) / tau, -a_max, a_max)

The clamps are hard (fmin/fmax), as a servo's limits are: CasADi differentiates
them piecewise, the SIMD batch has vector min/max, and verify proves the laws on
eq (1), not on this plant. With the command held over a sample (``zoh``), the
step response of (A1) is solved exactly (A2): a ramp at the limit while the gap
exceeds a_max tau, then the lag's exponential; eq (1) is driven by the mean
achieved velocity over the sample, so that tau -> 0 gives the kinematic plant.
In the ``continuous`` mode RK4 integrates (A1) with the rest of the loop, which
is stable only for dt below about 2.785 tau (RK4 on the real axis).
"""

from __future__ import annotations

import casadi as ca

from ...spec import POSITIVE, Constraint, Parameter
from .._component import Plant, State, Values
from .. import _time
from ._wheels import (R_OFFSET, R_OFFSET_RULE, TRACK, WHEEL_RADIUS, WHEEL_SIGNALS, achieved_velocity,
                      wheel_commands)

TAU = Parameter("plant.tau", 0.05, "s", "time constant of each wheel's velocity servo",
                "docs/PLANTS.md (A1)", POSITIVE)
SPEED_MAX = Parameter("plant.wheel_speed_max", 40.0, "rad/s", "largest wheel speed a servo "
                      "reaches", "docs/PLANTS.md (A1)", POSITIVE)
ACCEL_MAX = Parameter("plant.wheel_accel_max", 60.0, "rad/s^2", "largest wheel acceleration a "
                      "servo gives (60: about mu g / rho for mu = 0.9, rho = 0.15 m)",
                      "docs/PLANTS.md (A1)", POSITIVE)
#: dt / tau below this keeps RK4 of the lag stable with a margin (its real-axis limit is 2.785).
RK4_LAG_LIMIT = 2.5


def clamp(x, low, high):
    return ca.fmin(ca.fmax(x, low), high)


def servo_target(u, p: Values):
    """c = the wheel speed commands of u, each clamped to +-omega_max."""
    limit = p[SPEED_MAX]
    return clamp(wheel_commands(u, p[WHEEL_RADIUS], p[TRACK]), -limit, limit)


def held_response(omega0, c, tau, accel, dt):
    """(omega(dt), mean of omega over [0, dt]) of eq (A1) from omega0 with c held, eq (A2).

    A ramp at +-accel for T = min(max(|c - omega0| / accel - tau, 0), dt), then the
    exponential approach to c over the remaining R = dt - T.
    """
    gap = c - omega0
    direction = ca.sign(gap)
    ramp = ca.fmin(ca.fmax(ca.fabs(gap) / accel - tau, 0), dt)
    left = ca.fabs(gap) - accel * ramp  # the gap when the lag takes over
    rest = dt - ramp
    decay = ca.exp(-rest / tau)
    end = c - direction * left * decay
    integral = (ramp * omega0 + direction * accel * ramp ** 2 / 2 + c * rest
                - direction * left * tau * (1 - decay))
    return end, integral / dt


class Actuated(Plant):
    """Eq (1)-(4) driven by the velocity two wheel servos achieve, eq (A1)-(A2)."""

    name = "actuated"
    description = "kinematic robot behind wheel velocity servos with lag and limits"
    parameters = (WHEEL_RADIUS, TRACK, TAU, SPEED_MAX, ACCEL_MAX, R_OFFSET)
    constraints = (R_OFFSET_RULE,)
    states = tuple(State(s.name, s.unit, s.meaning) for s in WHEEL_SIGNALS[:2])
    signals = WHEEL_SIGNALS

    def achieved(self, s, u, p: Values):
        return achieved_velocity(s, p[WHEEL_RADIUS], p[TRACK])

    def rate(self, s, u, p: Values):
        accel = p[ACCEL_MAX]
        return clamp((servo_target(u, p) - s) / p[TAU], -accel, accel)

    def held(self, s, u, p: Values, dt):
        end, mean = held_response(s, servo_target(u, p), p[TAU], p[ACCEL_MAX], dt)
        return achieved_velocity(mean, p[WHEEL_RADIUS], p[TRACK]), end

    def recorded(self, s, u, u_achieved, p: Values) -> dict:
        v, w = ca.vertsplit(u_achieved)
        return {"wheel_speed_R": s[0], "wheel_speed_L": s[1], "v_achieved": v, "w_achieved": w}

    def mode_constraints(self, mode: str):
        if mode != "continuous":
            return ()
        return (Constraint((_time.DT.key, TAU.key), lambda dt, tau: dt <= RK4_LAG_LIMIT * tau,
                           lambda dt, tau: f"must be at least time.dt / {RK4_LAG_LIMIT} = "
                                           f"{dt / RK4_LAG_LIMIT:g} s in the continuous mode "
                                           f"(RK4 of the wheel lag is unstable beyond), got "
                                           f"{tau}; or set time.control = \"zoh\", where the lag "
                                           "is solved exactly", f"dt <= {RK4_LAG_LIMIT} tau",
                           TAU.key),)
