"""A rigid-body differential drive: mass, yaw inertia, wheel torque servos and traction.

The chassis's centre of mass is on the wheel axle (Fierro and Lewis, "Control
of a nonholonomic mobile robot: backstepping kinematics into dynamics",
J. Robotic Systems 14(3), 1997, with d = 0); the wheels do not slide sideways,
and each carries half the weight, N = m g / 2 (a caster carries none). Wheel
i in {R, L} meets the ground at the speed v_i = v +- (b / 2) w and pushes it
with the traction of a regularised Coulomb law (docs/PLANTS.md, eq (D1)-(D4)):

    F_i = mu N tanh((rho omega_i - v_i) / v_s)                          (D1)
    tau_i = clamp(K (c_i - omega_i), -tau_max, tau_max),
    c_i = clamp(omega_cmd_i, -omega_max, omega_max)                      (D2)
    J omega_i' = tau_i - rho F_i                                         (D3)
    m v' = F_R + F_L,   I w' = (b / 2) (F_R - F_L)                       (D4)

so |F_i| <= mu N, the traction limit, and a wheel spins or locks when its
servo asks for more. Point C moves by eq (1) with (v, w). The servos and the
traction make the plant stiff: the command is held over each sample (zoh) and
RK4 integrates pose and state in :data:`SUBSTEPS` substeps; a constraint keeps
a substep within RK4's stability for the wheel's own mode.
"""

from __future__ import annotations

import casadi as ca

from ...errors import InvalidValue
from ...spec import POSITIVE, Constraint, Parameter, Signal
from .. import _time
from .._component import Plant, State, Values
from ._actuated import SPEED_MAX, clamp
from ._wheels import (R_OFFSET, R_OFFSET_RULE, TORQUE_L, TORQUE_R, TRACK, WHEEL_RADIUS, WHEEL_SIGNALS,
                      wheel_commands)

GRAVITY = 9.81  # m/s^2
#: RK4 substeps of one sample (a sample of 10 ms gives a 1 ms physics step).
SUBSTEPS = 10
#: A substep times the wheel mode's rate stays below this (RK4's real-axis limit is 2.785).
RK4_LIMIT = 2.5

MASS = Parameter("plant.mass", 10.0, "kg", "mass of the robot", "docs/PLANTS.md (D4)", POSITIVE)
YAW_INERTIA = Parameter("plant.yaw_inertia", 0.75, "kg m^2", "yaw moment of inertia about the "
                        "axle midpoint", "docs/PLANTS.md (D4)", POSITIVE)
WHEEL_INERTIA = Parameter("plant.wheel_inertia", 0.01, "kg m^2", "moment of inertia of each wheel "
                          "with its motor", "docs/PLANTS.md (D3)", POSITIVE)
FRICTION = Parameter("plant.friction", 1.0, "-", "friction coefficient mu of wheel and ground",
                     "docs/PLANTS.md (D1)", POSITIVE)
SLIP_SPEED = Parameter("plant.slip_speed", 0.1, "m/s", "slip speed v_s at which traction reaches "
                       "76 % of mu N (tanh 1)", "docs/PLANTS.md (D1)", POSITIVE)
SERVO_GAIN = Parameter("plant.servo_gain", 2.0, "N m s/rad", "gain K of each wheel's speed servo",
                       "docs/PLANTS.md (D2)", POSITIVE)
TORQUE_MAX = Parameter("plant.torque_max", 10.0, "N m", "largest torque a wheel's motor gives",
                       "docs/PLANTS.md (D2)", POSITIVE)


def normal_force(p: Values):
    """N = m g / 2 [N] on each driven wheel."""
    return 0.5 * p[MASS] * GRAVITY


def wheel_mode_rate(mass, wheel_inertia, friction, slip_speed, servo_gain, rho):
    """(K + rho^2 mu N / v_s) / J [1/s], the wheel's own mode at its stiffest (zero slip)."""
    return (servo_gain + rho ** 2 * friction * 0.5 * mass * GRAVITY / slip_speed) / wheel_inertia


def _substep_stable(dt, mass, wheel_inertia, friction, slip_speed, servo_gain, rho):
    rate = wheel_mode_rate(mass, wheel_inertia, friction, slip_speed, servo_gain, rho)
    return dt / SUBSTEPS * rate <= RK4_LIMIT


