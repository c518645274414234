"""`wow-orin-demo`: sim2sim through ROS 2, the README's main job.

Starts the installed sim node and policy node as separate processes talking over DDS (own
ROS_DOMAIN_ID: the exported one, else its own; discovery on localhost unless the user set it), drives a /cmd_vel profile
on sim time (stand, ramp up to `--speed`, hold, turn, ramp down, stand), records the sim's
ground-truth /odom and /joint_states, and reports: distance_m (pelvis path length),
tracking_error_mps (mean |commanded - achieved| body xy velocity, after the start-up
ramp), falls (pelvis below 60 % of its standing height or tilted beyond 53°, the training
env's termination rule), cot (mean sum |tau qd| / (m g v) while commanded to walk), plus
the estimator's velocity RMSE (the policy node's estimate on /odom/estimate against the
sim's ground truth on /odom). `--json` prints them as one
JSON object on the last line. A PNG of commanded vs achieved velocity is always written;
`--video` asks the sim node for an MP4.

The demo's own node runs on wow_orin_runtime.lifecycle, and the two nodes run in their own
process group: SIGINT (Ctrl-C), SIGTERM or SIGHUP reaches the demo only, which then stops
sim_node and then policy_node (SIGINT, SIGKILL after 10 s) and exits 0 without a report.
Numeric options must be finite and in range, the commands inside the bundle's trained
ranges (one line, exit 2).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from wow_orin_bringup import profiles
from wow_orin_description.falls import FALL
from wow_orin_runtime.argtypes import ArgumentParser, number
from wow_orin_runtime.lifecycle import run_node, stop_event

DEFAULT_BUNDLE = Path("bundles") / "wow_orin_serl"
REPO_ROOT = Path(__file__).resolve().parents[3]  # src/wow_orin_bringup/wow_orin_bringup/demo.py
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
    """(vx, yaw rate) at sim time t of the short profile (profiles.short): stand 10 %, ramp up
    15 %, hold 30 %, turn 20 %, ramp down 15 %, stand 10 % of the duration."""
    vx, _vy, wz = profiles.short(duration, speed, yaw_rate).command(t)
    return vx, wz


def ros_env(domain: int | None) -> dict[str, str]:
    """The nodes' environment: `--domain-id`, else the user's exported ROS_DOMAIN_ID (so rqt or
    Foxglove on that domain sees the demo), else one of the demo's own."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    exported = env.get("ROS_DOMAIN_ID", "").strip()
    if domain is None and exported.isdigit() and int(exported) <= 232:
        domain = int(exported)
    # 220-231: valid Fast DDS domains outside the tests' ranges and the ephemeral ports.
    env["ROS_DOMAIN_ID"] = str(domain if domain is not None else 220 + os.getpid() % 12)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def make_recorder(duration: float, speed: float, yaw_rate: float, profile: profiles.Profile | None = None):
    """The demo's node (built by run_node after rclpy.init): publishes /cmd_vel on sim time
    (the profile's commands; the short profile's by default), pushes the robot at the
    profile's push times (sim_node ~/push), records ground truth."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    class Recorder(Node):
        def __init__(self) -> None:
            super().__init__("wow_orin_demo")
            self.duration, self.speed, self.yaw_rate = duration, speed, yaw_rate
            self.profile = profile or profiles.short(duration, speed, yaw_rate)
            self.pushes_due = list(self.profile.push_times())
            self.pushes_done: list[float] = []
            self.push_client = self.create_client(Trigger, "/sim_node/push")
            self.lock = threading.Lock()
            self.t0: float | None = None
            self.sim_t = 0.0
            self.odom: list[tuple] = []  # t, x, y, z, gz, vx, vy, wz
            self.power: list[tuple[float, float]] = []
            self.estimate: dict[int, tuple[float, float]] = {}
            self.truth: dict[int, tuple[float, float]] = {}
            self.cmd: list[tuple[float, float, float, float]] = []  # t, vx, wz, vy
            reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
            self.pub = self.create_publisher(Twist, "/cmd_vel", 10)
            self.create_subscription(Clock, "/clock", self._on_clock, 10)
            self.create_subscription(Odometry, "/odom", self._on_odom, reliable)
            self.create_subscription(Odometry, "/odom/estimate", self._on_estimate, reliable)
            self.create_subscription(JointState, "/joint_states", self._on_js, qos_profile_sensor_data)

        @staticmethod
        def _ns(stamp) -> int:
            return stamp.sec * 1_000_000_000 + stamp.nanosec

        def _on_clock(self, m) -> None:
            t = m.clock.sec + m.clock.nanosec * 1e-9
            with self.lock:
                if self.t0 is None:
                    self.t0 = t
                self.sim_t = t - self.t0
                vx, vy, wz = self.profile.command(self.sim_t)
                self.cmd.append((self.sim_t, vx, wz, vy))
                push = bool(self.pushes_due) and self.sim_t >= self.pushes_due[0]
                if push:
                    self.pushes_done.append(self.pushes_due.pop(0))
            if push:
                self.push_client.call_async(Trigger.Request())
            tw = Twist()
            tw.linear.x, tw.linear.y, tw.angular.z = vx, vy, wz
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

    return Recorder()


def metrics(rec, mass: float, settle_s: float) -> dict:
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
    fallen = FALL.fallen(od[:, 3], h0, od[:, 4])  # od[:, 4]: projected gravity z
    falls = int(np.sum(fallen[1:] & ~fallen[:-1]) + fallen[0])
    up = ~np.maximum.accumulate(fallen)  # before the first fall
    m = (t >= settle_s) & up
    cmd_vy = np.interp(t, cmd[:, 0], cmd[:, 3]) if cmd.shape[1] > 3 else np.zeros_like(t)
    err = np.hypot(od[:, 5] - cmd_vx, od[:, 6] - cmd_vy)
    walking = m & (cmd_vx > 0.05)
    v = float(np.mean(np.hypot(od[walking, 5], od[walking, 6]))) if walking.any() else 0.0
    p_walk = pw[np.interp(pw[:, 0], t, walking.astype(float)) > 0.5, 1] if len(pw) else np.zeros(0)
    cot = float(np.mean(p_walk) / (mass * G * v)) if len(p_walk) and v > 1e-3 else None
    est = (float(np.sqrt(np.mean([(a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 for a, b in pairs])))
           if pairs else None)
    profile = getattr(rec, "profile", None)  # a recorder without one (the HIL's): no phases
    report_phases = profiles.phase_report(profile, od, fallen) if profile is not None else None
    return {"phases": report_phases, "profile": None if profile is None else profile.name,
            "pushes_s": list(getattr(rec, "pushes_done", [])),
            "distance_m": float(step.sum()), "tracking_error_mps": float(np.mean(err[m])) if m.any() else None,
            "falls": falls, "cot": cot, "mean_walking_speed_mps": v, "estimator_rmse_mps": est,
            "sim_time_s": float(t[-1]), "mass_kg": mass, "ros_domain_id": int(os.environ["ROS_DOMAIN_ID"])}


def figure(rec):
    """Commanded, achieved (ground truth) and estimated (the policy's odom/estimate) velocity:
    vx, vy and yaw rate one above the other, each legend beside its axes, off the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with rec.lock:
        od, cmd = np.array(rec.odom), np.array(rec.cmd)
        t0 = rec.t0 or 0.0
        est = np.array(sorted((ns * 1e-9 - t0, vx, vy) for ns, (vx, vy) in rec.estimate.items()))
    est = est.reshape(-1, 3)
    fig, ax = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True)
    cmd_vy = cmd[:, 3] if cmd.shape[1] > 3 else None
    rows = [("vx, m/s", cmd[:, 1], od[:, 5], est[:, 1]), ("vy, m/s", cmd_vy, od[:, 6], est[:, 2]),
            ("yaw rate, rad/s", cmd[:, 2], od[:, 7], None)]
    for a, (label, commanded, truth, estimate) in zip(ax, rows, strict=True):
        if commanded is not None:
            a.plot(cmd[:, 0], commanded, label="commanded", color="C0")
        a.plot(od[:, 0], truth, label="achieved (sim ground truth)", color="C1", alpha=0.8)
        if estimate is not None and len(est):
            a.plot(est[:, 0], estimate, label="estimated (policy odom/estimate)", color="C2", alpha=0.8)
        a.set_ylabel(label)
        a.grid(alpha=0.3)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    ax[-1].set_xlabel("sim time, s")
    fig.suptitle("wow-orin-demo: commanded, achieved and estimated body velocity")
    fig.tight_layout()
    return fig


