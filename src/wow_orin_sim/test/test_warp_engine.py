"""The Warp backend of the batched engine on Warp's CPU device: one Warp model carries every
robot's design and randomisation, its constraint buffers never overflow, the A1 envelope holds,
and the backend/device settings are checked (the trajectories against C MuJoCo:
serl_codesign/test/test_warp_parity.py)."""

from __future__ import annotations

import numpy as np
import pytest

from wow_orin_sim.backends import make_engine
from wow_orin_sim.config import EngineConfig, RandomizationConfig

DESIGNS = np.array([[0.20, 0.20], [0.20, 0.40], [0.40, 0.20], [0.40, 0.40]])


@pytest.fixture(scope="module")
def engine(warp_kernels):
    e = make_engine(np.repeat(DESIGNS, 2, axis=0),
                    EngineConfig(backend="warp", randomization=RandomizationConfig(enabled=True)), seed=5)
    e.randomize()
    e.reset()
    yield e
    e.close()


def test_one_warp_model_carries_every_design_and_draw(engine) -> None:
    """Every float field in which the robots' MjModels differ (designs, randomisation, the
    damped state, a motor law) is a batched field of the Warp model, or one no step reads."""
    engine.set_damping(np.array([1]), True)
    engine.set_motor_law(2, kp=np.full(engine.nu, 20.0), kd=np.full(engine.nu, 0.5), q_target=engine.default_pose[2],
                         dq_target=np.zeros(engine.nu), tau_ff=np.zeros(engine.nu), tau_limit=np.full(engine.nu, 10.0))
    assert engine.nonuniform_fields() == []
    engine.clear_motor_law(2)
    engine.set_damping(np.array([1]), False)
    assert engine.nonuniform_fields() == []


def test_falls_never_overflow_and_the_envelope_holds(engine, capfd) -> None:
    """Hard random targets for 1.5 s knock the robots over (pelvis on the floor: the most
    contacts the model can make): no world overflows its contact or constraint buffers, Warp
    prints no overflow warning, and no joint torque exceeds its robot's (randomised) limit."""
    engine.reset()
    capfd.readouterr()
    rng = np.random.default_rng(0)
    lowest = np.full(engine.n, np.inf)
    limits = np.stack([m.actuator_forcerange[:, 1] for m in engine.models])
    for _ in range(75):
        r = engine.step(engine.default_pose + rng.uniform(-1.5, 1.5, engine.default_pose.shape))
        lowest = np.minimum(lowest, r.base_pos[:, 2])
        assert np.all(np.abs(r.joint_torque) <= limits * (1 + 1e-4) + 1e-4)
    out = capfd.readouterr()
    assert "overflow" not in (out.out + out.err).lower()
    assert not engine.overflowed().any()
    assert (lowest < 0.5 * engine.home_base_height).sum() >= engine.n // 2  # most of them fell
    assert engine.state_finite().all()


def test_readouts_are_device_tensors_and_numpy(engine) -> None:
    """read_tensors: float32 tensors on the engine's device; read: the same values as float64."""
    t = engine.read_tensors()
    r = engine.read()
    assert t["joint_pos"].shape == (engine.n, engine.nu) and str(t["joint_pos"].device) == "cpu"
    np.testing.assert_allclose(r.joint_pos, t["joint_pos"].double().numpy())
    assert r.foot_force.shape == (engine.n, 2) and r.base_quat.dtype == np.float64


@pytest.mark.parametrize(("backend", "device"), [("mujoco", "cuda"), ("bullet", "cpu"), ("warp", "tpu")])
def test_backend_and_device_are_checked(backend: str, device: str) -> None:
    with pytest.raises(ValueError, match="backend|device"):
        EngineConfig(backend=backend, device=device)


def test_cuda_without_a_gpu_is_refused_in_one_line() -> None:
    import warp as wp

    wp.init()
    if wp.is_cuda_available():
        pytest.skip("this machine has a CUDA device")
    with pytest.raises(ValueError, match="no CUDA device"):
        make_engine(DESIGNS[:1], EngineConfig(backend="warp", device="cuda"))
