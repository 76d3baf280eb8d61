"""Runs on the ``mujoco`` plant: MuJoCo stepped between the samples of the generated
controller.

At each sample k (t = k dt) the chassis's pose gives point C's, robot.r ahead
of the axle midpoint; the structure's compiled ``controller_sample`` gives the
command, the observer's next state and the signals; the command becomes the
two wheels' speed commands (W1) and MuJoCo takes dt / physics_step steps with
it held. The plant's own signals (wheel speeds, the chassis's velocity, the
actuators' torques) are read from MuJoCo at the sample. A MuJoCo instability
(its warnings BADQPOS, BADQVEL, BADQACC) or a chassis tipped over (tilted
beyond :data:`TIP_OVER`) ends the run: the remaining samples are NaN and the
run is ``diverged`` at that time, with the reason. One
MjModel and MjData per run; the same keys give the same bytes.
"""

from __future__ import annotations

import math

import numpy as np

from .._metrics import Divergence
from ..errors import MissingExtra
from ..model import DT, R
from ..model.plants import PHYSICS_STEP, R_OFFSET
from ._mujoco_model import WHEELS, mjcf

MISSING = "plant.kind = \"mujoco\" needs MuJoCo: pip install 'wmrgen[mujoco]'"
#: Tilt of the chassis from upright [deg] beyond which it has tipped over: its wheels
#: leave the ground and a differential drive cannot right itself.
TIP_OVER = 45.0


