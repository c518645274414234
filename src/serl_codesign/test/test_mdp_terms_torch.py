"""One definition per MDP term serves numpy and torch: every reward, termination and
observation term (and the policy observation's builder) on random inputs gives on torch
tensors the values it gives on numpy arrays. The inputs are rounded to float32 first, so only
the arithmetic differs: torch runs in float32, numpy in float64; tolerance rtol 1e-5, atol 1e-5
(float32's 6e-8 relative rounding over a few dozen operations, and sums of up to 10 terms)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from serl_codesign.tasks.base import REWARD_TERMS, RewardInputs, compute_rewards
from serl_codesign.tasks.observations import CRITIC_TERMS, PRIVILEGED_TERMS, ObservationInputs, observation_group
from serl_codesign.tasks.terminations import TERMINATION_TERMS, TerminationInputs, any_terminated, compute_terminations
from wow_orin_policy import observation as obs_lib
from wow_orin_policy.arrays import NUMPY, TorchOps, namespace, to_numpy

N, NU = 64, 9
RTOL = ATOL = 1e-5


def _f32(a: np.ndarray) -> np.ndarray:
    """Rounded to float32 and back: the values both paths start from."""
    return a.astype(np.float32).astype(np.float64) if a.dtype.kind == "f" else a


def _both(fields: dict) -> tuple[dict, dict]:
    """(numpy float64 fields, torch fields): floats as float32 tensors, the rest as they are."""
    np_fields = {k: _f32(v) if isinstance(v, np.ndarray) else v for k, v in fields.items()}
    t_fields = {k: (torch.as_tensor(v, dtype=torch.float32) if v.dtype.kind == "f" else torch.as_tensor(v))
                if isinstance(v, np.ndarray) else v for k, v in np_fields.items()}
    return np_fields, t_fields


def _reward_fields(rng: np.random.Generator) -> dict:
    u = rng.uniform
    lower = u(-2.0, -0.5, NU)
    upper = u(0.5, 2.0, NU)
    return dict(command=u(-1, 1, (N, 3)), lin_vel_body=u(-1.5, 1.5, (N, 3)), ang_vel_body=u(-2, 2, (N, 3)),
                gravity=u(-1, 1, (N, 3)), base_height=u(0.2, 0.6, N), target_height=u(0.3, 0.5, N),
                joint_pos=u(-2.2, 2.2, (N, NU)), joint_vel=u(-20, 20, (N, NU)), joint_torque=u(-30, 30, (N, NU)),
                joint_power=u(-200, 200, (N, NU)), action=u(-3, 3, (N, NU)), last_action=u(-3, 3, (N, NU)),
                lower=lower, upper=upper, foot_z=u(-0.01, 0.2, (N, 2)), foot_force=u(0.0, 3.0, (N, 2)) ** 3,
                foot_speed_xy=u(0, 2, (N, 2)), stance=u(0, 1, (N, 2)) < 0.55, terminated=u(0, 1, N) < 0.3,
                hip_idx=np.array([0, 1, 5, 6]), sigma=0.25, swing_height=0.06)


def _close(t_value: torch.Tensor, np_value: np.ndarray, what: str) -> None:
    assert isinstance(t_value, torch.Tensor), what
    np.testing.assert_allclose(to_numpy(t_value).astype(np.float64), np_value, rtol=RTOL, atol=ATOL, err_msg=what)


@pytest.mark.parametrize("name", sorted(REWARD_TERMS))
def test_reward_term_on_torch_equals_numpy(name: str) -> None:
    np_in, t_in = _both(_reward_fields(np.random.default_rng(7)))
    ref = REWARD_TERMS[name](RewardInputs(**np_in))
    out = REWARD_TERMS[name](RewardInputs(**t_in))
    assert ref.dtype == np.float64 and out.dtype == torch.float32 and out.shape == (N,)
    _close(out, ref, name)


def test_compute_rewards_on_torch_equals_numpy_for_every_term() -> None:
    np_in, t_in = _both(_reward_fields(np.random.default_rng(8)))
    weights = {k: -0.5 + 0.1 * i for i, k in enumerate(sorted(REWARD_TERMS))}
    ref = compute_rewards(weights, RewardInputs(**np_in), 0.02)
    out = compute_rewards(weights, RewardInputs(**t_in), 0.02)
    assert list(ref) == list(out)
    for k in ref:
        _close(out[k], ref[k], k)


def _termination_fields(rng: np.random.Generator) -> dict:
    g = rng.normal(size=(N, 3))
    return dict(finite=rng.uniform(0, 1, N) > 0.1, base_height=rng.uniform(0.0, 0.6, N),
                standing_height=rng.uniform(0.4, 0.6, N), gravity=g / np.linalg.norm(g, axis=1, keepdims=True),
                height_ratio=0.5, gravity_z=-0.5)


def test_termination_terms_on_torch_equal_numpy() -> None:
    np_in, t_in = _both(_termination_fields(np.random.default_rng(9)))
    ref = compute_terminations(tuple(TERMINATION_TERMS), TerminationInputs(**np_in))
    out = compute_terminations(tuple(TERMINATION_TERMS), TerminationInputs(**t_in))
    for k in TERMINATION_TERMS:
        assert out[k].dtype == torch.bool and ref[k].any() and not ref[k].all(), k  # both outcomes drawn
        np.testing.assert_array_equal(to_numpy(out[k]), ref[k], err_msg=k)
    like = t_in["base_height"]
    any_t = any_terminated(out, N, like=like)
    assert isinstance(any_t, torch.Tensor)
    np.testing.assert_array_equal(to_numpy(any_t), any_terminated(ref, N))
    assert not any_terminated({}, N, like=like).any() and isinstance(any_terminated({}, N, like=like), torch.Tensor)


def _observation_fields(rng: np.random.Generator) -> dict:
    u = rng.uniform
    return dict(base_lin_vel_body=u(-1, 1, (N, 3)), base_height=u(0.2, 0.6, N), target_height=u(0.3, 0.5, N),
                friction=u(0.4, 1.2, N), added_mass=u(-1, 1, N), motor_strength=u(0.9, 1.1, (N, NU)),
                last_push=u(-0.4, 0.4, (N, 2)), push_active=u(0, 1, N) < 0.5, designs=u(0.2, 0.4, (N, 2)),
                foot_force=u(0, 200, (N, 2)), foot_z=u(0, 0.2, (N, 2)), weight_n=103.0)


@pytest.mark.parametrize("table", [PRIVILEGED_TERMS, CRITIC_TERMS], ids=["privileged", "critic"])
def test_observation_terms_and_groups_on_torch_equal_numpy(table: dict) -> None:
    np_in, t_in = _both(_observation_fields(np.random.default_rng(10)))
    for name, fn in table.items():
        _close(fn(ObservationInputs(**t_in)), fn(ObservationInputs(**np_in)), name)
    names = tuple(table)
    group = observation_group(table, names, ObservationInputs(**t_in))
    assert group.dtype == torch.float32
    _close(group, observation_group(table, names, ObservationInputs(**np_in)).astype(np.float64), "group")


def _policy_fields(rng: np.random.Generator) -> dict:
    q = rng.normal(size=(N, 4))
    return dict(ang_vel=rng.uniform(-2, 2, (N, 3)), quat=q / np.linalg.norm(q, axis=1, keepdims=True),
                command=rng.uniform(-1, 1, (N, 3)), joint_pos=rng.uniform(-1, 1, (N, NU)),
                joint_vel=rng.uniform(-10, 10, (N, NU)), default_pose=rng.uniform(-0.5, 0.5, (N, NU)),
                last_action=rng.uniform(-2, 2, (N, NU)), phase=rng.uniform(0, 1, N))


def test_the_policy_observation_on_torch_equals_numpy() -> None:
    """The one layout definition (wow_orin_policy.observation.build) on device tensors."""
    cfg = obs_lib.ObservationConfig()
    np_in, t_in = _both(_policy_fields(np.random.default_rng(11)))
    ref = obs_lib.build(cfg, **np_in)
    out = obs_lib.build(cfg, **t_in)
    assert ref.dtype == np.float32 and ref.shape == (N, obs_lib.OBS_DIM) and isinstance(ref, np.ndarray)
    assert out.dtype == torch.float32 and out.shape == (N, obs_lib.OBS_DIM)
    _close(out, ref.astype(np.float64), "policy observation")


def test_the_policy_observations_noise_on_torch_is_its_configured_amplitude() -> None:
    """With a torch Generator the noise is drawn on the tensors' device, deterministic per
    seed and within each term's configured amplitude of the noiseless value."""
    cfg = obs_lib.ObservationConfig()
    _, t_in = _both(_policy_fields(np.random.default_rng(12)))
    clean = obs_lib.build(cfg, **t_in)
    noisy = [obs_lib.build(cfg, **t_in, rng=torch.Generator().manual_seed(3)) for _ in range(2)]
    assert torch.equal(noisy[0], noisy[1])
    d = (noisy[0] - clean).abs()
    amp = {"base_ang_vel": cfg.noise_ang_vel * cfg.ang_vel_scale, "projected_gravity": cfg.noise_gravity,
           "joint_pos": cfg.noise_joint_pos * cfg.joint_pos_scale,
           "joint_vel": cfg.noise_joint_vel * cfg.joint_vel_scale}
    start = 0
    for name, size in obs_lib.TERMS:
        part = d[:, start:start + size]
        start += size
        bound = amp.get(name, 0.0)
        assert float(part.max()) <= bound * (1 + 1e-5) + 1e-6, name
        if bound:
            assert float(part.max()) > 0.5 * bound, name  # the noise is there


def test_namespace_follows_the_input_and_to_numpy_keeps_numpy_arrays() -> None:
    a = np.zeros(3)
    assert namespace(a) is NUMPY and to_numpy(a) is a
    ops = namespace(torch.zeros(3))
    assert isinstance(ops, TorchOps) and ops.device == torch.device("cpu") and namespace(torch.ones(2)) is ops
    ix = ops.index(np.array([0, 2]))
    assert isinstance(ix, torch.Tensor) and ix.tolist() == [0, 2]
    assert ops.asarray(np.ones(2)).dtype == torch.float32 and ops.asarray(np.array([True])).dtype == torch.bool
    x = torch.tensor([-1.0, float("nan"), 2.0])
    ops.maximum_(x, 0.0)
    ops.nan_to_zero_(x)
    assert x.tolist() == [0.0, 0.0, 2.0]