def plot(rec, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = figure(rec)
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


class Interrupted(Exception):
    """A signal arrived while the demo ran: the nodes were stopped, there is no report."""


def drive(rec, a: argparse.Namespace, bundle, env: dict[str, str], stop_ev: threading.Event) -> None:
    """Start policy_node, then sim_node, until sim time reaches the duration or a signal;
    on every exit path stop sim_node first (the physics), then policy_node."""
    lock = f"lockstep:={'true' if a.lockstep else 'false'}"
    pol_args = [executable("wow_orin_policy", "policy_node"), "--ros-args", "-p", f"bundle:={bundle.path}",
                "-p", "use_sim_time:=true", "-p", lock]
    sim_args = [executable("wow_orin_sim", "sim_node"), "--ros-args", "-p", f"bundle:={bundle.path}",
                "-p", "use_sim_time:=true", "-p", lock, "-p", f"control_dt:={bundle.control_dt}"]
    if a.video:
        sim_args += ["-p", f"record_video:={Path(a.video).resolve()}"]
    # Own process group: a terminal's Ctrl-C reaches the demo only, which stops them in order.
    popen: dict[str, Any] = {"env": env, "stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True,
             "process_group": 0}
    pol = sim = None
    wall0 = time.monotonic()
    try:
        pol = subprocess.Popen(pol_args, **popen)
        deadline = time.monotonic() + 60
        while rec.count_publishers("/joint_commands") < 1:  # policy first: it misses no state
            if pol.poll() is not None:
                raise DemoError(f"policy_node exited ({pol.returncode}): {_tail(stop(pol))}")
            if time.monotonic() > deadline:
                raise DemoError("policy_node did not come up within 60 s")
            if stop_ev.wait(0.05):
                raise Interrupted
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
            if stop_ev.wait(0.05):
                raise Interrupted
    finally:
        out_sim, out_pol = stop(sim), stop(pol)  # always, in this order: SIGINT, then SIGKILL
    if "Traceback" in out_pol + out_sim:
        raise DemoError(f"a node crashed: {_tail(out_pol + out_sim, 8)}")


def check_commands(a: argparse.Namespace, bundle) -> None:
    """The commanded speed and turn rate must lie in the bundle's trained ranges (the policy
    node would clip them, and the report would measure a command that was never given)."""
    checks = [("--speed", "vx", a.speed), ("--yaw-rate", "yaw_rate", a.yaw_rate)]
    if a.profile == "full":
        checks = [(f"the full profile's {p.name}", key, value) for p in profiles.full().phases
                  for key, value in (("vx", p.vx), ("vy", p.vy), ("yaw_rate", p.yaw_rate))]
    for name, key, value in checks:
        if key in bundle.commands:
            lo, hi = bundle.commands[key]
            if not lo <= value <= hi:
                raise DemoError(f"{name} {value:g} is outside the bundle's trained {key} range "
                                f"[{lo:g}, {hi:g}]")


def run(a: argparse.Namespace) -> tuple[int, dict | None]:
    """(exit code, report); no report when a signal stopped the demo or a node failed (the
    one-line error is printed by run_node)."""
    from wow_orin_description import load_robot
    from wow_orin_policy.bundle import BundleError, load_bundle

    bundle = load_bundle(find_bundle(a.bundle))  # one clear BundleError before anything starts
    check_commands(a, bundle)
    mass = load_robot().masses.total(bundle.thigh, bundle.shin)
    env = ros_env(a.domain_id)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    holder: dict = {}
    wall0 = time.monotonic()
    chosen = profiles.full() if a.profile == "full" else None
    if chosen is not None:
        a.duration = chosen.total_s

    def make_node():
        holder["rec"] = make_recorder(a.duration, a.speed, a.yaw_rate, chosen)
        return holder["rec"]

    def work(rec, stop_ev: threading.Event) -> None:
        try:
            drive(rec, a, bundle, env, stop_ev)
            holder["done"] = True
        except Interrupted:
            pass

    code = run_node("wow-orin-demo", make_node, [], work=work, errors=(DemoError, BundleError))
    if code or not holder.get("done"):
        return code, None
    rec = holder["rec"]
    report = metrics(rec, mass, settle_s=min(1.5, 0.1 * a.duration))
    plot(rec, Path(a.plot))
    report.update({"duration_s": a.duration, "lockstep": a.lockstep, "bundle": str(bundle.path),
                   "design": [bundle.thigh, bundle.shin], "plot": str(a.plot),
                   "video": str(a.video) if a.video else None, "wall_s": time.monotonic() - wall0})
    return 0, report


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = ArgumentParser(prog="wow-orin-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", help=f"design bundle (default {DEFAULT_BUNDLE})")
    ap.add_argument("--duration", type=number(float, 0, 3600, lo_open=True), default=20.0,
                    help="sim seconds (default 20)")
    ap.add_argument("--speed", type=number(float, -3.0, 3.0), default=0.4,
                    help="forward command, m/s (default 0.4; inside the bundle's trained range)")
    ap.add_argument("--yaw-rate", type=number(float, -5.0, 5.0), default=0.3,
                    help="turn command, rad/s (default 0.3; inside the bundle's trained range)")
    # Lockstep by default: deterministic sim2sim whatever the machine's load; --realtime
    # paces the sim at 1x wall time (on a loaded 2-core machine DDS hiccups can trip the
    # policy's stale-sensor guard).
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_true", default=True,
                      help="sim advances one control period per command (default)")
    mode.add_argument("--realtime", dest="lockstep", action="store_false", help="sim paced at real time")
    ap.add_argument("--profile", choices=profiles.PROFILES, default="short",
                    help="short: stand, walk --speed, turn --yaw-rate, stand over --duration; full: stand, a push "
                         "standing, forward, turn in place, sideways, backward, stand 60 s (91 s; --duration, "
                         "--speed and --yaw-rate are not used); the report's `phases` has each phase's figures")
    ap.add_argument("--json", action="store_true", help="print the report as JSON on the last line")
    ap.add_argument("--plot", default="wow_orin_demo_velocity.png", help="PNG of commanded vs achieved velocity")
    ap.add_argument("--video", help="MP4 path (sim_node record_video)")
    ap.add_argument("--domain-id", type=number(int, 0, 232),
                    help="ROS_DOMAIN_ID (default: one of this process's own)")
    a = ap.parse_args(argv)
    # Output paths are checked now, not after a run of many seconds.
    if Path(a.plot).is_dir() or Path(a.plot).suffix.lower() not in (".png", ".pdf", ".svg"):
        ap.error(f"--plot must be a .png, .pdf or .svg file name, got {a.plot[:100]!r}")
    if a.video and (Path(a.video).is_dir() or Path(a.video).suffix.lower() != ".mp4"):
        ap.error(f"--video must be an .mp4 file name, got {a.video[:100]!r}")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse(argv)  # --help and bad values end here, before anything starts
    stop_ev = stop_event()
    signal.signal(signal.SIGHUP, lambda _s, _f: stop_ev.set())  # a closed terminal, too
    from wow_orin_policy.bundle import BundleError

    try:
        code, report = run(a)
    except (DemoError, BundleError) as e:
        print(f"wow-orin-demo: error: {e}", file=sys.stderr)
        return 2
    if code:
        return code
    if report is None:
        print("wow-orin-demo: interrupted: sim_node and policy_node stopped, no report", file=sys.stderr)
        return 0
    if a.json:
        print(json.dumps(report))
    else:
        for k, v in report.items():
            print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
