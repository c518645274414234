"""Policy-node must-shows through ROS (separate processes): a bad, hostile or absurd bundle
exits 2 with one line and runs nothing; a NaN sensor message gives damping and the node
stays up (and re-enables); sensors a few control periods late keep the policy running,
silence beyond `sensor_timeout` damps within two control periods (sim time from this test's
/clock); observation parity with the training env over 50 lockstep steps."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch
from conftest import installed_exe
from policy_util import (
    ALIAS_BOMB,
    CONTROL_DT,
    DESIGN,
    SIM_DT,
    Client,
    WritesAFile,
    _is_damping,
    _sec,
    in_policy_mode,
    make_bundle,
    start,
    stop,
)
from std_msgs.msg import String

from wow_orin_description import load_robot
from wow_orin_policy.bundle import load_bundle
from wow_orin_policy.observation import TERMS

ROBOT = load_robot()

SENSOR_TIMEOUT = 0.1  # the node's documented default
DT = CONTROL_DT
# These tests judge the sim-clock checks (bounds in sim time). The steady-clock check, whose
# own test is in test_policy_inputs.py (a stopped clock), stays out of their way: a loaded machine can starve this
# test's player for a second of wall time, which that check rightly calls silence.
STEADY_OFF = "sensor_timeout_steady:=10.0"
# A refusing node exits after importing torch and reading the bundle: seconds, a minute on a loaded machine.
EXIT_WAIT_S = 180


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    return make_bundle(tmp_path_factory.mktemp("policy") / "b")


def test_bad_bundle_exits_2_with_one_line(ros_env, tmp_path) -> None:
    exe = installed_exe("wow_orin_policy", "policy_node")
    b = make_bundle(tmp_path / "b")
    (b / "policy.yaml").write_text((b / "policy.yaml").read_text().replace("  dim: 38", "  dim: 41"))
    proc = start(exe, ros_env, f"bundle:={b}")
    out = stop(proc) if proc.wait(timeout=EXIT_WAIT_S) is None else proc.stdout.read()
    assert proc.returncode == 2, out
    assert "Traceback" not in out and "policy.yaml" in out and "observation.dim" in out, out
    errors = [ln for ln in out.splitlines() if "error" in ln.lower()]
    assert len(errors) == 1, out


def _refused(ros_env, bundle, *params: str) -> str:
    proc = start(installed_exe("wow_orin_policy", "policy_node"), ros_env, f"bundle:={bundle}", *params)
    try:
        proc.wait(timeout=EXIT_WAIT_S)
    finally:
        out = stop(proc)
    assert proc.returncode == 2, out
    assert "Traceback" not in out, out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1 and len(lines[0]) < 800, out[:2000]
    return lines[0]


def test_hostile_bundles_exit_2_with_one_line_and_run_nothing(ros_env, tmp_path) -> None:
    """A TorchScript student that writes a file, a YAML alias bomb, kp 1e12, and an unbounded
    sensor_timeout: each one line, exit 2; the file never appears."""
    marker = tmp_path / "written_by_torchscript"
    ts = make_bundle(tmp_path / "ts")
    torch.jit.script(WritesAFile(str(marker))).save(str(ts / "student.pt"))
    (ts / "student.safetensors").unlink()
    assert "student.safetensors" in _refused(ros_env, ts)
    assert not marker.exists()
    bomb = make_bundle(tmp_path / "bomb")
    (bomb / "policy.yaml").write_text(ALIAS_BOMB)
    assert "aliases" in _refused(ros_env, bomb)
    kp = make_bundle(tmp_path / "kp")
    text = (kp / "policy.yaml").read_text()
    (kp / "policy.yaml").write_text(text.replace("- 150.0", "- 1.0e+12", 1))
    assert "kp[3]" in _refused(ros_env, kp)
    assert "sensor_timeout" in _refused(ros_env, make_bundle(tmp_path / "ok"), "sensor_timeout:=1e9")


def test_late_sensors_keep_the_policy_silence_damps(ros_env, tmp_path) -> None:
    """Sensors arriving 3 control periods apart (60 ms; a loaded machine delivered 26 ms late
    and the old 20 ms timeout damped a walking robot) keep the policy running; silence longer
    than sensor_timeout damps within two control periods of the timeout. The bundle also holds
    a TorchScript student.pt that writes a file: ignored with one warning, never run."""
    b = make_bundle(tmp_path / "b")
    marker = tmp_path / "written_by_torchscript"
    torch.jit.script(WritesAFile(str(marker))).save(str(b / "student.pt"))
    log: list[str] = []
    with in_policy_mode(ros_env, b, log, STEADY_OFF) as (proc, c):
        n0 = len(c.cmds)
        c.run(1.0, sensor_every=12, paced=True)  # sensors every 60 ms
        t_last = c.t - SIM_DT * ((round(1.0 / SIM_DT) - 1) % 12)  # stamp of the last sensor sample
        time.sleep(0.3)
        late = c.cmds[n0:]
        assert len(late) >= 40 and not any(_is_damping(m) for m in late), len(late)
        assert all(d["mode"] == "policy" for d in c.diag[-2:]), c.diag[-2:]
        n1 = len(c.cmds)
        c.run(0.4, None, pause=0.01, paced=True)  # silence: the clock runs on, paced by the node
        c.wait(lambda: any(_is_damping(m) for m in c.cmds[n1:]), 10, "damping on silence")
        first = next(m for m in c.cmds[n1:] if _is_damping(m))
        waited = _sec(first.header.stamp) - t_last
        assert SENSOR_TIMEOUT < waited <= SENSOR_TIMEOUT + 2 * DT + 1e-6, waited
        assert proc.poll() is None
    out = log[0]
    assert "Traceback" not in out, out
    notes = [ln for ln in out.splitlines() if "ignored student.pt" in ln]
    assert len(notes) == 1 and "never loaded" in notes[0], out
    assert not marker.exists()


def test_nan_then_silence_gives_damping(ros_env, bundle) -> None:
    log: list[str] = []
    with in_policy_mode(ros_env, bundle, log, STEADY_OFF) as (proc, c):
        assert c.cmds and len(c.cmds[-1].position) == 9
        # A NaN IMU sample -> damping, the node stays up.
        c.run(SIM_DT, nan=True)
        time.sleep(0.3)  # read before newer samples arrive: a lagging node's queue drops old ones
        c.run(0.1)
        c.wait(lambda: any(d["mode"] == "damping" for d in c.diag), 10, "damping")
        reasons = sorted({(d["mode"], d["reason"]) for d in c.diag})
        assert any("NaN/inf in /imu/data" in d["reason"] for d in c.diag), reasons
        c.wait(lambda: _is_damping(c.cmds[-1]), 5, "damping request")
        assert proc.poll() is None
        # ~/enable brings it back (ramp, then policy).
        assert c.call_enable(True).success
        c.run(0.4)
        c.wait(lambda: c.diag[-1]["mode"] == "policy" and len(c.cmds[-1].position) == 9, 10, "re-enable")
        # Silence: the clock runs on, the sensors stop. First the clock waits a moment: a
        # loaded node may still hold queued clock ticks, and the node counts silence from when
        # it heard the last sample.
        t_last = c.t
        time.sleep(0.3)
        n0 = len(c.cmds)
        c.run(0.4, None, pause=0.01, paced=True)  # the bound below is in sim time
        c.wait(lambda: any(_is_damping(m) for m in c.cmds[n0:]), 10, "damping on silence")
        first = next(m for m in c.cmds[n0:] if _is_damping(m))
        assert _sec(first.header.stamp) - t_last <= SENSOR_TIMEOUT + 2 * DT + 1e-6, _sec(first.header.stamp) - t_last
        assert any("stale" in d["reason"] for d in c.diag)
        assert proc.poll() is None
    assert "Traceback" not in log[0], log[0]


def test_observation_parity_with_training_env(ros_env, bundle) -> None:
    from serl_codesign.env import EnvConfig, SerlEnv
    from serl_codesign.tasks.base import TaskConfig
    from wow_orin_sim.config import RandomizationConfig

    steps = 50
    c = Client(clock=False)  # the real sim_node below is the clock
    pol = start(installed_exe("wow_orin_policy", "policy_node"), ros_env, f"bundle:={bundle}",
                "use_sim_time:=true", "lockstep:=true", "ramp_time:=0.0", "publish_observation:=true")
    sim = None
    try:
        # The sim starts only once we hear the node's ~/observation, so no step is missed.
        c.wait(lambda: c.node.count_publishers("/policy_node/observation") > 0, 60, "policy node")
        time.sleep(0.5)
        sim = start(installed_exe("wow_orin_sim", "sim_node"), ros_env, "use_sim_time:=true", "lockstep:=true")
        c.wait(lambda: len(c.obs) >= steps + 1, 120, "observations")
    finally:
        c.close()
        out_pol, out_sim = stop(pol), stop(sim) if sim is not None else ""
    assert "Traceback" not in out_pol + out_sim, out_pol + out_sim
    node_obs = np.stack(c.obs[:steps + 1])

    b = load_bundle(bundle)
    task = TaskConfig(name="parity", push_interval_s=0.0, action_scale=b.action_scale, action_clip=b.action_clip,
                      weights={"alive": 1.0})
    env = SerlEnv(EnvConfig(num_envs=1, randomization=RandomizationConfig(enabled=False), n_threads=1,
                            control_dt=b.control_dt, observation=b.observation, observation_noise=False),
                  task, np.array([DESIGN]))
    env.fix_command(np.zeros(3))
    env.reset_all()
    names = [n for n, _ in TERMS]
    start_i = sum(size for _, size in TERMS[:names.index("last_action")])
    act = slice(start_i, start_i + 9)  # last_action: the node's clipped action of the previous step
    obs = env.get_observations()["policy"].numpy()[0]
    diffs = [np.abs(obs - node_obs[0])]
    for k in range(steps - 1):
        obs_t, _, done, _ = env.step(torch.from_numpy(node_obs[k + 1, act][None].copy()))
        assert not bool(done[0]), f"training env reset at step {k}"
        diffs.append(np.abs(obs_t["policy"].numpy()[0] - node_obs[k + 1]))
    d = np.stack(diffs)
    assert not np.allclose(node_obs[0], node_obs[-1])  # the robot did move
    step, index = np.unravel_index(np.argmax(d), d.shape)
    assert d.max() < 1e-4, f"max abs diff {d.max():.3g} at step {step}, index {index}; per step {d.max(1)}"


def test_the_policy_follows_the_hardware_mode(ros_env, bundle) -> None:
    """The activation contract, commander side: nothing before any hardware_mode; hold targets
    at the measured pose while the hardware is not active (frozen while it ramps); ramp and
    gait only once it reads active; damping or fault stops the gait (back to standby)."""
    proc = start(installed_exe("wow_orin_policy", "policy_node"), ros_env, f"bundle:={bundle}",
                 "use_sim_time:=true", "ramp_time:=0.1")
    c = Client(hardware_mode=None)
    try:
        c.wait_for_node()
        measured = [q + 0.1 for q in ROBOT.default_pose(*DESIGN)]
        c.pose = measured
        c.run(0.3)
        assert c.cmds == [], c.cmds[:1]  # no hardware_mode heard: nothing is commanded
        c.wait(lambda: any(d["mode"] == "standby" for d in c.diag), 10, "standby")

        def last_targets() -> list[float]:
            return list(c.cmds[-1].position)

        for mode in ("damping", "ramping"):
            c.pub_mode.publish(String(data=mode))
            time.sleep(0.3)
            n0 = len(c.cmds)
            c.run(0.3)
            c.wait(lambda n0=n0: len(c.cmds) > n0 + 5, 10, f"hold targets in {mode}")
            assert last_targets() == pytest.approx(measured), (mode, last_targets())
            assert not any(_is_damping(m) for m in c.cmds[n0:])
            if mode == "damping":
                c.pose = [q + 0.05 for q in measured]  # the limp robot moves: the hold follows
                c.run(0.2)
                c.wait(lambda: last_targets() == pytest.approx(c.pose), 10, "hold follows")
                measured = list(c.pose)
        c.pose = [q - 0.2 for q in measured]  # while the hardware ramps, the hold stays put
        c.run(0.3)
        assert last_targets() == pytest.approx(measured)
        assert all(d["mode"] == "standby" for d in c.diag[-1:]), c.diag[-1:]
        c.pub_mode.publish(String(data="active"))
        c.wait(lambda: (c.run(0.05), any(d["mode"] == "policy" for d in c.diag))[1], 20, "policy")
        for mode in ("damping", "fault"):
            c.pub_mode.publish(String(data=mode))
            c.wait(lambda: (c.run(0.05), c.diag[-1]["mode"] == "standby")[1], 20, f"stop on {mode}")
            assert mode in c.diag[-1]["reason"], c.diag[-1]
            n0 = len(c.cmds)
            c.run(0.2)
            c.wait(lambda n0=n0: len(c.cmds) > n0 + 3, 10, "hold after the stop")
            assert last_targets() == pytest.approx(c.pose)  # the measured pose, not the gait's
            if mode == "damping":
                c.pub_mode.publish(String(data="active"))
                c.wait(lambda: (c.run(0.05), c.diag[-1]["mode"] == "policy")[1], 20, "re-activated")
        assert proc.poll() is None
    finally:
        c.close()
        out = stop(proc)
    assert "Traceback" not in out, out
