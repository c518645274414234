"""`wow-orin-play --bundle DIR [--viewer] [--video out.mp4]`: watch a bundle walk, no ROS.

One process, the runtime's own pieces and nothing of training: the bundle loader and student
(wow_orin_policy), the observation builder the policy node uses, and the simulation engine
the sim node uses (N = 1, nominal model: no randomisation, no pushes). The command follows the
demo's profile (stand, ramp, hold, turn, ramp down) unless --speed 0. `--viewer` opens the
MuJoCo viewer (needs a display); otherwise, or with `--video`, a robot-tracking MP4 with the
command and the measured speed in its corner. Like unitree_rl_gym's deploy_mujoco.py or
legged_gym's play.py, beside the ROS demo (wow-orin-demo), not in place of it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from wow_orin_runtime.argtypes import ArgumentParser, number
from wow_orin_runtime.paths import path_problem


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = ArgumentParser(prog="wow-orin-play", description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--bundle", required=True, help="design bundle directory")
    p.add_argument("--duration", type=number(float, 0.1, 3600), default=20.0, help="seconds of sim time")
    p.add_argument("--speed", type=number(float, -2.0, 3.0), default=0.4, help="forward speed of the profile, m/s")
    p.add_argument("--yaw-rate", type=number(float, -2.0, 2.0), default=0.3, help="turn of the profile, rad/s")
    p.add_argument("--viewer", action="store_true", help="the interactive MuJoCo viewer (needs a display)")
    p.add_argument("--video", default=None, help="write an MP4 here (default without --viewer: play.mp4)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    return p.parse_args(argv)


def play(bundle_dir: str, duration: float, speed: float, yaw_rate: float, video: str | None = None,
         viewer: bool = False) -> dict:
    """Run the student on the nominal model; returns distance, tracking error and whether it fell."""
    import numpy as np
    import torch

    from wow_orin_bringup.demo import profile
    from wow_orin_description.falls import FALL
    from wow_orin_policy import observation as obs_lib
    from wow_orin_policy.bundle import load_bundle
    from wow_orin_policy.networks import ACTION_DIM
    from wow_orin_runtime.command import held, progress
    from wow_orin_sim.config import EngineConfig, RandomizationConfig
    from wow_orin_sim.engine import BatchedEngine

    torch.set_num_threads(1)
    b = load_bundle(bundle_dir)
    engine = BatchedEngine(np.array([[b.thigh, b.shin]]),
                           EngineConfig(control_dt=b.control_dt, n_threads=1,
                                        randomization=RandomizationConfig(enabled=False)), seed=0)
    engine.reset()
    recorder = None
    if video:
        from wow_orin_sim.video import VideoRecorder

        recorder = VideoRecorder(engine, video, b.control_dt)
    handle = view_data = None
    if viewer:
        import mujoco
        import mujoco.viewer

        view_data = mujoco.MjData(engine.models[0])  # the viewer's copy, set from the engine's state
        handle = mujoco.viewer.launch_passive(engine.models[0], view_data)
    student = b.student
    student.reset()
    last_action = np.zeros(ACTION_DIM)
    r = engine.read()
    x0 = r.base_pos[0, :2].copy()
    errs, fell, steps = [], False, int(round(duration / b.control_dt))
    t_wall = time.monotonic()
    progress(hint=f"{video} holds what was played" if video else "")
    try:
        with torch.no_grad():
            for k in range(steps):
                t = k * b.control_dt
                vx, yaw = profile(t, duration, speed, yaw_rate)
                progress(f"at {t:.1f} of {duration:g} s")
                command = np.array([vx, 0.0, yaw])
                phase = np.array([(t / b.observation.gait_period_s) % 1.0])
                o = obs_lib.from_readouts(b.observation, r, command, b.default_pose, last_action, phase)
                action = student(torch.from_numpy(o))[0, :ACTION_DIM].numpy().astype(np.float64)
                last_action = action
                r = engine.step(b.targets(action)[None])
                v = r.base_lin_vel_body[0]
                if t > 0.1 * duration:
                    errs.append(float(np.hypot(v[0] - vx, v[1])))
                if recorder is not None:  # held: a Ctrl-C inside imageio's send kills ffmpeg unfinished
                    with held():
                        recorder.maybe_frame(t, f"command  vx {vx:+.2f} m/s  yaw {yaw:+.2f} rad/s\n"
                                                f"measured vx {v[0]:+.2f} m/s  t {t:5.1f} s")
                if handle is not None:
                    if not handle.is_running():
                        break
                    mujoco.mj_setState(engine.models[0], view_data, engine.get_state()[0],
                                       mujoco.mjtState.mjSTATE_FULLPHYSICS)
                    mujoco.mj_kinematics(engine.models[0], view_data)
                    handle.sync()
                    time.sleep(max(0.0, t_wall + (k + 1) * b.control_dt - time.monotonic()))
                if FALL.fallen(r.base_pos[0, 2], engine.home_base_height[0], r.projected_gravity[0, 2]):
                    fell = True
                    break
    finally:  # the video is closed (playable) and the viewer shut also on an interrupt
        with held():
            if recorder is not None:
                recorder.close()
            if handle is not None:
                handle.close()
    return {"bundle": str(bundle_dir), "duration_s": duration, "fell": fell,
            "distance_m": float(np.linalg.norm(r.base_pos[0, :2] - x0)),
            "tracking_error_mps": float(np.mean(errs)) if errs else None, "video": video}


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    if a.viewer and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        print("wow-orin-play: error: --viewer needs a display (DISPLAY is not set); use --video", file=sys.stderr)
        return 2
    video = a.video or (None if a.viewer else "play.mp4")
    if video and not (video.endswith(".mp4") and Path(video).resolve().parent.is_dir()):
        print(f"wow-orin-play: error: --video must be an .mp4 path in an existing directory, got {video[:80]!r}",
              file=sys.stderr)
        return 2
    problem = path_problem(video, "file") if video else None
    if problem:
        print(f"wow-orin-play: error: --video {str(video)[:80]!r} {problem}", file=sys.stderr)
        return 2
    if not a.viewer:
        os.environ.setdefault("MUJOCO_GL", "egl")
    from wow_orin_policy.bundle import BundleError

    try:
        out = play(a.bundle, a.duration, a.speed, a.yaw_rate, video=video, viewer=a.viewer)
    except BundleError as e:
        print(f"wow-orin-play: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(out) if a.json else
          f"{'fell' if out['fell'] else 'walked'} {out['distance_m']:.2f} m in {a.duration:g} s, "
          f"tracking error {out['tracking_error_mps']:.3f} m/s" + (f"; video {video}" if video else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
