"""The batched engine (and so the sim node, which runs it with N = 1) carries the MJCF's
motor envelope, and its randomisation keeps the envelope's zero-torque speed at the limit."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wow_orin_description import load_robot
from wow_orin_description.mjcf import build_mjcf
from wow_orin_sim.config import EngineConfig, RandomizationConfig
from wow_orin_sim.engine import BatchedEngine

ROBOT = load_robot()
DESIGNS = np.array([[0.31, 0.36], [0.25, 0.38]])


def dofs(m: mujoco.MjModel) -> np.ndarray:
    return np.array([m.jnt_dofadr[m.joint(j.name).id] for j in ROBOT.joints])


def test_engine_models_have_the_back_emf_damping() -> None:
    e = BatchedEngine(DESIGNS, EngineConfig(n_threads=1))
    ref = mujoco.MjModel.from_xml_string(build_mjcf(0.31, 0.36))
    np.testing.assert_allclose(e.models[0].dof_damping, ref.dof_damping)
    emf = np.array([j.back_emf_damping for j in ROBOT.joints])
    np.testing.assert_allclose(e.models[1].dof_damping[dofs(e.models[1])], ROBOT.joint_damping + emf, rtol=1e-5)
    coupled = e.models[0].jnt_dofadr[e.models[0].joint(ROBOT.coupled_joint).id]
    assert e.models[0].dof_damping[coupled] == pytest.approx(ROBOT.joint_damping)


def test_randomised_motors_still_stop_at_the_speed_limit() -> None:
    """Motor strength s scales the torque limit and the back-EMF alike, so the speed where no
    torque is left, s tau / (s tau / omega), stays omega; the damping scale acts on the
    passive part only."""
    dr = RandomizationConfig(enabled=True)
    e = BatchedEngine(np.repeat(DESIGNS, 4, axis=0), EngineConfig(n_threads=1, randomization=dr), seed=2)
    e.randomize()
    limit = np.array([j.velocity_limit for j in ROBOT.joints])
    emf = np.array([j.back_emf_damping for j in ROBOT.joints])
    for i, m in enumerate(e.models):
        torque = m.actuator_forcerange[:, 1]
        back_emf = m.dof_damping[dofs(m)] - ROBOT.joint_damping * e.damping_scale[i]
        np.testing.assert_allclose(back_emf, emf * e.motor_strength[i], rtol=1e-5)  # the MJCF writes 6 digits
        np.testing.assert_allclose(torque / back_emf, limit, rtol=1e-5)  # the MJCF writes 6 digits