def import_mujoco():
    """The mujoco module, or one line naming the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise MissingExtra(MISSING) from None
    return mujoco


def yaw(quaternion) -> float:
    """Heading [rad] of a MuJoCo quaternion (w, x, y, z), about the world's z axis."""
    w, x, y, z = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MujocoRun:
    """One run: its MjModel and MjData, the controller, and the loop's buffers."""

    def __init__(self, structure, library, p: np.ndarray, pose0):
        self.mujoco = import_mujoco()
        a = structure.assemble()
        keys = {e.name: float(value) for e, value in zip(a.entries, p)}
        self.r, self.dt = keys[R.key] + keys[R_OFFSET.key], keys[DT.key]  # the robot's own r
        self.n_sub = int(round(self.dt / keys[PHYSICS_STEP.key]))
        self.rho, self.track = keys["plant.wheel_radius"], keys["plant.track"]
        x, y, theta = (float(v) for v in pose0)
        axle = (x - self.r * math.cos(theta), y - self.r * math.sin(theta), theta)
        self.model = self.mujoco.MjModel.from_xml_string(mjcf(keys, axle))
        self.data = self.mujoco.MjData(self.model)
        self.mujoco.mj_forward(self.model, self.data)
        self.wheels = [self.model.joint(side).dofadr[0] for side in WHEELS]
        self.angles = [self.model.joint(side).qposadr[0] for side in WHEELS]
        self.observe = (library.function("controller_observe")
                        if structure.observer_input == "achieved" else None)
        self.actuators = [self.model.actuator(side).id for side in WHEELS]
        self.bad = [int(getattr(self.mujoco.mjtWarning, f"mjWARN_BAD{w}"))
                    for w in ("QPOS", "QVEL", "QACC")]
        self.warnings = self.data.warning.number  # a live view of MuJoCo's counters
        self.upright_limit = math.cos(math.radians(TIP_OVER))
        self.sample = library.function("controller_sample")
        self.p = np.ascontiguousarray(p, dtype=np.float64)
        (X,) = library.function("initial_state")(np.array(pose0, dtype=float), self.p)
        self.X = np.ascontiguousarray(X.ravel())
        self.theta = theta  # the heading, unwrapped from sample to sample
        self.n_graph = self.sample.shapes_out[1][0]
        names = a.signal_names
        self.command = (names.index("v"), names.index("w"))  # columns of the command
        self.time = names.index("t")

    def pose(self) -> np.ndarray:
        """Point C's pose (x, y, theta) from the chassis, theta continuous in time."""
        q = self.data.qpos
        heading = yaw(q[3:7])
        self.theta += math.remainder(heading - self.theta, 2 * math.pi)
        self.heading = (math.cos(heading), math.sin(heading))  # plant_signals reads it
        return np.array([q[0] + self.r * self.heading[0], q[1] + self.r * self.heading[1],
                         self.theta])

    def plant_signals(self, row: np.ndarray) -> None:
        """wheel_speed_R, wheel_speed_L, v_achieved, w_achieved, torque_R, torque_L into
        ``row``: the wheels' hinge speeds, the axle midpoint's forward speed, the world
        z component of the chassis's angular velocity, the actuators' torques; at the
        heading :meth:`pose` read for this sample."""
        d = self.data
        qw, qx, qy, qz = d.qpos[3:7]
        wx, wy, wz = d.qvel[3:6]  # in the chassis frame: rotate by the third row of R(q)
        row[0], row[1] = d.qvel[self.wheels[0]], d.qvel[self.wheels[1]]
        row[2] = d.qvel[0] * self.heading[0] + d.qvel[1] * self.heading[1]
        row[3] = (2.0 * (qx * qz - qw * qy) * wx + 2.0 * (qy * qz + qw * qx) * wy
                  + (1.0 - 2.0 * (qx * qx + qy * qy)) * wz)
        row[4], row[5] = d.actuator_force[self.actuators[0]], d.actuator_force[self.actuators[1]]

    def unstable(self) -> tuple[str, float] | None:
        """(why, value) if the run cannot go on: MuJoCo found the state unstable in the
        last steps (its checks of qpos, qvel and qacc for NaN, Inf and values beyond
        1e10), or the chassis tipped over (value: its tilt in degrees)."""
        for code, name in zip(self.bad, ("qpos", "qvel", "qacc")):
            if self.warnings[code] > 0:
                return (f"MuJoCo found a NaN, Inf or huge value in {name}: the physics is "
                        "unstable", math.nan)
        qx, qy = self.data.qpos[4:6]
        upright = 1.0 - 2.0 * (qx * qx + qy * qy)  # cosine of the tilt
        if upright < self.upright_limit:
            tilt = math.degrees(math.acos(max(-1.0, upright)))
            return f"the chassis tipped over (tilted {tilt:.0f} degrees from upright)", tilt
        return None

    def run(self, n_points: int, n_signals: int):
        """(signals (n_points, n_signals), the Divergence MuJoCo reported or None)."""
        signals = np.full((n_points, n_signals), np.nan)
        signals[:, self.time] = np.arange(n_points) * self.dt  # t = k dt, as the graphs
        z_next, y = np.empty(len(self.X) - 3), np.empty(self.n_graph)
        k_in = np.zeros(1)
        sample = self.sample.bound([self.X, k_in, self.p], [z_next, y])
        u_obs = np.zeros(2)
        observe = (self.observe.bound([self.X, k_in, u_obs, self.p], [z_next])
                   if self.observe is not None else None)
        qpos = self.data.qpos
        half, rho, n_graph = 0.5 * self.track, self.rho, self.n_graph
        iv, iw = self.command
        ctrl, right, left = self.data.ctrl, self.actuators[0], self.actuators[1]
        step, model, data = self.mujoco.mj_step, self.model, self.data
        for k in range(n_points):
            self.X[0:3] = self.pose()
            k_in[0] = k
            sample()
            row = signals[k]
            row[:n_graph] = y
            self.plant_signals(row[n_graph:])
            if k + 1 == n_points:
                break
            v, w = y[iv], y[iw]
            if not (math.isfinite(v) and math.isfinite(w)):
                return signals, None  # the tracker judges the command itself
            ctrl[right] = (v + half * w) / rho
            ctrl[left] = (v - half * w) / rho
            before = (qpos[self.angles[0]], qpos[self.angles[1]])
            step(model, data, nstep=self.n_sub)
            if observe is not None:  # the encoders: the mean wheel speeds over the sample
                right_mean = (qpos[self.angles[0]] - before[0]) / self.dt
                left_mean = (qpos[self.angles[1]] - before[1]) / self.dt
                u_obs[0] = 0.5 * rho * (right_mean + left_mean)
                u_obs[1] = rho * (right_mean - left_mean) / self.track
                observe()
            failed = self.unstable()
            if failed:
                return signals, Divergence((k + 1) * self.dt, "mujoco", failed[1], failed[0])
            self.X[3:] = z_next
        return signals, None


def mujoco_signals(scenario, library):
    """(signals of the whole run, MuJoCo's Divergence or None) of a mujoco scenario."""
    run = MujocoRun(scenario.structure, library, scenario.parameter_vector(),
                    scenario.initial_pose)
    n_points = scenario.n_steps + 1
    return run.run(n_points, len(scenario.assembly.signals))
