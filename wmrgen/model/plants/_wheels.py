"""A differential drive's two wheels: (v, w) to wheel speeds and back.

v is the forward speed of the axle midpoint, w the yaw rate; the right and
left wheels, of radius rho on a track of width b, turn at
omega_R,L = (v +- (b / 2) w) / rho (Siegwart, Nourbakhsh and Scaramuzza,
*Introduction to Autonomous Mobile Robots*, 2nd ed., 2011, section 3.2.1).
"""

from __future__ import annotations

import casadi as ca

from ...spec import POSITIVE, Constraint, Parameter, Signal

WHEEL_RADIUS = Parameter("plant.wheel_radius", 0.15, "m", "radius of each driven wheel",
                         "docs/PLANTS.md (W1)", POSITIVE)
TRACK = Parameter("plant.track", 0.6, "m", "track width: distance between the two driven wheels",
                  "docs/PLANTS.md (W1)", POSITIVE)


R_OFFSET = Parameter("plant.r_offset", 0.0, "m", "the robot's own r minus robot.r, the r the "
                     "law and observer assume (0: the model is right)", "docs/PLANTS.md (mismatch)")
#: The robot's own r, robot.r + plant.r_offset, is a distance: not negative.
R_OFFSET_RULE = Constraint(("robot.r", R_OFFSET.key), lambda r, offset: r + offset >= 0,
                           lambda r, offset: f"makes the robot's own r = robot.r + plant.r_offset "
                                             f"= {r + offset:g} m negative", "r + r_offset >= 0")
#: What a plant with wheels records (each plant's ``signals`` picks its own).
WHEEL_SPEED_R = Signal("wheel_speed_R", "rad/s", "right wheel speed", r"$\omega_R$", "plant")
WHEEL_SPEED_L = Signal("wheel_speed_L", "rad/s", "left wheel speed", r"$\omega_L$", "plant")
V_ACHIEVED = Signal(
    "v_achieved", "m/s", "forward velocity the robot achieves (actuated, zoh: mean over the sample)",
    r"$v_a$", "plant")
W_ACHIEVED = Signal(
    "w_achieved", "rad/s", "turn rate the robot achieves (actuated, zoh: mean over the sample)",
    r"$\omega_a$", "plant")
TORQUE_R = Signal("torque_R", "N m", "right wheel's motor torque", r"$\tau_R$", "plant")
TORQUE_L = Signal("torque_L", "N m", "left wheel's motor torque", r"$\tau_L$", "plant")
WHEEL_SIGNALS = (WHEEL_SPEED_R, WHEEL_SPEED_L, V_ACHIEVED, W_ACHIEVED)


def wheel_commands(u, rho, track):
    """(omega_R, omega_L) [rad/s] that give u = (v, w), eq (W1)."""
    half = 0.5 * track
    return ca.vertcat(u[0] + half * u[1], u[0] - half * u[1]) / rho


def achieved_velocity(omega, rho, track):
    """(v, w) of the wheel speeds (omega_R, omega_L), the inverse of eq (W1)."""
    return ca.vertcat(0.5 * rho * (omega[0] + omega[1]), rho * (omega[0] - omega[1]) / track)
