"""policy_node against hostile and failing inputs, through ROS (separate process): an IMU
sample beyond the IMU's full scale damps and never poisons odom/estimate; a sample stamped an
hour ahead is refused; a joint named twice is refused; a run-time max_tilt applies at once; a
stopped /clock under use_sim_time damps on the steady clock (a slow one, or a node held up
for a while, does not); no ramp
starts from a measured pose beyond the joint limits; every fault is in the log, also while
waiting to start. One node serves the tests that start in policy mode (re-enabled by each)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import installed_exe, ros_variables
from policy_util import CONTROL_DT, SIM_DT, Client, _is_damping, _sec, _t, make_bundle, stop
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient


class Running:
    """policy_node (use_sim_time, ramp 0.1 s, its log in a file) and the Client that plays its sim."""

    def __init__(self, tmp: Path, env: dict[str, str]) -> None:
        self.log = tmp / "policy_node.log"
        bundle = make_bundle(tmp / "b")
        self.proc = subprocess.Popen([installed_exe("wow_orin_policy", "policy_node"), "--ros-args", "-p",
                                      f"bundle:={bundle}", "-p", "use_sim_time:=true", "-p", "ramp_time:=0.1"],
                                     env=env, stdout=self.log.open("w"), stderr=subprocess.STDOUT, text=True)
        self.c = Client()
        self.c.wait_for_node()

    def text(self) -> str:
        return self.log.read_text()

    def to_policy(self) -> Client:
        """Sensors again, ~/enable until it is accepted, then the ramp into policy mode."""
        c = self.c
        c.imu_edit = c.js_edit = None
        deadline = time.monotonic() + 30
        while True:
            c.run(0.1, paced=True)
            r = c.call_enable(True)
            if r.success:
                break
            assert time.monotonic() < deadline and self.proc.poll() is None, r.message
        n = len(c.diag)
        while not any(d["mode"] == "policy" for d in c.diag[n:]):
            assert time.monotonic() < deadline and self.proc.poll() is None, c.diag[-1:]
            c.run(0.05, paced=True)
        return c

    def close(self) -> None:
        self.c.close()
        stop(self.proc)


@pytest.fixture(scope="module")
def node(tmp_path_factory) -> Iterator[Running]:
    with pytest.MonkeyPatch.context() as mp:
        for k, v in ros_variables(f"{__name__}::shared", first_domain=101).items():
            mp.setenv(k, v)
        r = Running(tmp_path_factory.mktemp("inputs"), dict(os.environ))
        try:
            yield r
        finally:
            r.close()
        assert "Traceback" not in r.text()


def _finite_odom(c: Client) -> bool:
    with c.lock:
        msgs = list(c.odom)
    return all(np.isfinite([m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z,
                            m.pose.pose.position.x, m.pose.pose.position.y, *m.twist.covariance]).all()
               for m in msgs)


def _play_until(c: Client, pred, what: str, timeout: float = 30.0) -> None:
    """Play 50 ms steps until `pred` (a loaded node drops best-effort samples: count none)."""
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        c.run(0.05, paced=True)


def _wait_mode(c: Client, mode: str, what: str) -> dict:
    c.wait(lambda: any(d["mode"] == mode for d in c.diag[-3:]), 20, what)
    return next(d for d in reversed(c.diag) if d["mode"] == mode)


def _tilt(angle: float):
    def edit(m) -> None:
        m.orientation.w, m.orientation.x = math.cos(angle / 2), math.sin(angle / 2)
    return edit


def test_imu_beyond_full_scale_damps_and_the_estimate_stays_finite(node) -> None:
    """angular_velocity.x = 1e200 made every later odom/estimate non-finite, even after ~/enable."""
    c = node.to_policy()
    c.imu_edit = lambda m: setattr(m.angular_velocity, "x", 1e200)
    c.run(SIM_DT)
    time.sleep(0.3)  # sensor QoS keeps the last 5: let the node take this one before more come
    c.imu_edit = None
    c.run(0.1, paced=True)
    d = _wait_mode(c, "damping", "damping on a 1e200 rate")
    assert "full scale" in d["reason"], d
    node.to_policy()
    n = len(c.odom)
    _play_until(c, lambda: len(c.odom) > n + 20, "estimates after the re-enable")
    assert _finite_odom(c)
    assert "full scale" in node.text()


def test_imu_stamped_an_hour_ahead_is_refused(node) -> None:
    """The sample is refused with a log line and no estimate carries its stamp; the next
    samples are used (the filter had frozen for good: every later one was "not newer")."""
    c = node.to_policy()
    ahead = c.t + SIM_DT + 3600.0
    c.imu_edit = lambda m: setattr(m.header, "stamp", _t(ahead))
    c.run(SIM_DT)
    time.sleep(0.3)
    c.imu_edit = None
    n = len(c.odom)
    _play_until(c, lambda: len(c.odom) > n + 20, "estimates after the sample")
    assert not any(abs(_sec(m.header.stamp) - ahead) < 1.0 for m in c.odom)
    assert abs(_sec(c.odom[-1].header.stamp) - c.t) < 0.1
    assert _finite_odom(c)
    c.wait(lambda: "ahead of the previous one: sample refused" in node.text(), 10, "the log line")


def test_a_joint_named_twice_is_refused(node) -> None:
    """left_knee at 0.50 and again at 1.40 was accepted (the second value used)."""
    def twice(m) -> None:
        m.name = [*m.name, "left_knee"]
        m.position, m.velocity, m.effort = [*m.position, 1.4], [*m.velocity, 0.0], [*m.effort, 0.0]

    c = node.to_policy()
    c.js_edit = twice
    c.run(0.1)
    d = _wait_mode(c, "damping", "damping on a joint named twice")
    assert "left_knee more than once" in d["reason"], d
    c.wait(lambda: "left_knee more than once" in node.text(), 10, "the log line")


def test_max_tilt_changed_at_run_time_applies_at_once(node) -> None:
    c = node.to_policy()
    c.imu_edit = _tilt(0.3)
    c.run(0.2)
    assert c.diag[-1]["mode"] == "policy", c.diag[-1]
    params = AsyncParameterClient(c.node, "/policy_node")
    assert params.wait_for_services(timeout_sec=20.0)

    def set_tilt(v: float) -> None:
        fut = params.set_parameters([Parameter("max_tilt", value=v)])
        c.wait(fut.done, 20, "set max_tilt")
        assert fut.result().results[0].successful

    set_tilt(0.2)
    try:
        c.run(0.2)
        d = _wait_mode(c, "damping", "damping at the new max_tilt")
        assert "beyond max_tilt 0.2 rad" in d["reason"], d
    finally:
        set_tilt(0.8)


def test_a_stopped_clock_damps_on_the_steady_clock_a_slow_one_does_not(node) -> None:
    """Under use_sim_time a dead sim stops /clock, and the node-clock timer never checks again.
    A slow clock (4x slower than real time, then a 0.3 s pause) keeps the policy; a stopped one
    damps after sensor_timeout_steady (1 s of wall time), with the reason in the log."""
    c = node.to_policy()
    n = len(c.diag)
    c.run(0.3, pause=0.02)
    time.sleep(0.3)
    c.run(0.2, pause=0.02)
    assert not any(d["mode"] == "damping" for d in c.diag[n:]), [d["reason"] for d in c.diag[n:] if d["reason"]]
    t_stop = time.monotonic()
    d = _wait_mode(c, "damping", "damping once the clock stopped")
    waited = time.monotonic() - t_stop
    assert "wall time" in d["reason"] and "has /clock stopped?" in d["reason"], d
    assert 0.8 <= waited < 10.0, waited  # sensor_timeout_steady 1 s after the last sample
    c.wait(lambda: _is_damping(c.cmds[-1]), 10, "a damping request")
    c.wait(lambda: "has /clock stopped?" in node.text(), 10, "the log line")


def test_a_held_up_node_reads_its_queue_before_it_judges_silence(node) -> None:
    """The node's process held up for 1.5 s (a loaded machine) while the sim plays on: its
    first callback after that is the overdue steady-clock timer, before the samples queued
    meanwhile are read. That check is skipped once, so it does not call 1.5 s of its own
    absence sensor silence; the policy goes on."""
    c = node.to_policy()
    n = len(c.diag)
    os.kill(node.proc.pid, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.5:
            c.run(CONTROL_DT, pause=0.01)
    finally:
        os.kill(node.proc.pid, signal.SIGCONT)
    c.run(0.5, paced=True)
    assert not any(d["mode"] == "damping" for d in c.diag[n:]), [d["reason"] for d in c.diag[n:] if d["reason"]]
    assert c.diag[-1]["mode"] == "policy", c.diag[-1]


def test_a_clock_that_jumps_back_is_logged(node) -> None:
    """Two /clock publishers in one domain jumped the clock back 401 times in 4 s with nothing
    logged: the node names it in its log (throttled) and counts it in /diagnostics."""
    c = node.c
    c.t += 10.0  # ahead first, so that the jumps below stay at positive times
    c.run(0.2, paced=True)
    for _ in range(3):  # 2 s back each time: a node lagging less than that sees each one go back
        c.t -= 2.0
        c.run(0.1, paced=True)
    c.wait(lambda: any(int(d.get("clock_jumps_back", "0")) >= 1 for d in c.diag[-3:]), 20, "the count")
    c.wait(lambda: "the node clock jumped back" in node.text(), 10, "the log line")
    assert "[WARN]" in next(ln for ln in node.text().splitlines() if "jumped back" in ln)


def test_waiting_logs_a_fallen_robot_and_no_ramp_starts_beyond_the_joint_limits(ros_env, tmp_path) -> None:
    """A restarted policy on a fallen robot was silent (the reason only in /diagnostics). With
    every joint measured at 1e6 rad ~/enable answered "ramping" and targets up to 9.6e5 rad went
    out; now it is refused (the hardware's joint_limit_margin_rad, from the joint table), no
    target is published, and the start waits, logged, until the pose is within the limits."""
    b = make_bundle(tmp_path / "b")
    log = tmp_path / "policy_node.log"
    proc = subprocess.Popen([installed_exe("wow_orin_policy", "policy_node"), "--ros-args", "-p", f"bundle:={b}",
                             "-p", "use_sim_time:=true", "-p", "ramp_time:=0.1"], env=ros_env,
                            stdout=log.open("w"), stderr=subprocess.STDOUT, text=True)
    c = Client()
    try:
        c.wait_for_node()
        c.imu_edit = _tilt(1.2)
        c.run(0.3)
        c.wait(lambda: "tilt 1.20 rad beyond max_tilt" in log.read_text(), 20, "the fallen robot in the log")
        c.imu_edit = None
        c.js_edit = lambda m: setattr(m, "position", [1e6] * len(m.position))
        c.run(0.3)
        r = c.call_enable(True)
        assert not r.success and "beyond the joint limits" in r.message and "margin 0.1" in r.message, r.message
        c.run(0.2)
        assert not any(len(m.position) and max(abs(x) for x in m.position) > 10.0 for m in c.cmds)
        c.js_edit = None
        c.run(0.5)
        _wait_mode(c, "policy", "the start once the pose is within the limits")
    finally:
        c.close()
        stop(proc)
    lines = log.read_text().splitlines()
    tilt = [ln for ln in lines if "tilt 1.20 rad beyond max_tilt" in ln]
    pose = [ln for ln in lines if "beyond the joint limits" in ln]
    assert tilt and "[WARN]" in tilt[0] and "waiting" in tilt[0], lines[-20:]
    assert pose and "[WARN]" in pose[0], lines[-20:]
