"""Base-velocity Kalman filter: IMU acceleration predicts, the learned estimator corrects.

State: base linear velocity in the body frame (m/s). Prediction at the IMU rate with the
body-frame kinematics v' = a - w x v, where a = specific force + gravity (the
accelerometer measures specific force; gravity in the body frame comes from the IMU
orientation). Update at the control rate with the student's velocity estimate, which has
no drift but is noisy; the IMU integration is smooth but drifts. The pose is dead
reckoning in the odom frame (orientation straight from the IMU).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from wow_orin_policy.observation import gravity_from_quat

G = 9.81


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """w x y z -> 3x3 body-to-world rotation."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


class VelocityFilter:
    """filterpy KalmanFilter over the body-frame base velocity, plus odom dead reckoning."""

    def __init__(self, process_noise_acc: float, measurement_noise_vel: float, initial_std: float) -> None:
        self.q_acc = float(process_noise_acc)
        self.kf = KalmanFilter(dim_x=3, dim_z=3, dim_u=3)
        self.kf.H = np.eye(3)
        self.kf.R = np.eye(3) * float(measurement_noise_vel) ** 2
        self.initial_var = float(initial_std) ** 2
        self.reset()

    def reset(self) -> None:
        self.kf.x = np.zeros((3, 1))
        self.kf.P = np.eye(3) * self.initial_var
        self.position = np.zeros(3)
        self.last_t: float | None = None

    @property
    def velocity(self) -> np.ndarray:
        return self.kf.x[:, 0].copy()

    @property
    def covariance(self) -> np.ndarray:
        return self.kf.P.copy()

    def predict(self, t: float, quat: np.ndarray, gyro: np.ndarray, specific_force: np.ndarray) -> None:
        """One IMU sample at time t (s); the first sample only sets the time."""
        if self.last_t is None or t <= self.last_t:
            self.last_t = t if self.last_t is None else self.last_t
            return
        dt = min(t - self.last_t, 0.1)  # a long gap must not blow the covariance up
        self.last_t = t
        g_body = G * gravity_from_quat(np.asarray(quat, dtype=np.float64)[None])[0]
        wx = np.array([[0.0, -gyro[2], gyro[1]], [gyro[2], 0.0, -gyro[0]], [-gyro[1], gyro[0], 0.0]])
        self.kf.F = np.eye(3) - wx * dt
        self.kf.B = np.eye(3) * dt
        self.kf.Q = np.eye(3) * (self.q_acc * dt) ** 2
        self.kf.predict(u=(np.asarray(specific_force, dtype=np.float64) + g_body)[:, None])
        self.position += quat_to_matrix(np.asarray(quat, dtype=np.float64)) @ self.velocity * dt

    def update(self, velocity_body: np.ndarray) -> None:
        self.kf.update(np.asarray(velocity_body, dtype=np.float64)[:, None])
