"""The A1 torque-speed envelope in the MJCF: a joint driven at its full torque saturates
below its speed limit (the back-EMF damping), and would not without the envelope."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from wow_orin_description import load_robot
from wow_orin_description.mjcf import ModelOptions, build_mjcf, joint_damping
from wow_orin_description.robot import robot_from_dict

ROBOT = load_robot()


def torque_driven(motor_envelope: bool) -> mujoco.MjModel:
    """The nominal design on a fixed base, no floor, no gravity, no joint limits, and every
    actuator a pure torque source (force = ctrl, still clamped to the joint's torque limit)."""
    xml = build_mjcf(0.31, 0.36, ModelOptions(motor_envelope=motor_envelope, floor=False))
    xml = xml.replace('<freejoint name="root"/>', "")
    xml = re.sub(r"<keyframe>.*</keyframe>", "", xml, flags=re.S)  # its qpos has the free joint
    m = mujoco.MjModel.from_xml_string(xml)
    m.opt.gravity[:] = 0.0
    m.jnt_limited[:] = 0
    m.actuator_ctrllimited[:] = 0
    m.actuator_gainprm[:, 0] = 1.0
    m.actuator_biasprm[:, :3] = 0.0
    return m


def peak_speed_ratio(m: mujoco.MjModel, seconds: float = 1.0) -> dict[str, tuple[float, float]]:
    """Per joint, driven alone at +torque limit (others unpowered): (peak |qd|, final |qd|)
    over its speed limit."""
    d = mujoco.MjData(m)
    out = {}
    for k, jt in enumerate(ROBOT.joints):
        mujoco.mj_resetData(m, d)
        d.ctrl[k] = 10.0 * jt.torque_limit  # beyond the limit: the force range clamps it
        dof = m.jnt_dofadr[m.joint(jt.name).id]
        peak = 0.0
        for _ in range(round(seconds / m.opt.timestep)):
            mujoco.mj_step(m, d)
            peak = max(peak, abs(float(d.qvel[dof])))
        assert abs(float(d.actuator_force[k])) == pytest.approx(jt.torque_limit)
        out[jt.name] = (peak / jt.velocity_limit, abs(float(d.qvel[dof])) / jt.velocity_limit)
    return out


def test_limits_come_from_the_joint_table() -> None:
    a1 = ROBOT.a1
    for jt in ROBOT.joints:
        ratio = ROBOT.transmissions[jt.transmission]
        assert jt.velocity_limit == pytest.approx(a1.max_speed_rad_s / ratio)
        assert jt.torque_limit == pytest.approx(a1.peak_torque_nm * ratio)
        assert jt.back_emf_damping == pytest.approx(jt.torque_limit / jt.velocity_limit)
        assert jt.available_torque(0.0) == jt.torque_limit
        assert jt.available_torque(jt.velocity_limit / 2) == pytest.approx(jt.torque_limit / 2)
        assert jt.available_torque(-jt.velocity_limit) == pytest.approx(0.0, abs=1e-9)
    limits = {jt.kind: round(jt.velocity_limit, 3) for jt in ROBOT.joints}
    assert limits == {"hip_roll": 21.0, "hip_yaw": 21.0, "hip_pitch": 21.0, "knee": 14.0, "ankle": 10.5}
    # The model's joint damping is the passive table value plus the back-EMF term, on the
    # motor's joint only (the coupled hip roll is driven through the linkage).
    m = mujoco.MjModel.from_xml_string(build_mjcf(0.31, 0.36))
    for jt in ROBOT.joints:
        assert m.dof_damping[m.jnt_dofadr[m.joint(jt.name).id]] == pytest.approx(
            ROBOT.joint_damping + jt.back_emf_damping, rel=1e-5)
    assert joint_damping(ROBOT, ROBOT.coupled_joint) == ROBOT.joint_damping


def test_full_torque_saturates_below_the_speed_limit() -> None:
    ratios = peak_speed_ratio(torque_driven(motor_envelope=True))
    for name, (peak, final) in ratios.items():
        assert peak < 1.0, (name, peak)
        assert final > 0.6, (name, final)  # and it does get near it: the envelope is not a brake
        assert final == pytest.approx(peak, rel=0.05), name  # saturated, not still accelerating


def test_without_the_envelope_the_same_torque_overspeeds() -> None:
    ratios = peak_speed_ratio(torque_driven(motor_envelope=False), seconds=0.3)
    assert all(peak > 1.0 for peak, _ in ratios.values()), ratios


def test_clamp_model_has_no_back_emf() -> None:
    raw = dict(ROBOT.raw)
    raw["a1"] = {**raw["a1"], "torque_speed": "clamp"}
    assert all(j.back_emf_damping == 0.0 for j in robot_from_dict(raw).joints)
    raw["a1"]["torque_speed"] = "magic"
    with pytest.raises(ValueError, match="torque_speed"):
        robot_from_dict(raw)


def test_position_actuator_at_full_error_stays_below_the_limit() -> None:
    """As the policy drives it: a position target at the far end of the range."""
    m = torque_driven(motor_envelope=True)
    pos = mujoco.MjModel.from_xml_string(build_mjcf(0.31, 0.36))
    m.actuator_gainprm[:] = pos.actuator_gainprm
    m.actuator_biasprm[:] = pos.actuator_biasprm
    d = mujoco.MjData(m)
    for k, jt in enumerate(ROBOT.joints):
        mujoco.mj_resetData(m, d)
        d.ctrl[k] = 50.0  # far away: |kp (ctrl - q)| stays above the torque limit
        dof = m.jnt_dofadr[m.joint(jt.name).id]
        qd = []
        for _ in range(200):
            mujoco.mj_step(m, d)
            qd.append(abs(float(d.qvel[dof])))
        assert np.max(qd) < jt.velocity_limit, jt.name
