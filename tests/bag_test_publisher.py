"""Test publisher process: N JointState + Imu messages with known contents at a fixed rate.

Waits until `--subscribers` readers match before sending, so nothing is lost to discovery,
then prints "done N" and exits.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rclpy  # noqa: E402
from bag_messages import imu, joint_state  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--count", type=int, default=200)
    p.add_argument("--rate", type=float, default=200.0)
    p.add_argument("--qos", choices=["sensor", "reliable"], default="reliable")
    p.add_argument("--subscribers", type=int, default=1)
    p.add_argument("--timeout", type=float, default=20.0)
    p.add_argument("--linger", type=float, default=0.5)
    a = p.parse_args()
    rclpy.init()
    node = rclpy.create_node("bag_test_publisher")
    qos = qos_profile_sensor_data if a.qos == "sensor" else QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, "/joint_states", qos),
            node.create_publisher(Imu, "/imu/data", qos)]
    deadline = time.monotonic() + a.timeout
    while any(pub.get_subscription_count() < a.subscribers for pub in pubs):
        if time.monotonic() > deadline:
            print("timeout waiting for subscribers", flush=True)
            return 1
        time.sleep(0.02)
    time.sleep(0.2)  # let the readers' side of the match settle too
    payloads = [(serialize_message(joint_state(i)), serialize_message(imu(i)))
                for i in range(a.count)]
    period = 1.0 / a.rate
    t0 = time.monotonic()
    for i, (js, im) in enumerate(payloads):
        delay = t0 + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        pubs[0].publish(js)
        pubs[1].publish(im)
    print(f"done {a.count}", flush=True)
    time.sleep(a.linger)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
