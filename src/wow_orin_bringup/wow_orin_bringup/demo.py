"""`wow-orin-demo`: sim2sim through ROS 2, the README's main job.

Starts the installed sim node and policy node as separate processes talking over DDS (own
ROS_DOMAIN_ID, discovery on localhost unless the user set it), drives a /cmd_vel profile
on sim time (stand, ramp up to `--speed`, hold, turn, ramp down, stand), records the sim's
ground-truth /odom and /joint_states, and reports: distance_m (pelvis path length),
tracking_error_mps (mean |commanded - achieved| body xy velocity, after the start-up
ramp), falls (pelvis below 60 % of its standing height or tilted beyond 53°, the training
env's termination rule), cot (mean sum |tau qd| / (m g v) while commanded to walk), plus
the estimator's velocity RMSE (the policy node's /odom, remapped here to
/policy_node/odom so it cannot mix with the ground truth). `--json` prints them as one
JSON object on the last line. A PNG of commanded vs achieved velocity is always written;
`--video` asks the sim node for an MP4.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

DEFAULT_BUNDLE = Path("bundles") / "wow_orin_serl"
REPO_ROOT = Path(__file__).resolve().parents[3]  # src/wow_orin_bringup/wow_orin_bringup/demo.py
FALL_HEIGHT_RATIO = 0.6
FALL_TILT_RAD = math.acos(0.6)
G = 9.81


class DemoError(RuntimeError):
    """A user-facing problem (no bundle, a node failed to start): one line, exit 2."""


def find_bundle(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    for base in (Path.cwd(), REPO_ROOT):
        if (base / DEFAULT_BUNDLE).is_dir():
            return base / DEFAULT_BUNDLE
    raise DemoError(f"no bundle given and {DEFAULT_BUNDLE} does not exist (looked in {Path.cwd()} and "
                    f"{REPO_ROOT}): train one and write it with `serl bundle --run RUN_DIR --out "
                    f"{DEFAULT_BUNDLE}`, or pass --bundle DIR")


def executable(pkg: str, exe: str) -> str:
    """What `ros2 run pkg exe` runs: <prefix>/lib/<pkg>/<exe>."""
    try:
        from ament_index_python.packages import get_package_prefix
        path = Path(get_package_prefix(pkg)) / "lib" / pkg / exe
    except Exception:  # noqa: BLE001 - fall back to this workspace's install space
        path = REPO_ROOT / "install" / pkg / "lib" / pkg / exe
    if not path.exists():
        raise DemoError(f"{path} missing: build the workspace (scripts/setup.sh)")
    return str(path)


def profile(t: float, duration: float, speed: float, yaw_rate: float) -> tuple[float, float]:
    """(vx, yaw rate) at sim time t: stand 10 %, ramp up 15 %, hold 30 %, turn 20 %,
    ramp down 15 %, stand 10 % of the duration."""
    f = t / duration
    if f < 0.10 or f >= 0.90:
        return 0.0, 0.0
    if f < 0.25:
        return speed * (f - 0.10) / 0.15, 0.0
    if f < 0.55:
        return speed, 0.0
    if f < 0.75:
        return speed, yaw_rate
    return speed * (0.90 - f) / 0.15, 0.0


def ros_env(domain: int | None) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # 220-231: valid Fast DDS domains outside the tests' ranges and the ephemeral ports.
    env["ROS_DOMAIN_ID"] = str(domain if domain is not None else 220 + os.getpid() % 12)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Recorder:
    """An rclpy node in this process: publishes /cmd_vel on sim time, records ground truth."""

    def __init__(self, duration: float, speed: float, yaw_rate: float) -> None:
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        self.rclpy, self.Twist = rclpy, Twist
        self.duration, self.speed, self.yaw_rate = duration, speed, yaw_rate
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = n = Node("wow_orin_demo", context=self.ctx)
        self.lock = threading.Lock()
        self.t0: float | None = None
        self.sim_t = 0.0
        self.odom: list[tuple] = []  # t, x, y, z, gz, vx, vy, wz
        self.power: list[tuple[float, float]] = []
        self.estimate: dict[int, tuple[float, float]] = {}
        self.truth: dict[int, tuple[float, float]] = {}
        self.cmd: list[tuple[float, float, float]] = []
        reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = n.create_publisher(Twist, "/cmd_vel", 10)
        n.create_subscription(Clock, "/clock", self._on_clock, 10)
        n.create_subscription(Odometry, "/odom", self._on_odom, reliable)
        n.create_subscription(Odometry, "/policy_node/odom", self._on_estimate, reliable)
        n.create_subscription(JointState, "/joint_states", self._on_js, qos_profile_sensor_data)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races end the thread quietly
            pass

    @staticmethod
    def _ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def _on_clock(self, m) -> None:
        t = m.clock.sec + m.clock.nanosec * 1e-9
        with self.lock:
            if self.t0 is None:
                self.t0 = t
            self.sim_t = t - self.t0
            vx, wz = profile(self.sim_t, self.duration, self.speed, self.yaw_rate)
            self.cmd.append((self.sim_t, vx, wz))
        tw = self.Twist()
        tw.linear.x, tw.angular.z = vx, wz
        self.pub.publish(tw)

    def _on_odom(self, m) -> None:
        p, q, v, w = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear, m.twist.twist.angular
        gz = -(1 - 2 * (q.x * q.x + q.y * q.y))  # projected gravity z (-1 upright)
        with self.lock:
            if self.t0 is None:
                return
            t = self._ns(m.header.stamp) * 1e-9 - self.t0
            self.odom.append((t, p.x, p.y, p.z, gz, v.x, v.y, w.z))
            self.truth[self._ns(m.header.stamp)] = (v.x, v.y)

    def _on_estimate(self, m) -> None:
        with self.lock:
            self.estimate[self._ns(m.header.stamp)] = (m.twist.twist.linear.x, m.twist.twist.linear.y)

    def _on_js(self, m) -> None:
        if len(m.effort) == len(m.velocity):
            p = float(np.abs(np.asarray(m.effort) * np.asarray(m.velocity)).sum())
            with self.lock:
                if self.t0 is not None:
                    self.power.append((self._ns(m.header.stamp) * 1e-9 - self.t0, p))

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            self.rclpy.shutdown(context=self.ctx)
        except Exception:  # noqa: BLE001 - closing must not mask the run's result
            pass


def metrics(rec: Recorder, mass: float, settle_s: float) -> dict:
    """The report from ground truth (see the module docstring for the definitions)."""
    with rec.lock:
        od = np.array(rec.odom)
        cmd = np.array(rec.cmd)
        pw = np.array(rec.power) if rec.power else np.zeros((0, 2))
        pairs = [(rec.truth[k], v) for k, v in rec.estimate.items() if k in rec.truth]
    if len(od) < 2 or len(cmd) < 2:
        raise DemoError("no ground truth recorded from the sim node's /odom")
    t = od[:, 0]
    cmd_vx = np.interp(t, cmd[:, 0], cmd[:, 1])
    step = np.linalg.norm(np.diff(od[:, 1:3], axis=0), axis=1)
    h0 = od[0, 3]
    fallen = (od[:, 3] < FALL_HEIGHT_RATIO * h0) | (od[:, 4] > -math.cos(FALL_TILT_RAD))
    falls = int(np.sum(fallen[1:] & ~fallen[:-1]) + fallen[0])
    up = ~np.maximum.accumulate(fallen)  # before the first fall
    m = (t >= settle_s) & up
    err = np.hypot(od[:, 5] - cmd_vx, od[:, 6])
    walking = m & (cmd_vx > 0.05)
    v = float(np.mean(np.hypot(od[walking, 5], od[walking, 6]))) if walking.any() else 0.0
    p_walk = pw[np.interp(pw[:, 0], t, walking.astype(float)) > 0.5, 1] if len(pw) else np.zeros(0)
    cot = float(np.mean(p_walk) / (mass * G * v)) if len(p_walk) and v > 1e-3 else None
    est = (float(np.sqrt(np.mean([(a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 for a, b in pairs])))
           if pairs else None)
    return {"distance_m": float(step.sum()), "tracking_error_mps": float(np.mean(err[m])) if m.any() else None,
            "falls": falls, "cot": cot, "mean_walking_speed_mps": v, "estimator_rmse_mps": est,
            "sim_time_s": float(t[-1]), "mass_kg": mass}


def plot(rec: Recorder, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with rec.lock:
        od, cmd = np.array(rec.odom), np.array(rec.cmd)
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(cmd[:, 0], cmd[:, 1], label="commanded vx")
    ax[0].plot(od[:, 0], od[:, 5], label="achieved vx (ground truth, body)", alpha=0.8)
    ax[0].plot(od[:, 0], od[:, 6], label="achieved vy", alpha=0.5)
    ax[0].set_ylabel("m/s")
    ax[0].legend(loc="upper right")
    ax[1].plot(cmd[:, 0], cmd[:, 2], label="commanded yaw rate")
    ax[1].plot(od[:, 0], od[:, 7], label="achieved yaw rate", alpha=0.8)
    ax[1].set_ylabel("rad/s")
    ax[1].set_xlabel("sim time, s")
    ax[1].legend(loc="upper right")
    fig.suptitle("wow-orin-demo: commanded vs achieved velocity")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def stop(proc: subprocess.Popen | None, timeout: float = 10.0) -> str:
    """SIGINT, then SIGKILL after `timeout`; the process's output."""
    if proc is None:
        return ""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


