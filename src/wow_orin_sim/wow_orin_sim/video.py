"""MP4 video of a running simulation, for the sim node's `record_video` parameter."""

from __future__ import annotations

import numpy as np

from wow_orin_sim.engine import BatchedEngine


class VideoRecorder:
    """Headless MP4 of the simulation (mujoco.Renderer, MUJOCO_GL=egl; ffmpeg from
    imageio-ffmpeg's bundled binary), 30 frames per second of sim time, camera tracking the pelvis."""

    FPS = 30
    WIDTH, HEIGHT = 640, 480

    def __init__(self, engine: BatchedEngine, path: str, group_dt: float) -> None:
        import imageio_ffmpeg
        import mujoco

        self.engine, self.path = engine, path
        self.mujoco = mujoco
        self.model = engine.models[0]
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, self.HEIGHT, self.WIDTH)
        self.camera = mujoco.MjvCamera()
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 2.5, 135.0, -15.0
        self.writer = imageio_ffmpeg.write_frames(path, (self.WIDTH, self.HEIGHT), fps=self.FPS,
                                                  quality=7, macro_block_size=16)
        self.writer.send(None)
        self.next_t = 0.0
        self.frames = 0

    def maybe_frame(self, sim_t: float) -> None:
        if sim_t + 1e-9 < self.next_t:
            return
        self.next_t = sim_t + 1.0 / self.FPS
        mj = self.mujoco
        mj.mj_setState(self.model, self.data, self.engine.get_state()[0], mj.mjtState.mjSTATE_FULLPHYSICS)
        mj.mj_kinematics(self.model, self.data)
        self.camera.lookat[:] = self.data.qpos[:3]
        self.renderer.update_scene(self.data, camera=self.camera)
        self.writer.send(np.ascontiguousarray(self.renderer.render()))
        self.frames += 1

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
