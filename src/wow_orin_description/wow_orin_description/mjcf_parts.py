"""The parts every robot's MJCF shares, so that the batched engine finds the same names in
each model (base_link, floor, the IMU site and sensors, foot sites, one position actuator and
`<name>_tau` / `_pos` / `_vel` sensors per actuated joint) and the physics settings (contact
class, floor, integrator, time step) are the same for every robot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wow_orin_description.geometry import Inertial
from wow_orin_description.robot import RobotSpec


def f(*xs: float) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def inertial(i: Inertial) -> str:
    return f'<inertial pos="{f(*i.com)}" mass="{i.mass:.6g}" diaginertia="{f(*i.diag)}"/>'


def full_inertial(mass: float, com: Sequence[float], inertia: np.ndarray) -> str:
    """An inertial with a full 3x3 inertia about the COM (a merged body's)."""
    i = inertia
    return (f'<inertial pos="{f(*com)}" mass="{mass:.6g}" '
            f'fullinertia="{f(i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])}"/>')


def floor(options) -> str:
    if not options.floor:
        return ""
    return (f'<geom name="floor" type="plane" size="0 0 0.05" material="grid" '
            f'contype="0" conaffinity="1" priority="1" friction="{options.floor_friction:.6g} 0.005 0.0001"/>')


def position_actuator(name: str, kp: float, kd: float, lo: float, hi: float, torque_limit: float) -> str:
    """PD inside the physics step; the force range is the joint's torque limit."""
    return (f'<position name="{name}" joint="{name}" kp="{kp:.6g}" kv="{kd:.6g}" '
            f'ctrlrange="{f(lo, hi)}" forcerange="{f(-torque_limit, torque_limit)}"/>')


def sensors(spec: RobotSpec, hinge_names: Sequence[str]) -> list[str]:
    """IMU (gyro, accelerometer, orientation), every hinge's position and velocity, each
    actuator's torque, each foot's position, velocity and normal force."""
    out = [
        f'<gyro name="imu_gyro" site="{spec.sensors.imu_site}"/>',
        f'<accelerometer name="imu_acc" site="{spec.sensors.imu_site}"/>',
        f'<framequat name="imu_quat" objtype="site" objname="{spec.sensors.imu_site}"/>',
    ]
    out += [f'<jointpos name="{n}_pos" joint="{n}"/>' for n in hinge_names]
    out += [f'<jointvel name="{n}_vel" joint="{n}"/>' for n in hinge_names]
    out += [f'<actuatorfrc name="{jt.name}_tau" actuator="{jt.name}"/>' for jt in spec.joints]
    for foot in spec.sensors.foot_sites:
        out += [
            f'<framepos name="{foot}_pos" objtype="site" objname="{foot}"/>',
            f'<framelinvel name="{foot}_vel" objtype="site" objname="{foot}"/>',
            f'<touch name="{foot}_force" site="{foot}_touch"/>',
        ]
    return out


def foot(side: str, center: Sequence[float], size: Sequence[float]) -> str:
    """The foot's contact box, its sole site (`<side>_foot`, bottom centre of the box) and the
    touch site around it."""
    c = tuple(center)
    return (f'<geom name="{side}_foot_geom" class="contact" type="box" pos="{f(*c)}"\n'
            f'                    size="{f(*(x / 2 for x in size))}"/>\n'
            f'              <site name="{side}_foot" pos="{f(c[0], 0, c[2] - size[2] / 2)}"\n'
            f'                    size="0.01"/>\n'
            f'              <site name="{side}_foot_touch" type="box" pos="{f(*c)}" group="4"\n'
            f'                    size="{f(*(x / 2 + 0.005 for x in size))}"/>')


def begin(name: str, thigh: float, shin: float, options, spec: RobotSpec | None):
    """What every builder starts from: the spec (the registry's `name` if None), the design
    checked, the options, the default pose and one position actuator per actuated joint
    (its own range; Wow Orin's shared roll narrows its range itself)."""
    from wow_orin_description.mjcf import ModelOptions
    from wow_orin_description.robots import load_robot

    spec = spec or load_robot(name)
    thigh, shin = spec.check_design(thigh, shin)
    o = options or ModelOptions()
    actuators = [position_actuator(jt.name, o.kp.get(jt.name, jt.kp), o.kd.get(jt.name, jt.kd),
                                   jt.lower, jt.upper, jt.torque_limit) for jt in spec.joints]
    return spec, thigh, shin, o, spec.default_pose(thigh, shin), actuators


def document(model: str, options, body: str, actuators: list[str], sensor_lines: list[str],
             qpos: Sequence[float], ctrl: Sequence[float], constraints: str = "") -> str:
    """The whole MJCF: shared defaults, floor and light, the robot's `body` (base_link and
    below), its `constraints` sections (equality, tendon), actuators, sensors and the `home`
    keyframe."""
    o = options
    return f"""<mujoco model="{model}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{o.timestep:.6g}" integrator="{o.integrator}"/>
  <size memory="2M"/>
  <default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" density="0"
        rgba="0.2 0.2 0.2 1"/></default>
    <default class="contact"><geom contype="1" conaffinity="0" condim="3" density="0"
        friction="1.0 0.005 0.0001" rgba="0.8 0.4 0.1 1"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".35 .4 .45"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    {floor(o)}
    {body.strip()}
  </worldbody>
{constraints}  <actuator>
    {chr(10).join("    " + a for a in actuators).strip()}
  </actuator>
  <sensor>
    {chr(10).join("    " + s for s in sensor_lines).strip()}
  </sensor>
  <keyframe>
    <key name="home" qpos="{f(*qpos)}" ctrl="{f(*ctrl)}"/>
  </keyframe>
</mujoco>
"""
