"""MuJoCo as the plant: a physics model of a differential-drive robot.

The robot's dynamics are MuJoCo's, outside the CasADi graphs: the structure's
library holds the sampled controller only (``controller_sample``: the law,
the compensation and the observer's update at one sample), and
:mod:`wmrgen.sim._mujoco` steps MuJoCo between the samples with the command
held, reading point C's pose from the chassis. The MJCF model is written from
this plant's keys (:mod:`wmrgen.sim._mujoco_model`). Needs the optional extra
``wmrgen[mujoco]``.
"""

from __future__ import annotations

from ...errors import InvalidValue
from ...spec import POSITIVE, Constraint, Parameter
from .. import _time
from .._component import Plant
from .._plant import DISTURBANCE_MODEL
from ._actuated import SPEED_MAX
from ._dynamic import FRICTION, MASS, SERVO_GAIN, TORQUE_MAX
from ._wheels import R_OFFSET, R_OFFSET_RULE, TORQUE_L, TORQUE_R, TRACK, WHEEL_RADIUS, WHEEL_SIGNALS

PHYSICS_STEP = Parameter("plant.physics_step", 0.001, "s", "MuJoCo's time step; it must divide "
                         "time.dt", "docs/PLANTS.md (MuJoCo)", POSITIVE)
#: dt / physics step must be this close to a whole number (relative), like t_end / dt.
STEP_TOLERANCE = 1e-9


def _divides(dt, step):
    """step <= dt and dt / step whole (to STEP_TOLERANCE); arithmetic only, so that it
    works on floats, arrays and CasADi symbols alike."""
    ratio = dt / step
    off = abs((ratio + 0.5) % 1.0 - 0.5)  # distance to the nearest whole number
    return (step <= dt) * (off <= STEP_TOLERANCE * ratio)


class Mujoco(Plant):
    """A MuJoCo differential drive: box chassis, two velocity-servo wheels, a caster."""

    name = "mujoco"
    description = ("MuJoCo physics: box chassis, two driven wheels with velocity servos, a "
                   "frictionless caster, on a plane with friction")
    parameters = (WHEEL_RADIUS, TRACK, MASS, FRICTION, SERVO_GAIN, TORQUE_MAX, SPEED_MAX,
                  PHYSICS_STEP, R_OFFSET)
    constraints = (Constraint((_time.DT.key, PHYSICS_STEP.key), _divides,
                              lambda dt, step: f"must divide time.dt = {dt} into whole physics "
                                               f"steps, got {step}", "dt / physics_step is whole"),
                   R_OFFSET_RULE)
    signals = (*WHEEL_SIGNALS, TORQUE_R, TORQUE_L)
    #: Its dynamics are not a CasADi graph: the simulator steps MuJoCo itself.
    external = True

    def validate(self, value_of) -> None:
        if value_of(_time.CONTROL.key) != "zoh":
            raise InvalidValue(_time.CONTROL.key, "the mujoco plant is stepped between the "
                               "samples of a sampled controller: set time.control = \"zoh\"")
        if value_of(DISTURBANCE_MODEL.key) != "none":
            raise InvalidValue(DISTURBANCE_MODEL.key, "the mujoco plant has its own traction "
                               "and slip; the slip of eq (2)-(4) is not added to it: set "
                               "disturbance.model = \"none\"")
