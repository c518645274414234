"""MP4 video of a running simulation, for the sim node's `record_video` parameter."""

from __future__ import annotations

import numpy as np

from wow_orin_sim.engine import BatchedEngine


class VideoRecorder:
    """Headless MP4 of the simulation (mujoco.Renderer, MUJOCO_GL=egl; ffmpeg from
    imageio-ffmpeg's bundled binary), 30 frames per second of sim time. The camera follows the
    pelvis at a close distance, the headlight is raised so the robot reads well, and an
    optional caption (command, speed) is drawn in the corner of each frame."""

    FPS = 30
    WIDTH, HEIGHT = 640, 480
    DISTANCE_M = 1.7  # camera to pelvis: the robot fills about half the frame height

    def __init__(self, engine: BatchedEngine, path: str, group_dt: float) -> None:
        import imageio_ffmpeg
        import mujoco

        self.engine, self.path = engine, path
        self.mujoco = mujoco
        self.model = engine.models[0]
        self.data = mujoco.MjData(self.model)
        self.model.vis.headlight.ambient[:] = 0.45  # render-only settings: physics is unaffected
        self.model.vis.headlight.diffuse[:] = 0.75
        self.renderer = mujoco.Renderer(self.model, self.HEIGHT, self.WIDTH)
        self.camera = mujoco.MjvCamera()
        self.camera.distance, self.camera.azimuth, self.camera.elevation = self.DISTANCE_M, 135.0, -12.0
        self.writer = imageio_ffmpeg.write_frames(path, (self.WIDTH, self.HEIGHT), fps=self.FPS,
                                                  quality=7, macro_block_size=16)
        self.writer.send(None)
        self.next_t = 0.0
        self.frames = 0

    def maybe_frame(self, sim_t: float, caption: str = "") -> None:
        if sim_t + 1e-9 < self.next_t:
            return
        mj = self.mujoco
        mj.mj_setState(self.model, self.data, self.engine.get_state()[0], mj.mjtState.mjSTATE_FULLPHYSICS)
        mj.mj_kinematics(self.model, self.data)
        self.camera.lookat[:] = self.data.qpos[:3]
        self.camera.lookat[2] = max(0.45, float(self.data.qpos[2]) - 0.15)  # frame the legs too
        self.renderer.update_scene(self.data, camera=self.camera)
        frame = self.renderer.render()
        frame = np.ascontiguousarray(_captioned(frame, caption) if caption else frame)
        while self.next_t <= sim_t + 1e-9:  # steps coarser than a frame: repeat it, keep the clock
            self.writer.send(frame)
            self.frames += 1
            self.next_t += 1.0 / self.FPS

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()


def _captioned(frame: np.ndarray, text: str) -> np.ndarray:
    """The frame with `text` on a dark band at the top left (Pillow's built-in font)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    lines = text.splitlines()
    draw.rectangle((0, 0, 8 + 7 * max(len(x) for x in lines), 6 + 14 * len(lines)), fill=(0, 0, 0))
    for k, line in enumerate(lines):
        draw.text((5, 3 + 14 * k), line, fill=(255, 255, 255))
    return np.asarray(img)
