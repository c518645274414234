"""What counts as a fall, once for training, evaluation, the demo and the player: the pelvis
below a fraction of its standing height, or tilted so far that gravity's projection on the
body z axis rises above a threshold (-0.6: about 53 degrees from upright)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FallRule:
    height_ratio: float = 0.6  # of the design's standing pelvis height
    gravity_z: float = -0.6  # projected gravity z (body frame) above this: fallen

    def fallen(self, height, standing_height, gravity_z) -> np.ndarray:
        """Elementwise: pelvis height (m), standing height (m), projected gravity z (unitless)."""
        return (np.asarray(height) < self.height_ratio * np.asarray(standing_height)) | (
            np.asarray(gravity_z) > self.gravity_z)


FALL = FallRule()
