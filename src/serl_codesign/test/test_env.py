"""The SERL environment: rsl_rl's VecEnv contract, observation groups, fair rules, resets, rewards."""

import inspect
import typing

import numpy as np
import pytest
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from serl_codesign.env import EnvConfig, SerlEnv
from serl_codesign.tasks import make_task
from wow_orin_policy.observation import OBS_DIM


@pytest.fixture(scope="module")
def env():
    designs = np.array([[0.25, 0.30], [0.31, 0.36], [0.38, 0.22], [0.40, 0.40]])
    return SerlEnv(EnvConfig(num_envs=8, envs_per_individual=2, n_threads=1), make_task("locomotion"), designs)


def test_the_env_is_rsl_rls_vecenv_fully_annotated(env):
    assert isinstance(env, VecEnv)
    for name in typing.get_type_hints(VecEnv):  # num_envs, num_actions, ..., cfg: each one set
        assert hasattr(env, name), name
    unannotated = [f"{name}({p})" for name, fn in inspect.getmembers(SerlEnv, inspect.isfunction)
                   if fn.__qualname__.startswith("SerlEnv.")
                   for p, par in inspect.signature(fn).parameters.items()
                   if p != "self" and par.annotation is inspect.Parameter.empty]
    unannotated += [f"{name} -> ?" for name, fn in inspect.getmembers(SerlEnv, inspect.isfunction)
                    if fn.__qualname__.startswith("SerlEnv.")
                    and inspect.signature(fn).return_annotation is inspect.Signature.empty]
    assert not unannotated, unannotated
    hints = typing.get_type_hints(SerlEnv.step)
    assert hints["actions"] is torch.Tensor
    assert hints["return"] == tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, typing.Any]]


def test_observation_groups(env):
    obs = env.get_observations()
    assert obs["policy"].shape == (8, OBS_DIM) and obs["policy"].dtype == torch.float32
    assert obs["privileged"].shape[0] == 8 and obs["critic"].shape[0] == 8
    # the design is the last two privileged values, constant per individual
    feats = obs["privileged"][:, -2:].numpy()
    np.testing.assert_allclose(feats[0], feats[1])
    np.testing.assert_allclose(feats[2 * 3], (np.array([0.40, 0.40]) - 0.3) / 0.1, atol=1e-6)


def test_fair_rules_share_command_stream(env):
    env.reset_all()
    for _ in range(3):
        env.resample_commands()
        c = env.command.reshape(4, 2, 3)  # individuals x replicas
        assert (c == c[0:1]).all(), "every individual sees the same command for the same replica"


def test_step_contract_and_episode_logs(env):
    env.reset_all()
    rewards = []
    saw_episode = False
    for _ in range(150):
        obs, rew, dones, extras = env.step(torch.full((8, 9), 3.0))  # flailing falls over
        assert rew.shape == (8,) and dones.shape == (8,) and extras["time_outs"].shape == (8,)
        assert torch.isfinite(obs["policy"]).all()
        rewards.append(rew)
        if "episode" in extras:
            saw_episode = True
            assert "rew_tracking_lin_vel" in extras["episode"] and "fall_rate" in extras["episode"]
    assert saw_episode, "falls must end episodes and report per-term episode sums"
    assert (torch.stack(rewards) >= 0).all(), "negative totals are clipped to zero"


def test_rewards_accumulate_per_individual(env):
    env.reset_all()
    env.begin_fitness()
    for _ in range(10):
        env.step(torch.zeros(8, 9))
    r = env.individual_rewards()
    assert r.shape == (4,) and (r > 0).all()


def test_unknown_reward_term_is_rejected():
    from serl_codesign.tasks.base import TaskConfig

    with pytest.raises(ValueError, match="unknown reward terms"):
        TaskConfig(name="x", weights={"no_such_term": 1.0})


@pytest.mark.parametrize("pushes", ["shared", "per_replica", "per_robot"])
def test_push_streams(pushes):
    """The GA's fair rule hits every robot with the same push; per_replica gives replica k
    of every design the same push (fair between designs); per_robot (distillation, the
    design fixed) a push for each robot. All at the same instants."""
    designs = np.array([[0.31, 0.36], [0.25, 0.30]])
    env = SerlEnv(EnvConfig(num_envs=8, envs_per_individual=4, n_threads=1, pushes=pushes),
                  make_task("locomotion"), designs)
    env.reset_all()
    zero = torch.zeros(8, env.num_actions)
    pushes_seen = []
    for _ in range(int(round(env.task.push_interval_s / env.dt))):
        env.step(zero)
        if env.engine.push_active.any():
            assert env.engine.push_active.all(), "pushes happen at the same instants"
            pushes_seen.append(env.engine.last_push.copy())
    assert len(pushes_seen) == 1
    p = pushes_seen[0]
    assert 0 < np.abs(p).max() <= env.task.push_max_velocity_mps + 1e-12
    distinct = {"shared": 1, "per_replica": 4, "per_robot": 8}[pushes]
    assert len(np.unique(p[:, 0])) == distinct
    if pushes != "per_robot":
        np.testing.assert_array_equal(p[:4], p[4:])  # replica k of both designs: same push


def test_unknown_push_mode_is_rejected():
    with pytest.raises(ValueError, match="pushes must be one of"):
        EnvConfig(num_envs=2, pushes="sometimes")


def test_push_interval_override_pushes_more_often():
    """Phase 2 may train on more frequent pushes than the task's (make_env push_interval_s):
    the first push comes half an interval in, then one every interval."""
    from serl_codesign.presets import get_preset
    from serl_codesign.training import make_env

    env = make_env(get_preset("smoke"), "locomotion", np.array([[0.31, 0.36]]), seed=0,
                   envs_per_individual=2, pushes="per_robot", push_interval_s=1.0)
    assert env.task.push_interval_s == 1.0
    env.reset_all()
    zero = torch.zeros(env.num_envs, env.num_actions)
    steps = []
    for k in range(int(round(3.0 / env.dt))):
        env.step(zero)
        if env.engine.push_active.any():
            steps.append(k + 1)
    assert [round(s * env.dt, 2) for s in steps] == [0.5, 1.5, 2.5]
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="push interval must be > 0"):
            make_env(get_preset("smoke"), "locomotion", np.array([[0.31, 0.36]]), seed=0,
                     envs_per_individual=2, push_interval_s=bad)


def test_rollout_counts_reward_through_falls_only_with_resets(env):
    """The sweep's two accountings: the episode return stops at a fall, the GA's fitness
    (reward_with_resets) keeps adding after the auto-reset, so it is never less."""
    from serl_codesign.rollout import rollout

    calls = []

    def flail_then_stand(obs):  # flailing falls over; standing after the reset earns reward
        calls.append(1)
        return torch.full((8, 9), 3.0 if len(calls) <= 60 else 0.0)

    st = rollout(env, flail_then_stand, steps=150)
    assert st.fell.any(), "the flailing policy must fall for this test to mean anything"
    assert (st.reward_with_resets >= st.reward - 1e-9).all()
    assert (st.reward_with_resets[st.fell] > st.reward[st.fell]).all()
    np.testing.assert_allclose(st.reward_with_resets[~st.fell], st.reward[~st.fell])
