"""The activation contract and the new trips, on plain data: refusal naming the joint, the
soft start (gains 0 -> full, targets blended from the measured pose), the torque cap on
every target, the published mode, position-step and tracking-error detectors."""

from __future__ import annotations

import math

import pytest

from wow_orin_description import load_robot
from wow_orin_hw.activation import (
    SoftStart,
    activation_refusal,
    cap_targets,
    default_torque_caps,
    published_mode,
)
from wow_orin_hw.calibration import rotor_turn_at_output
from wow_orin_hw.safety import Mode, MotorHealth, Safety, SafetyConfig
from wow_orin_hw.trips import StepDetector, TrackingDetector

ROBOT = load_robot()
J = ROBOT.joints
KNEE = ROBOT.joint_names.index("left_knee")


def test_activation_is_refused_naming_the_joint_when_a_position_is_off_or_unknown() -> None:
    pose = ROBOT.default_pose()
    ok = [True] * 9
    assert activation_refusal(J, pose, ok, 0.1) == ""
    far = list(pose)
    far[KNEE] = 2.93  # the probe: limits ±1.5
    why = activation_refusal(J, far, ok, 0.1)
    assert why.startswith("left_knee: measured 2.930 rad") and "joint_limit_margin_rad" in why
    far[KNEE] = 1.55  # within the margin: accepted
    assert activation_refusal(J, far, ok, 0.1) == ""
    unknown = list(pose)
    unknown[2] = math.nan
    assert activation_refusal(J, unknown, ok, 0.1) == "left_hip_pitch: no measured position"
    assert activation_refusal(J, pose, [True] * 8 + [False], 0.1) == \
        "right_ankle: no measured position"


def test_the_soft_start_ramps_the_gains_and_blends_the_targets() -> None:
    soft = SoftStart(1.0)
    measured = ROBOT.default_pose()
    commanded = list(measured)
    commanded[KNEE] += 1.0
    kp, kd, damping = [j.kp for j in J], [j.kd for j in J], [0.5] * 9
    soft.begin(10.0, measured, J)
    for t, a in ((10.0, 0.0), (10.25, 0.25), (10.5, 0.5), (11.0, 1.0), (12.0, 1.0)):
        assert soft.advance(t) == pytest.approx(a)
        q = soft.targets(commanded)
        g_kp, g_kd = soft.gains(kp, kd, damping)
        assert q[KNEE] == pytest.approx(measured[KNEE] + a)
        assert g_kp[KNEE] == pytest.approx(a * kp[KNEE])
        assert g_kd[KNEE] == pytest.approx(0.5 + a * (kd[KNEE] - 0.5))
    # A stalled loop does not skip the ramp: one cycle advances it one period at most.
    stalled = SoftStart(1.0, max_step_s=0.01)
    stalled.begin(0.0, measured, J)
    assert stalled.advance(0.5) == pytest.approx(0.01)  # 0.5 s late: one step only
    assert stalled.advance(0.51) == pytest.approx(0.02)
    # The start pose is a target: clamped into the limits (a knee measured at 1.55).
    far = list(measured)
    far[KNEE] = 1.55
    soft.begin(0.0, far, J)
    assert soft.start_pose[KNEE] == J[KNEE].upper


def test_targets_are_capped_so_no_pd_torque_exceeds_tau_cap() -> None:
    caps = default_torque_caps(J)
    assert caps[KNEE] == pytest.approx(33.5 * 1.5)  # the A1 peak through the belt
    q = ROBOT.default_pose()
    kp = [j.kp for j in J]
    target = [x + 1.0 for x in q]
    ff = [0.0] * 9
    ff[KNEE] = 10.0
    out = cap_targets(target, q, kp, ff, caps)
    for i in range(9):
        tau = ff[i] + kp[i] * (out[i] - q[i])
        assert tau <= caps[i] + 1e-9
        assert tau == pytest.approx(caps[i])  # 1 rad at full stiffness saturates the cap
    low = list(caps)
    low[KNEE] = 5.0
    out = cap_targets([x - 1.0 for x in q], q, kp, [0.0] * 9, low)
    assert kp[KNEE] * (out[KNEE] - q[KNEE]) == pytest.approx(-5.0)
    near = [x + 0.01 for x in q]
    assert cap_targets(near, q, kp, [0.0] * 9, caps) == pytest.approx(near)  # small: unchanged
    assert cap_targets(target, q, [0.0] * 9, ff, caps) == target  # no stiffness: nothing to cap


@pytest.mark.parametrize("state, want", [
    (("idle", 1.0, "", False, "start"), "idle"),
    (("damping", 1.0, "", False, "requested damping"), "damping"),
    (("damping", 1.0, "", False, "damping requested by /joint_commands"), "damping"),
    (("damping", 1.0, "", False, "reset"), "damping"),
    (("active", 0.3, "", False, "requested active"), "ramping"),
    (("active", 1.0, "", False, "requested active"), "active"),
    (("damping", 1.0, "left_knee: motor error 4", False, "left_knee: motor error 4"), "fault"),
    (("damping", 1.0, "", True, "emergency stop"), "fault"),
    (("damping", 1.0, "", False, "watchdog: no command for 0.2 s"), "fault"),
    (("damping", 1.0, "", False, "refused start_mode active: x"), "fault"),
    (("idle", 1.0, "power-on check: left_knee reads 0.8 rad", False, "start"), "fault"),
])
def test_published_mode(state, want) -> None:
    assert published_mode(*state) == want


