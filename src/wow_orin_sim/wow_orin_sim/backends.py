"""The batched engine of a backend (EngineConfig.backend): C MuJoCo on CPU threads (engine.py)
or MuJoCo Warp (warp_engine.py), which is imported only when asked for: the mujoco backend
needs no Warp, and neither engine module imports the other's."""

from __future__ import annotations

import numpy as np

from wow_orin_description.robot import RobotSpec
from wow_orin_sim.config import EngineConfig
from wow_orin_sim.engine import BatchedEngine


def make_engine(designs: np.ndarray, config: EngineConfig | None = None, seed: int = 0,
                robot: RobotSpec | None = None) -> BatchedEngine:
    """N robots of `designs` on the engine of `config.backend`."""
    cfg = config or EngineConfig()
    if cfg.backend == "warp":
        from wow_orin_sim.warp_engine import WarpEngine

        return WarpEngine(designs, cfg, seed=seed, robot=robot)
    return BatchedEngine(designs, cfg, seed=seed, robot=robot)
