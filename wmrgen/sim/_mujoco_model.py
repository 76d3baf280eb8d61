"""The MJCF model of the ``mujoco`` plant, written from its keys.

A box chassis whose body frame is the axle midpoint at wheel-centre height
(the free joint's qpos[0:3] is that point, qpos[3:7] the chassis quaternion),
two driven wheels of radius rho on a track b, on hinges about the chassis's
y axis (a positive speed drives forward), each with a velocity servo
(``<velocity kv>``: torque kv (c - omega) within +-torque_max, the command c
within +-omega_max), and a frictionless caster behind the axle that keeps the
chassis level. The wheels touch the ground through a sphere of radius rho on
their mid-plane (a collision cylinder makes two rim contacts that scrub in
turns). The plane's and the wheels' friction is mu. Every length scales with
rho and b, so that every valid set of keys gives a valid model:

- chassis: length 4/3 b, width 0.8 b (between the wheels), height rho (its
  bottom rho / 2 above the ground), mass ``plant.mass``, centred 0.25 b
  behind the axle;
- wheels: width rho / 3, mass 5 % of the chassis's each;
- caster: a sphere of radius rho / 3, 0.75 b behind the axle, 0.5 % of the
  chassis's mass; condim 1 with priority 1, so the plane's friction does not
  reach it (MuJoCo combines a pair's friction by the maximum otherwise).

MuJoCo's auto-reset after an instability is disabled, so that the simulator
sees the state that failed (``wmrgen.sim._mujoco``).
"""

from __future__ import annotations

import math

#: Actuators in this order in ``data.ctrl``.
WHEELS = ("right", "left")


def _f(x: float) -> str:
    return repr(float(x))


def mjcf(keys: dict, axle_pose: tuple[float, float, float]) -> str:
    """The MJCF text for the plant keys ``keys`` (``plant.wheel_radius`` ...) with the
    axle midpoint at ``axle_pose`` = (x [m], y [m], heading [rad])."""
    rho, track = keys["plant.wheel_radius"], keys["plant.track"]
    mass, mu = keys["plant.mass"], keys["plant.friction"]
    kv, torque, speed = keys["plant.servo_gain"], keys["plant.torque_max"], keys["plant.wheel_speed_max"]
    half_length, half_width, half_height = 2 / 3 * track, 0.4 * track, rho / 2
    caster = rho / 3
    x, y, heading = axle_pose
    wheels = "".join(
        f'      <body name="wheel_{side}" pos="0 {_f(sign * track / 2)} 0">\n'
        f'        <joint name="{side}" type="hinge" axis="0 1 0"/>\n'
        f'        <geom name="{side}_rim" type="cylinder" size="{_f(rho)} {_f(rho / 6)}" '
        f'zaxis="0 1 0" mass="{_f(0.05 * mass)}" contype="0" conaffinity="0" rgba=".1 .1 .1 1"/>\n'
        f'        <geom name="{side}_contact" type="sphere" size="{_f(rho)}" mass="0" '
        f'friction="{_f(mu)} 0.005 0.0001" group="3"/>\n'
        f'      </body>\n' for side, sign in (("right", -1.0), ("left", 1.0)))
    actuators = "".join(
        f'    <velocity name="{side}" joint="{side}" kv="{_f(kv)}" ctrlrange="{_f(-speed)} '
        f'{_f(speed)}" forcerange="{_f(-torque)} {_f(torque)}"/>\n' for side in WHEELS)
    return f"""<mujoco model="wmrgen_diff_drive">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(keys['plant.physics_step'])}" gravity="0 0 -9.81" integrator="implicitfast" cone="elliptic">
    <flag autoreset="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" friction="{_f(mu)} 0.005 0.0001" rgba=".3 .4 .5 1"/>
    <body name="chassis" pos="{_f(x)} {_f(y)} {_f(rho)}" quat="{_f(math.cos(heading / 2))} 0 0 {_f(math.sin(heading / 2))}">
      <freejoint name="root"/>
      <geom name="box" type="box" size="{_f(half_length)} {_f(half_width)} {_f(half_height)}" pos="{_f(-0.25 * track)} 0 0" mass="{_f(mass)}" rgba=".8 .5 .2 1"/>
      <geom name="caster" type="sphere" size="{_f(caster)}" pos="{_f(-0.75 * track)} 0 {_f(caster - rho)}" mass="{_f(0.005 * mass)}" condim="1" priority="1" friction="0 0 0" rgba=".9 .9 .9 1"/>
{wheels}    </body>
  </worldbody>
  <actuator>
{actuators}  </actuator>
</mujoco>
"""
