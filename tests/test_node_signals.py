"""Issue 21: a signal at any moment of a node's life ends it cleanly.

SIGINT and SIGTERM reach sim_node and policy_node during start-up (from the moment the entry
point holds the signals: the heavy imports, the bundle load), shortly after, and while busy
(the policy walking the sim robot, commands flowing). Each time the process exits 0 and
prints no traceback. The hardware node and the bag tools have their own signal tests beside
their other tests (they need an emulated bus or a bag). Before the entry point runs, only
the interpreter's own start-up (about 0.1-0.2 s) is outside any handler of ours."""

from __future__ import annotations

import signal
import subprocess
import threading
import time

import pytest
import rclpy
from conftest import ROOT, installed_exe, wait_signals_held
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

BUNDLE = ROOT / "bundles" / "wow_orin_serl"
# Seconds after the entry point held the signals (SIGTERM caught): 0 lands in the heavy
# imports and the node's construction, 1.5 once it runs.
MOMENTS = {"start-up": 0.0, "shortly after": 1.5}
SIGNALS = [signal.SIGINT, signal.SIGTERM]
# A signal held during the heavy imports acts when they finish: seconds here, a minute on a
# machine loaded by a training run and other tests.
EXIT_WAIT_S = 120


def _start(exe: str, env: dict[str, str], *params: str) -> subprocess.Popen:
    args = [exe, "--ros-args"] + [a for p in params for a in ("-p", p)]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _end(proc: subprocess.Popen, sig: int) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=EXIT_WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"no exit within {EXIT_WAIT_S} s of signal {sig}:\n{out}")
    return proc.returncode, out


def _assert_clean(name: str, rc: int, out: str) -> None:
    assert "Traceback" not in out and "RCLError" not in out, f"{name} printed a traceback:\n{out}"
    assert rc == 0, f"{name} exited {rc}:\n{out}"


NODES = {
    "sim_node": lambda: (installed_exe("wow_orin_sim", "sim_node"), ()),
    "policy_node": lambda: (installed_exe("wow_orin_policy", "policy_node"), (f"bundle:={BUNDLE}",)),
}


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("moment", list(MOMENTS))
@pytest.mark.parametrize("name", list(NODES))
def test_signal_early_in_life_exits_cleanly(ros_env, name, moment, sig):
    exe, params = NODES[name]()
    proc = _start(exe, ros_env, *params)
    wait_signals_held(proc.pid)
    time.sleep(MOMENTS[moment])
    assert proc.poll() is None, f"{name} ended before the signal:\n{proc.communicate()[0]}"
    _assert_clean(name, *_end(proc, sig))


class CommandCounter:
    """Counts /joint_commands, so the signal lands while the policy is busy."""

    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = Node("signal_test_listener", context=self.ctx)
        self.count = 0
        self.node.create_subscription(JointState, "/joint_commands", self._on_cmd,
                                      QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_cmd(self, _msg: JointState) -> None:
        self.count += 1

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.shutdown()


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_signal_while_walking_exits_both_cleanly(ros_env, sig):
    listener = CommandCounter()
    sim = _start(installed_exe("wow_orin_sim", "sim_node"), ros_env, f"bundle:={BUNDLE}")
    policy = _start(installed_exe("wow_orin_policy", "policy_node"), ros_env, f"bundle:={BUNDLE}")
    try:
        deadline = time.monotonic() + 60
        while listener.count < 100 and time.monotonic() < deadline:
            assert sim.poll() is None and policy.poll() is None, "a node ended before the signal"
            time.sleep(0.1)
        assert listener.count >= 100, f"the policy published {listener.count} commands in 60 s"
        _assert_clean("policy_node", *_end(policy, sig))
        _assert_clean("sim_node", *_end(sim, sig))
    finally:
        for p in (sim, policy):
            if p.poll() is None:
                p.kill()
                p.communicate()
        listener.close()
