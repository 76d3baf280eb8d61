"""The plants: the paper's kinematic robot of eq (1)-(4), and robots that cannot
achieve every command at once (wheel servos with lag and limits)."""

from ._actuated import Actuated
from ._kinematic import Kinematic
from ._wheels import TRACK, WHEEL_RADIUS, achieved_velocity, wheel_commands

__all__ = ["Actuated", "Kinematic", "TRACK", "WHEEL_RADIUS", "achieved_velocity",
           "wheel_commands"]
