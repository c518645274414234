"""Deterministic JointState/Imu contents for the bag tests: message i is a pure function of i,
so a test can recompute exactly what a publisher process sent."""

from __future__ import annotations

from sensor_msgs.msg import Imu, JointState

JOINTS = [f"{side}_{j}" for side in ("left", "right") for j in ("hip", "thigh", "knee", "ankle")]
JOINTS.append("waist")


def joint_state(i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec = i
    m.header.stamp.nanosec = 7 * i % 1_000_000_000
    m.header.frame_id = "base_link"
    m.name = JOINTS
    m.position = [0.001 * i + j for j in range(9)]
    m.velocity = [-0.5 * i + j for j in range(9)]
    m.effort = [float(i % 97) * j for j in range(9)]
    return m


def imu(i: int) -> Imu:
    m = Imu()
    m.header.stamp.sec = i
    m.header.stamp.nanosec = 11 * i % 1_000_000_000
    m.header.frame_id = "imu_link"
    m.orientation.w = 1.0
    m.orientation.z = 1e-4 * i
    m.angular_velocity.x = 0.25 * i
    m.linear_acceleration.z = 9.81 + 1e-3 * i
    m.orientation_covariance[0] = float(i)
    return m


FACTORIES = {"/joint_states": joint_state, "/imu/data": imu}
