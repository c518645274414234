"""Sustained recorder throughput: publisher process -> DDS (localhost) -> `record` -> MCAP.

Publishes JointState and Imu alternately at a fixed target rate for a fixed time from a
separate process, records them with the installed `wow_orin_bringup record`, then counts
what is in the bag. The number reported is the recorded rate with zero drops (published ==
recorded), i.e. the rate the recorder sustains, not a burst.

    python benchmarks/bag_throughput.py --json [--rate 25000] [--seconds 5] [--qos sensor]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "install/wow_orin_bag/lib/wow_orin_bag/record"


def publisher(rate: float, seconds: float, qos_name: str) -> int:
    """Child mode: publish pre-serialized JointState/Imu pairs at `rate` msg/s in total."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    rclpy.init()
    node = rclpy.create_node("bag_throughput_publisher")
    qos = qos_profile_sensor_data if qos_name == "sensor" else QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub_js = node.create_publisher(JointState, "/joint_states", qos)
    pub_imu = node.create_publisher(Imu, "/imu/data", qos)
    js = JointState(name=[f"joint_{j}" for j in range(9)], position=[0.1] * 9,
                    velocity=[0.2] * 9, effort=[0.3] * 9)
    js.header.frame_id = "base_link"
    imu = Imu()
    imu.header.frame_id = "imu_link"
    payload = (serialize_message(js), serialize_message(imu))
    deadline = time.monotonic() + 20
    while pub_js.get_subscription_count() < 1 or pub_imu.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print(json.dumps({"error": "recorder never subscribed"}), flush=True)
            return 1
        time.sleep(0.01)
    time.sleep(0.5)
    pairs = int(rate * seconds / 2)
    period = 2.0 / rate
    publish_js, publish_imu = pub_js.publish, pub_imu.publish
    t0 = time.monotonic()
    i = 0
    while i < pairs:
        # Publish everything that is due (batches when we are behind), then sleep a little.
        due = min(pairs, int((time.monotonic() - t0) / period) + 1)
        while i < due:
            publish_js(payload[0])
            publish_imu(payload[1])
            i += 1
        time.sleep(0.0005)
    elapsed = time.monotonic() - t0
    print(json.dumps({"published": 2 * pairs, "publish_s": elapsed}), flush=True)
    time.sleep(1.0)  # reliable: let the writer history drain
    node.destroy_node()
    rclpy.shutdown()
    return 0


def bag_count(bag: Path) -> int:
    from mcap.reader import make_reader

    with open(bag / f"{bag.name}_0.mcap", "rb") as f:
        stats = make_reader(f).get_summary().statistics
    return stats.message_count


def run(rate: float, seconds: float, qos: str) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", "232")  # away from the tests' 1-100 and 215-219
    env["PYTHONUNBUFFERED"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench"
        rec = subprocess.Popen([str(RECORD), "-o", str(bag), "/joint_states", "/imu/data",
                                "--status-interval", "0"], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        pub = subprocess.run([sys.executable, __file__, "--publisher", "--rate", str(rate),
                              "--seconds", str(seconds), "--qos", qos],
                             env=env, capture_output=True, text=True, timeout=seconds + 60)
        time.sleep(0.5)
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=30)
        if pub.returncode != 0 or rec.returncode != 0:
            raise RuntimeError(f"publisher rc={pub.returncode} {pub.stdout}{pub.stderr}\n"
                               f"recorder rc={rec.returncode} {out}{err}")
        p = json.loads(pub.stdout.strip().splitlines()[-1])
        recorded = bag_count(bag)
        size = (bag / f"{bag.name}_0.mcap").stat().st_size
    dropped = p["published"] - recorded
    return {
        "benchmark": "bag_throughput",
        "qos": qos,
        "target_msg_per_s": rate,
        "published": p["published"],
        "recorded": recorded,
        "dropped": dropped,
        "publish_s": round(p["publish_s"], 3),
        "achieved_publish_msg_per_s": round(p["published"] / p["publish_s"]),
        "record_msg_per_s": round(recorded / p["publish_s"]),
        "zero_drops": dropped == 0,
        "bag_bytes": size,
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
        "recorder_summary": out.strip().splitlines()[0] if out.strip() else "",
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--rate", type=float, default=25000.0, help="target msg/s (both topics)")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--qos", choices=["sensor", "reliable"], default="sensor")
    ap.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.publisher:
        return publisher(a.rate, a.seconds, a.qos)
    if not RECORD.exists():
        print(f"{RECORD} missing: run scripts/setup.sh", file=sys.stderr)
        return 1
    result = run(a.rate, a.seconds, a.qos)
    if a.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:28s} {v}")
    return 0 if result["zero_drops"] else 1


if __name__ == "__main__":
    sys.exit(main())