def _tail(out: str, n: int = 5) -> str:
    return " | ".join(out.strip().splitlines()[-n:])


def run(a: argparse.Namespace) -> dict:
    from wow_orin_policy.bundle import load_bundle

    from wow_orin_description import load_robot

    bundle = load_bundle(find_bundle(a.bundle))  # one clear BundleError before anything starts
    mass = load_robot().masses.total(bundle.thigh, bundle.shin)
    env = ros_env(a.domain_id)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    lock = f"lockstep:={'true' if a.lockstep else 'false'}"
    pol_args = [executable("wow_orin_policy", "policy_node"), "--ros-args", "-p", f"bundle:={bundle.path}",
                "-p", "use_sim_time:=true", "-p", lock, "-r", "/odom:=/policy_node/odom"]
    sim_args = [executable("wow_orin_sim", "sim_node"), "--ros-args", "-p", f"bundle:={bundle.path}",
                "-p", "use_sim_time:=true", "-p", lock, "-p", f"control_dt:={bundle.control_dt}"]
    if a.video:
        sim_args += ["-p", f"record_video:={Path(a.video).resolve()}"]
    popen = {"env": env, "stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True}
    rec = Recorder(a.duration, a.speed, a.yaw_rate)
    pol = sim = None
    wall0 = time.monotonic()
    try:
        pol = subprocess.Popen(pol_args, **popen)
        deadline = time.monotonic() + 60
        while rec.node.count_publishers("/joint_commands") < 1:  # policy first: it misses no state
            if pol.poll() is not None:
                raise DemoError(f"policy_node exited ({pol.returncode}): {_tail(stop(pol))}")
            if time.monotonic() > deadline:
                raise DemoError("policy_node did not come up within 60 s")
            time.sleep(0.05)
        sim = subprocess.Popen(sim_args, **popen)
        deadline = time.monotonic() + max(120.0, 20.0 * a.duration)
        while True:
            with rec.lock:
                done = rec.t0 is not None and rec.sim_t >= a.duration
            if done:
                break
            for name, p in (("policy_node", pol), ("sim_node", sim)):
                if p.poll() is not None:
                    raise DemoError(f"{name} exited ({p.returncode}): {_tail(stop(p))}")
            if time.monotonic() > deadline:
                raise DemoError(f"sim time did not reach {a.duration} s within {deadline - wall0:.0f} s wall")
            time.sleep(0.05)
    finally:
        out_sim, out_pol = stop(sim), stop(pol)  # always: SIGINT, then SIGKILL
        rec.close()
    if "Traceback" in out_pol + out_sim:
        raise DemoError(f"a node crashed: {_tail(out_pol + out_sim, 8)}")
    report = metrics(rec, mass, settle_s=min(1.5, 0.1 * a.duration))
    plot(rec, Path(a.plot))
    report.update({"duration_s": a.duration, "lockstep": a.lockstep, "bundle": str(bundle.path),
                   "design": [bundle.thigh, bundle.shin], "plot": str(a.plot),
                   "video": str(a.video) if a.video else None, "wall_s": time.monotonic() - wall0})
    return report


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="wow-orin-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", help=f"design bundle (default {DEFAULT_BUNDLE})")
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds (default 20)")
    ap.add_argument("--speed", type=float, default=0.4, help="forward command, m/s (default 0.4)")
    ap.add_argument("--yaw-rate", type=float, default=0.3, help="turn command, rad/s (default 0.3)")
    # Lockstep by default: deterministic sim2sim whatever the machine's load; --realtime
    # paces the sim at 1x wall time (on a loaded 2-core machine DDS hiccups can trip the
    # policy's stale-sensor guard).
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_true", default=True,
                      help="sim advances one control period per command (default)")
    mode.add_argument("--realtime", dest="lockstep", action="store_false", help="sim paced at real time")
    ap.add_argument("--json", action="store_true", help="print the report as JSON on the last line")
    ap.add_argument("--plot", default="wow_orin_demo_velocity.png", help="PNG of commanded vs achieved velocity")
    ap.add_argument("--video", help="MP4 path (sim_node record_video)")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: one of this process's own)")
    a = ap.parse_args(argv)
    if not (a.duration > 0 and math.isfinite(a.duration)):
        ap.error("--duration must be > 0")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse(argv)
    from wow_orin_policy.bundle import BundleError

    try:
        report = run(a)
    except (DemoError, BundleError) as e:
        print(f"wow-orin-demo: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if a.json:
        print(json.dumps(report))
    else:
        for k, v in report.items():
            print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
