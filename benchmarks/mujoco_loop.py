"""The baseline of the MuJoCo benchmark: what a capable user writes without wmrgen's
plant, a plain Python loop that steps MuJoCo and calls the exported controller
(``wmrgen export-c``, compiled with -O2 into a shared library) through ctypes, on the
same MJCF model as ``plant.kind = "mujoco"``.

Per sample: point C's pose from the chassis, ``wmr_step``, the wheel commands, one
``mj_step(model, data, nstep)`` of the whole sample, and a row of what the user
keeps (t, pose, command, the wheels' speeds) in a preallocated array.
"""

from __future__ import annotations

import ctypes
import math
import re
import subprocess
from pathlib import Path

import numpy as np

from wmrgen.codegen._export import write_export
from wmrgen.codegen._plan import export_plan
from wmrgen.model.plants import R_OFFSET
from wmrgen.sim._mujoco_model import WHEELS, mjcf


def _struct(header: str, name: str) -> type:
    """A ctypes Structure of the exported ``name`` (every member a double or an array)."""
    body = re.search(r"typedef struct \{([^{}]*)\} " + name + ";", header).group(1)
    fields = []
    for member, size in re.findall(r"double\s+(\w+)(?:\[(\d+)\])?;", body):
        fields.append((member, ctypes.c_double * int(size) if size else ctypes.c_double))
    return type(name, (ctypes.Structure,), {"_fields_": fields})


def build(scenario, directory: Path):
    """The exported controller of ``scenario`` (its kinematic twin: the controller does
    not depend on the plant) compiled into ``directory``; returns the loop."""
    twin = scenario.with_values({"plant.kind": "kinematic"})
    write_export(export_plan(twin), directory)
    library = directory / "libwmr.so"
    sources = [str(directory / "wmr.c"), str(directory / "wmr_generated_unit.c")]  # as its Makefile
    subprocess.run(["cc", "-O2", "-fPIC", "-shared", "-o", str(library), *sources, "-lm"],
                   check=True)
    return PythonLoop(scenario, ctypes.CDLL(str(library)), (directory / "wmr.h").read_text())


def physics_only(scenario):
    """A callable that steps the same model for the whole run with no controller at all
    (the wheel servos held at 20 and 10 rad/s): the floor under any loop around MuJoCo."""
    import mujoco

    keys = {e.name: float(v) for e, v in zip(scenario.assembly.entries,
                                              scenario.parameter_vector())}
    nstep = int(round(scenario.dt / keys["plant.physics_step"]))

    def run():
        model = mujoco.MjModel.from_xml_string(mjcf(keys, (0.0, 0.0, 0.0)))
        data = mujoco.MjData(model)
        data.ctrl[:] = (20.0, 10.0)
        for _ in range(scenario.n_steps):
            mujoco.mj_step(model, data, nstep=nstep)
    return run


class PythonLoop:
    def __init__(self, scenario, lib, header: str):
        self.scenario = scenario
        Params, Output, Observer = (_struct(header, name)
                                    for name in ("wmr_params", "wmr_output", "wmr_observer"))
        self.p, self.out, self.obs = Params(), Output(), Observer()
        lib.wmr_params_default(ctypes.byref(self.p))
        self.lib = lib
        self.keys = {e.name: float(v) for e, v in zip(scenario.assembly.entries,
                                                       scenario.parameter_vector())}

    def run(self) -> np.ndarray:
        import mujoco

        s, k = self.scenario, self.keys
        r = k["robot.r"] + k[R_OFFSET.key]
        rho, half, dt = k["plant.wheel_radius"], k["plant.track"] / 2, s.dt
        x, y, theta = s.initial_pose
        model = mujoco.MjModel.from_xml_string(mjcf(k, (x - r * math.cos(theta),
                                                        y - r * math.sin(theta), theta)))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        nstep = int(round(dt / k["plant.physics_step"]))
        right, left = (model.actuator(w).id for w in WHEELS)
        dof_r, dof_l = (model.joint(w).dofadr[0] for w in WHEELS)
        n = s.n_steps + 1
        rows = np.empty((n, 8))
        pose = (ctypes.c_double * 3)()
        lib, p, obs, out = self.lib, ctypes.byref(self.p), ctypes.byref(self.obs), self.out
        qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
        step, previous = mujoco.mj_step, theta
        for i in range(n):
            qw, qx, qy, qz = qpos[3:7]
            heading = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            previous += math.remainder(heading - previous, 2 * math.pi)
            c, sn = math.cos(heading), math.sin(heading)
            pose[0], pose[1], pose[2] = qpos[0] + r * c, qpos[1] + r * sn, previous
            if i == 0 and lib.wmr_init(ctypes.byref(self.obs), p, pose) != 0:
                raise RuntimeError("wmr_init failed")
            if lib.wmr_step(obs, p, ctypes.c_double(i * dt), pose, ctypes.byref(out)) != 0:
                raise RuntimeError(f"wmr_step failed at sample {i}")
            v, w = out.v, out.w
            rows[i] = (i * dt, pose[0], pose[1], pose[2], v, w, qvel[dof_r], qvel[dof_l])
            ctrl[right] = (v + half * w) / rho
            ctrl[left] = (v - half * w) / rho
            step(model, data, nstep=nstep)
        return rows
