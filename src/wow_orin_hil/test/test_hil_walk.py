"""The real nodes walk the plant (a few seconds), and wiring mistakes in the plant table
never walk: refused at the power-on check, or damped before the walk, naming what was off."""

from __future__ import annotations

import yaml
from hil_harness import changed, run_hil, true_table

TURN_AT_OUTPUT = 2 * 3.141592653589793 / 9.1


def test_bench_calibrates_then_walks_with_new_turns(bench) -> None:
    cal, r = bench
    assert r["made_calibration"] and cal.exists()
    doc = yaml.safe_load(cal.read_text())
    assert all(0.0 <= v < TURN_AT_OUTPUT for v in doc["offsets"].values())  # sub-turn only
    assert r["outcome"] == "walked", r["reason"]
    assert r["falls"] == 0
    assert r["distance_m"] > 0.3  # 4 s of the demo's profile at up to 0.4 m/s
    assert r["tracking_error_mps"] < 0.3
    assert any(t != 0 for t in r["powerup_turns"].values())
    assert r["command_latency_ms"]["samples"] > 50
    assert r["ended_idle"] and r["tracebacks"] == []
    # The demo's phases, from the plant's ground truth.
    assert [p["phase"] for p in r["phases"]] == ["stand", "forward", "turn", "stand_end"]
    assert sum(p["falls"] for p in r["phases"]) == 0
    # The clock waits at a policy tick for that tick's command to reach the motors: most
    # commands act from the plant time they were computed at, less than one hardware
    # period (5 ms) later (a gate that only bounded the lag gave exactly 5 ms at the median).
    assert r["clock_holds"]["count"] > 0
    assert r["command_latency_sim_ms"]["p50"] < 5.0 - 1e-6


def test_a_bag_of_the_run_holds_the_robot_topics(bench) -> None:
    from wow_orin_bag.bag_reader import Bag

    _, r = bench
    topics = Bag(r["bag_path"]).info().topics
    for name in ("/joint_states", "/imu/data", "/joint_commands", "/clock", "/odom",
                 "/hardware_mode"):
        assert name in topics and topics[name].count >= 1, (name, sorted(topics))
    assert topics["/joint_states"].count > 100 and topics["/imu/data"].count > 100


def _mistake(tmp_path, bench, table, key: str) -> dict:
    cal, _ = bench
    path = tmp_path / "table.yaml"
    table.dump(path)
    return run_hil(key, tmp_path, cal, "--duration", "3", "--plant-table", str(path),
                   "--stand-s", "1")


def test_direction_flipped_on_a_bent_knee_is_refused(tmp_path, bench) -> None:
    t = true_table()
    r = _mistake(tmp_path, bench, changed(t, "left_knee", direction=-t.motor_for("left_knee").direction),
                 "flip")
    assert r["outcome"] == "refused", r
    assert "left_knee" in r["reason"] and "power-on check" in r["reason"]
    assert r["distance_m"] == 0.0


def test_two_motor_ids_swapped_never_walk(tmp_path, bench) -> None:
    t = true_table()
    pitch, yaw = t.motor_for("left_hip_pitch"), t.motor_for("left_hip_yaw")
    swapped = changed(changed(t, "left_hip_pitch", motor_id=yaw.motor_id), "left_hip_yaw",
                      motor_id=pitch.motor_id)
    r = _mistake(tmp_path, bench, swapped, "swap")
    assert r["outcome"] in ("refused", "damped") and r["distance_m"] == 0.0, r
    assert "left_hip_yaw" in r["reason"] or "left_hip_pitch" in r["reason"]


def test_mount_offset_moved_after_calibration_is_refused(tmp_path, bench) -> None:
    t = true_table()
    m = t.motor_for("left_hip_pitch")  # a belt that jumped teeth: 0.2 rad at the joint
    r = _mistake(tmp_path, bench, changed(t, "left_hip_pitch", mount_offset_rad=m.mount_offset_rad + 0.2),
                 "offset")
    assert r["outcome"] == "refused", r
    assert "left_hip_pitch" in r["reason"]
