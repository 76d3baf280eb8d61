"""The plants: the paper's kinematic robot of eq (1)-(4), and robots that cannot
achieve every command at once (wheel servos with lag and limits; a rigid body with torque and traction limits; MuJoCo's physics)."""

from ._actuated import Actuated
from ._dynamic import Dynamic
from ._kinematic import Kinematic
from ._mujoco import PHYSICS_STEP, Mujoco
from ._wheels import R_OFFSET, TRACK, WHEEL_RADIUS, achieved_velocity, wheel_commands

__all__ = ["R_OFFSET", "Actuated", "Dynamic", "Kinematic", "Mujoco", "PHYSICS_STEP", "TRACK", "WHEEL_RADIUS", "achieved_velocity",
           "wheel_commands"]
