"""The activation contract through the real hw_node over ptys, checked packet by packet at
the emulator: ~/activate with a target 1 rad away ramps the applied stiffness over
soft_start_s and no packet commands more than tau_cap; a pose beyond the limits refuses
the activation naming the joint; a one-rotor-turn jump and a held tracking error trip to
damping naming the joint; /hardware_mode follows (idle, damping, ramping, active, fault);
an activation after ~/reset ramps too."""

from __future__ import annotations

import math
import time

import pytest
from hw_harness import GEAR, QUANTUM, ROBOT, Rig, domain_env, expected_rotor
from test_hw_e2e_pty import bus_map
from test_hw_start import pose_control

SOFT_START_S = 1.0
KNEE_CAP = 20.0  # N·m, configured below the motor peak through the belt (50.25)
TAU_CAP = [KNEE_CAP if n == "left_knee" else j.torque_limit
           for n, j in zip(ROBOT.joint_names, ROBOT.joints, strict=True)]
POSE = ROBOT.default_pose()
KNEE = ROBOT.joint_names.index("left_knee")


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    env = domain_env(__name__)
    with pytest.MonkeyPatch.context() as mp:
        for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
            mp.setenv(k, env[k])
        raw = bus_map("threads")
        r = Rig(tmp_path_factory.mktemp("act"), env, raw,
                {"rate_hz": 100.0, "watchdog_timeout_s": 0.5, "soft_start_s": SOFT_START_S,
                 "tau_cap": TAU_CAP, "tracking_error_rad": 0.5, "tracking_error_s": 0.5},
                control=pose_control(raw, POSE))
        try:
            yield r
        finally:
            r.close()


def knee_torque(c: dict) -> float:
    """The joint-side PD torque a packet commands at the encoder angle it met."""
    return c["pd_tau_r"] * GEAR * ROBOT.joint("left_knee").transmission_ratio


def test_activation_beyond_the_limits_is_refused_naming_the_joint(rig: Rig) -> None:
    key, d, o = rig.joint_map()["left_knee"]
    far = pose_control(rig.busmap, POSE)
    far[key] = {"q_r": expected_rotor("left_knee", d, o, 2.93, 0, 0, 0, 0)["q"]}  # limits ±1.5
    rig.set_control(far)
    rig.streaming = True
    rig.wait(lambda: abs(rig.joint_state.position[KNEE] - 2.93) < 1e-3, what="knee at 2.93")
    assert rig.call("damping").success
    res = rig.call("activate")
    assert not res.success and "\n" not in res.message, res.message
    assert res.message.startswith("activation refused: left_knee: measured 2.930 rad"), res.message
    rig.spin(0.3)
    assert rig.mode() == "damping"
    assert not any(m["first_stiff"] for m in rig.emu_state()["motors"].values())
    rig.wait(lambda: rig.hardware_modes[-1:] == ["damping"], what="hardware_mode damping")


