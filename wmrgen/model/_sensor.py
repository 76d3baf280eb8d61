"""The pose sensor: Gaussian measurement noise and a fixed delay in whole samples.

The controller (the law, the compensation and the observer) sees the measured
pose, never the true one. At sample k the sensor measures

    m_k = (x_k + sigma_x n_k0, y_k + sigma_y n_k1, theta_k + sigma_theta n_k2)

with n_kc = normal(c(stream, k, c), key(seed)) from the counter-based
generator of :mod:`._squares` (Widynski's Squares, Box-Muller), and the
controller reads m_{k - delay}: the delayed measurements are kept in the
closed-loop state, filled with the initial pose (the robot stood there before
t = 0). The noise depends only on the seed, the stream, the step and the
channel, so a run draws the same noise on any thread, Dask worker or SIMD lane;
a sweep gives its run i the stream i. Both act at the controller's samples:
they need ``time.control = "zoh"``. The recorded pose and posture errors are
the true ones, so the metrics judge the robot, not its measurement.
"""

from __future__ import annotations

import casadi as ca

from ..errors import InvalidValue
from ..spec import NONNEGATIVE, Parameter, Rule, Signal
from . import _time
from ._component import Component, Values
from ._squares import counter, key_from_seed, normal

#: A whole number in [0, 2^32): a seed; in [0, 2^27): a stream (the counter's run field).
SEED_RULE = Rule("whole, 0 to 2^32 - 1", lambda x: (x >= 0) * (x <= 2.0 ** 32 - 1) * (x % 1 == 0),
                 0.0, 2.0 ** 32 - 1)
STREAM_RULE = Rule("whole, 0 to 2^27 - 1", lambda x: (x >= 0) * (x <= 2.0 ** 27 - 1) * (x % 1 == 0),
                   0.0, 2.0 ** 27 - 1)
DELAY_RULE = Rule("whole, 0 to 100", lambda x: (x >= 0) * (x <= 100) * (x % 1 == 0), 0.0, 100.0)

NOISE = Parameter("sensor.noise", False, "-", "Gaussian noise on the measured pose (sigma in "
                  "sensor.sigma)", "docs/PLANTS.md (sensor)", role="structural")
DELAY = Parameter("sensor.delay", 0.0, "samples", "the controller reads the pose measured this "
                  "many samples ago", "docs/PLANTS.md (sensor)", DELAY_RULE, role="structural")
SIGMA = Parameter("sensor.sigma", (0.01, 0.01, 0.005), "m, m, rad", "standard deviation of the "
                  "noise on x, y and theta", "docs/PLANTS.md (sensor)", NONNEGATIVE)
SEED = Parameter("sensor.seed", 0.0, "-", "seed of the noise (the generator's key)",
                 "docs/PLANTS.md (sensor)", SEED_RULE, role="setting")
KEY = Parameter("sensor.key", (0.0, 0.0), "-", "the generator's key (hi, lo), derived from "
                "sensor.seed; not to be set", "docs/PLANTS.md (sensor)")
STREAM = Parameter("sensor.stream", 0.0, "-", "noise stream: runs of one seed and stream see "
                   "the same noise (a sweep gives its run i the stream i)",
                   "docs/PLANTS.md (sensor)", STREAM_RULE)
#: The measured pose, recorded when a sensor is in the loop.
SIGNALS = (Signal("x_measured", "m", "x as the sensor gives it to the controller", r"$x_m$",
                  "sensor", 0),
           Signal("y_measured", "m", "y as the sensor gives it to the controller", r"$y_m$",
                  "sensor", 1),
           Signal("theta_measured", "rad", "theta as the sensor gives it to the controller",
                  r"$\theta_m$", "sensor", 2))


class Sensor(Component):
    """The pose measurement of a structure with ``delay`` samples and ``noise`` on or off."""

    name = "sensor"
    description = "pose measurement with Gaussian noise and a delay in samples"

    def __init__(self, noise: bool = False, delay: int = 0):
        self.noise, self.delay = noise, delay
        self.parameters = (SIGMA, KEY, STREAM) if noise else ()

    @property
    def active(self) -> bool:
        return self.noise or self.delay > 0

    @property
    def n_states(self) -> int:
        """The delayed measurements m_{k-1}, ..., m_{k-delay}, 3 each."""
        return 3 * self.delay

    def initial_state(self, pose0):
        return ca.repmat(pose0, self.delay, 1) if self.delay else ca.SX(0, 1)

    def measure(self, pose, k, p: Values):
        """m_k: the pose with the noise of sample k (or the pose itself)."""
        if not self.noise:
            return pose
        sigma, key = p[SIGMA], p[KEY]
        draws = [normal(*counter(p[STREAM], k, channel), key[0], key[1]) for channel in range(3)]
        return pose + sigma * ca.vertcat(*draws)

    def read(self, pose, buffer, k, p: Values):
        """(what the controller reads at sample k, the buffer after it)."""
        m = self.measure(pose, k, p)
        if not self.delay:
            return m, buffer
        delayed = ca.vertcat(m, buffer)
        return delayed[3 * self.delay:], delayed[:3 * self.delay]

    def validate(self, value_of) -> None:
        if self.active and value_of(_time.CONTROL.key) != "zoh":
            key = NOISE.key if self.noise else DELAY.key
            raise InvalidValue(key, "noise and delay act at the controller's samples: set "
                               "time.control = \"zoh\"")


def resolve(value_of, given) -> dict:
    """The key of ``sensor.seed`` (sensor.key is derived, never given)."""
    if KEY.key in given:
        raise InvalidValue(KEY.key, "is derived from sensor.seed; set the seed instead")
    return {KEY.key: key_from_seed(int(value_of(SEED.key)))}