def test_a_one_rotor_turn_jump_trips_the_step_detector() -> None:
    det = StepDetector(J)
    q = ROBOT.default_pose()
    ok = [True] * 9
    turn_at_knee = rotor_turn_at_output(ROBOT.a1.gear_ratio) / J[KNEE].transmission_ratio
    assert turn_at_knee == pytest.approx(0.46, abs=0.01)
    assert det.update(0.0, q, ok) == []
    moving = list(q)
    for k in range(1, 20):  # the knee at its full speed: no trip
        moving[KNEE] += J[KNEE].velocity_limit * 0.02
        assert det.update(0.02 * k, moving, ok) == []
    jumped = list(moving)
    jumped[KNEE] += turn_at_knee
    for dt in (0.005, 0.02):  # 200 Hz and 50 Hz
        det.reset()
        det.update(1.0, moving, ok)
        faults = det.update(1.0 + dt, jumped, ok)
        assert len(faults) == 1 and faults[0].startswith("left_knee: position step 0.46"), faults
    # Every joint's one-turn jump trips at 50 Hz.
    for i, j in enumerate(J):
        det.reset()
        det.update(0.0, q, ok)
        step = list(q)
        step[i] += rotor_turn_at_output(ROBOT.a1.gear_ratio) / j.transmission_ratio
        assert det.update(0.02, step, ok) and det.update(0.02, step, ok) == []
    # A missed reply is skipped: the step is measured against the last reading and its time.
    det.reset()
    det.update(0.0, q, ok)
    later = list(q)
    later[KNEE] += J[KNEE].velocity_limit * 0.1
    assert det.update(0.02, [math.nan] * 9, [False] * 9) == []
    assert det.update(0.1, later, ok) == []


def test_a_late_exchange_read_against_a_prompt_one_is_not_a_step() -> None:
    """The knee at full speed, read by a 3 ms exchange and then, 1.1 ms after its end, by a
    prompt one: the readings can be 4.1 ms apart, which the bound allows; a turn jump in
    the same exchanges still trips."""
    det = StepDetector(J)
    q = ROBOT.default_pose()
    ok = [True] * 9
    det.update(1.003, q, ok, started=1.000)  # sampled at its start, stamped at its end
    moved = list(q)
    moved[KNEE] += J[KNEE].velocity_limit * 0.0041
    assert det.update(1.0041, moved, ok, started=1.0040) == []
    det.reset()
    det.update(1.003, q, ok, started=1.000)
    moved[KNEE] = q[KNEE] + rotor_turn_at_output(ROBOT.a1.gear_ratio) / J[KNEE].transmission_ratio
    faults = det.update(1.0041, moved, ok, started=1.0040)
    assert len(faults) == 1 and "in up to 4.1 ms" in faults[0], faults
    # Stamped at the ends alone, the same full-speed motion reads as a step.
    det.reset()
    det.update(1.003, q, ok)
    moved[KNEE] = q[KNEE] + J[KNEE].velocity_limit * 0.0041
    assert det.update(1.0041, moved, ok)


def test_a_tracking_error_held_beyond_the_bound_trips() -> None:
    det = TrackingDetector(J, 0.5, 0.3)
    q = ROBOT.default_pose()
    target = list(q)
    target[KNEE] += 0.8
    assert det.update(0.0, target, q) == []
    assert det.update(0.3, target, q) == []  # held 0.3 s: not beyond yet
    back = det.update(0.2, q, q)  # followed in between: the clock restarts
    assert back == []
    assert det.update(0.4, target, q) == [] and det.update(0.65, target, q) == []
    faults = det.update(0.75, target, q)
    assert len(faults) == 1 and faults[0].startswith("left_knee: tracking error 0.800 rad"), faults
    small = list(q)
    small[KNEE] += 0.4
    det.reset()
    assert all(det.update(t, small, q) == [] for t in (0.0, 1.0, 5.0))


def test_detected_faults_trip_safety_to_damping_naming_the_joint() -> None:
    s = Safety(SafetyConfig(), Mode.DAMPING)
    assert s.request(Mode.ACTIVE, True)[0]
    health = [MotorHealth(j.name, True, 30.0, 0, 0, q, j.lower, j.upper)
              for j, q in zip(J, ROBOT.default_pose(), strict=True)]
    s.update(0.0, health, ["left_knee: position step 0.460 rad in 5.0 ms, beyond ..."])
    assert s.mode == Mode.DAMPING and s.reason.startswith("left_knee: position step")
    s.update(0.0, health)
    assert s.fault == ""  # one cycle: no fault present any more, ~/activate may follow