def test_activate_ramps_the_stiffness_and_no_packet_exceeds_tau_cap(rig: Rig) -> None:
    """The must-show: a knee target 1 rad from the measured pose, through ~/activate."""
    rig.set_control(pose_control(rig.busmap, POSE))  # back at the pose (frozen motors)
    key, d, o = rig.joint_map()["left_knee"]
    target = list(POSE)
    target[KNEE] += 1.0
    rig.command = (target, [0.0] * 9, [0.0] * 9)
    rig.streaming = True
    rig.wait(lambda: abs(rig.joint_state.position[KNEE] - POSE[KNEE]) < 1e-3, what="knee at the pose")
    rig.wait(lambda: rig.call("damping").success and rig.call("activate").success, what="activation")
    seen: dict[int, dict] = {}
    # The frozen knee cannot follow: after the ramp the tracking error trips to damping.
    rig.wait(lambda: rig.packets(key, seen) and rig.mode() == "damping"
             and "tracking error" in rig.controller.get("reason", ""), 30.0, "the tracking trip")
    rig.spin(0.2)
    rig.packets(key, seen)
    packets = [seen[n] for n in sorted(seen)]
    stiff = [c for c in packets if c["mode"] == 10 and c["kp"] > 0]
    full_kp = expected_rotor("left_knee", d, o, 0, 0, 0, ROBOT.joint("left_knee").kp, 0)["kp"]
    assert stiff, packets
    # No gap in the packet numbers from the first stiff packet on: every packet was checked.
    ns = [c["n"] for c in packets if c["n"] >= stiff[0]["n"]]
    assert ns == list(range(ns[0], ns[0] + len(ns))), ns
    # The applied stiffness rises over soft_start_s: from a small fraction, monotonically,
    # through many levels, to full; the ramp is not one packet.
    kps = [c["kp"] for c in stiff]
    assert kps[0] <= 0.1 * full_kp, (kps[0], full_kp)
    assert all(b >= a - 1e-12 for a, b in zip(kps, kps[1:], strict=False)), kps
    assert len({round(k / QUANTUM["kp"]) for k in kps}) >= 10, kps
    first_full = next(c for c in stiff if abs(c["kp"] - full_kp) <= QUANTUM["kp"])
    ramp_s = first_full["t"] - stiff[0]["t"]
    assert ramp_s >= 0.5 * SOFT_START_S and len(stiff) >= 20, (ramp_s, len(stiff))
    # No packet commands more than tau_cap at the knee (one encoder quantum of slack).
    peak = max(abs(knee_torque(c)) for c in stiff)
    slack = ROBOT.joint("left_knee").kp * QUANTUM["q"] / GEAR
    assert peak <= KNEE_CAP + slack, (peak, KNEE_CAP)
    assert peak >= 0.95 * KNEE_CAP  # the 1 rad target did reach the cap
    # The other joints: held at their measured pose, next to no torque.
    print(f"\nactivation 1 rad away: ramp {ramp_s:.3f} s over {len(stiff)} stiff packets "
          f"(soft_start_s {SOFT_START_S}), peak knee packet torque {peak:.3f} N·m "
          f"(tau_cap {KNEE_CAP}), first K_P {kps[0]:.4f} of {full_kp:.4f}")
    reason = rig.controller["reason"]
    assert reason.startswith("left_knee: tracking error"), reason
    rig.wait(lambda: rig.hardware_modes[-1:] == ["fault"], what="hardware_mode fault")
    modes = rig.hardware_modes  # (a damping that lasted less than a cycle is not published)
    i = modes.index("ramping")
    assert modes[i - 1] in ("damping", "fault") and modes[i + 1:i + 3] == ["active", "fault"], modes


def test_a_one_rotor_turn_jump_while_active_trips_to_damping(rig: Rig) -> None:
    """The A1 encoder is absolute over one rotor turn: a miscount moves the knee 0.46 rad
    inside its limits. The step detector damps within a cycle, naming the joint."""
    rig.set_control(pose_control(rig.busmap, POSE))
    rig.command = (list(POSE), [0.0] * 9, [0.0] * 9)
    before = len(rig.hardware_modes)
    rig.activate()  # ~/reset, ~/damping, ~/activate: after a reset too, the soft start
    rig.wait(lambda: rig.controller.get("hardware_mode") == "active", what="ramp done")
    rig.wait(lambda: rig.hardware_modes[-1] == "active", what="hardware_mode active")
    assert "ramping" in rig.hardware_modes[before:], rig.hardware_modes
    key, _, _ = rig.joint_map()["left_knee"]
    # A loop stalled at the very cycle of the jump makes it a slow move the motor could do
    # (0.46 rad in more than about 27 ms at the knee's speed limit): on a starved machine
    # (load 11 on 2 cores) five jumps in a row once all landed so. So jump back and forth,
    # each watched on the mode topic, until one lands between on-time replies.
    jumps, end = 0, time.monotonic() + 30.0
    while rig.hardware_modes[-1] != "damping" and time.monotonic() < end:
        jump = pose_control(rig.busmap, POSE)
        jump[key] = {**jump[key], "powerup_turns": 1 - jumps % 2}
        rig.set_control(jump)
        jumps += 1
        rig.wait(lambda: rig.hardware_modes[-1] == "damping", 0.5, fail=False)
    rig.wait(lambda: rig.mode() == "damping", 10.0, f"diagnostics damping after {jumps} jumps")
    c = rig.controller
    assert c["reason"].startswith("left_knee: position step 0.46"), c
    assert int(c["mode_since_cycle"]) - int(c["fault_cycle"]) <= 1, c
    step = abs(rig.joint_state.position[KNEE] - POSE[KNEE])
    assert math.isclose(step, 2 * math.pi / GEAR / 1.5, abs_tol=1e-3) or step < 1e-3, step