def _substep_message(dt, mass, wheel_inertia, friction, slip_speed, servo_gain, rho):
    rate = wheel_mode_rate(mass, wheel_inertia, friction, slip_speed, servo_gain, rho)
    return (f"gives the wheel mode a rate of {rate:.4g} 1/s, too stiff for RK4 substeps of "
            f"time.dt / {SUBSTEPS} = {dt / SUBSTEPS:.4g} s (their product must be <= "
            f"{RK4_LIMIT}); lower time.dt, or raise plant.wheel_inertia or plant.slip_speed")


class Dynamic(Plant):
    """Rigid-body differential drive with torque-limited wheel servos and traction, (D1)-(D4)."""

    name = "dynamic"
    description = ("rigid-body differential drive: mass, yaw inertia, torque-limited wheel servos, "
                   "traction limit mu m g with wheel slip")
    parameters = (WHEEL_RADIUS, TRACK, MASS, YAW_INERTIA, WHEEL_INERTIA, FRICTION, SLIP_SPEED,
                  SERVO_GAIN, TORQUE_MAX, SPEED_MAX, R_OFFSET)
    constraints = (Constraint((_time.DT.key, MASS.key, WHEEL_INERTIA.key, FRICTION.key,
                               SLIP_SPEED.key, SERVO_GAIN.key, WHEEL_RADIUS.key),
                              _substep_stable, _substep_message,
                              f"dt / {SUBSTEPS} x (K + rho^2 mu m g / (2 v_s)) / J <= {RK4_LIMIT}",
                              WHEEL_INERTIA.key), R_OFFSET_RULE)
    states = tuple(State(s.name, s.unit, s.meaning) for s in (*WHEEL_SIGNALS[2:], *WHEEL_SIGNALS[:2]))
    signals = (*WHEEL_SIGNALS, TORQUE_R, TORQUE_L,
               Signal("slip_R", "m/s", "right wheel's slip speed rho omega_R - v_R", r"$s_R$",
                      "plant"),
               Signal("slip_L", "m/s", "left wheel's slip speed rho omega_L - v_L", r"$s_L$",
                      "plant"))
    substeps = SUBSTEPS

    def validate(self, value_of) -> None:
        if value_of(_time.CONTROL.key) != "zoh":
            raise InvalidValue(_time.CONTROL.key, "the dynamic plant is integrated in substeps of "
                               "a command held over each sample: set time.control = \"zoh\"")

    def _forces(self, s, u, p: Values):
        """(torques (2), traction forces F (2), slip speeds (2)) at state s under u."""
        rho, half = p[WHEEL_RADIUS], 0.5 * p[TRACK]
        v, w, omega = s[0], s[1], s[2:4]
        ground = ca.vertcat(v + half * w, v - half * w)
        slip = rho * omega - ground
        traction = p[FRICTION] * normal_force(p) * ca.tanh(slip / p[SLIP_SPEED])
        limit, torque_max = p[SPEED_MAX], p[TORQUE_MAX]
        target = clamp(wheel_commands(u, rho, 2 * half), -limit, limit)
        torque = clamp(p[SERVO_GAIN] * (target - omega), -torque_max, torque_max)
        return torque, traction, slip

    def achieved(self, s, u, p: Values):
        return s[0:2]

    def rate(self, s, u, p: Values):
        torque, traction, _ = self._forces(s, u, p)
        v_rate = (traction[0] + traction[1]) / p[MASS]
        w_rate = 0.5 * p[TRACK] * (traction[0] - traction[1]) / p[YAW_INERTIA]
        omega_rate = (torque - p[WHEEL_RADIUS] * traction) / p[WHEEL_INERTIA]
        return ca.vertcat(v_rate, w_rate, omega_rate)

    def recorded(self, s, u, u_achieved, p: Values) -> dict:
        torque, _, slip = self._forces(s, u, p)
        return {"wheel_speed_R": s[2], "wheel_speed_L": s[3], "v_achieved": s[0],
                "w_achieved": s[1], "torque_R": torque[0], "torque_L": torque[1],
                "slip_R": slip[0], "slip_L": slip[1]}
