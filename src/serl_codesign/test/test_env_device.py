"""SerlEnv on the warp backend keeps the MDP on the device (Warp's CPU device here, 4 robots):
every step reads the engine's device tensors (never its numpy readouts), and its observations,
rewards, dones, episode sums and fitness are torch tensors whose values are what the numpy
path of the same env code gives on the same readouts and state (float32 against float64:
rtol 1e-5, atol 2e-5). Pushes and time-outs come every few steps, so the push state, the
resets and the episode logs are exercised too."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from serl_codesign.env import ENGINE_PARAMS, EnvConfig, SerlEnv
from serl_codesign.tasks import make_task
from serl_codesign.tasks.terminations import TerminationInputs, any_terminated, compute_terminations
from wow_orin_policy.arrays import to_numpy
from wow_orin_sim.engine import Readouts

DESIGNS = np.array([[0.25, 0.30], [0.38, 0.36]])
RTOL, ATOL = 1e-5, 2e-5
STEPS = 14


def _task():
    # pushes from step 2 on every 5 steps, time-outs every 6 steps
    return dataclasses.replace(make_task("locomotion"), push_interval_s=0.1, episode_length_s=0.12)


def _env(backend: str, noise: bool = False, host_noise: bool = False) -> SerlEnv:
    cfg = EnvConfig(num_envs=4, envs_per_individual=2, n_threads=1, observation_noise=noise, backend=backend,
                    host_noise=host_noise)
    return SerlEnv(cfg, _task(), DESIGNS, seed=3)


def _host_readouts(r: Readouts) -> Readouts:
    return Readouts(**{f.name: to_numpy(getattr(r, f.name)).astype(np.float64) for f in dataclasses.fields(r)})


class _Twin:
    """The same env code on numpy (a mujoco-backend SerlEnv), given the warp env's state and
    engine values before each call, so that its MDP methods compute the reference."""

    def __init__(self, env: SerlEnv, noise: bool = False) -> None:
        self.env, self.np_env = env, _env("mujoco", noise)
        self.np_env._engine_params = lambda: {k: getattr(env.engine, k) for k in ENGINE_PARAMS}

    def sync(self) -> SerlEnv:
        e, t = self.env, self.np_env
        t.last_action = to_numpy(e.last_action).astype(np.float64)
        t.command = to_numpy(e.command).astype(np.float64)
        t.push_timer = to_numpy(e.push_timer).astype(np.float64)
        t._target_height = to_numpy(e._target_height).astype(np.float64)
        t.reward_sum = to_numpy(e.reward_sum).copy()
        t._episode_sums = {k: to_numpy(v).copy() for k, v in e._episode_sums.items()}
        t.episode_length_buf = e.episode_length_buf.cpu().clone()
        return t


@pytest.fixture(scope="module")
def device_env(warp_kernels):
    env = _env("warp")
    yield env
    env.engine.close()


def test_the_warp_env_step_stays_on_the_device_and_matches_the_numpy_terms(device_env: SerlEnv) -> None:
    env = device_env
    twin = _Twin(env)
    numpy_reads = {"read": 0, "state_finite": 0}

    def counting(name: str):
        fn = getattr(env.engine, name)

        def counted(*a):
            numpy_reads[name] += 1
            return fn(*a)
        return counted

    for name in numpy_reads:  # the numpy readouts of the engine: never during a step
        setattr(env.engine, name, counting(name))
    checked = {"reward": 0, "obs": 0, "terminated": 0}
    env_reward, env_obs = env._reward, env._observations

    def reward(r: Readouts, a, terminated):
        ref_twin = twin.sync()
        hr = _host_readouts(r)
        ref = ref_twin._reward(hr, to_numpy(a).astype(np.float64), to_numpy(terminated))
        ends = compute_terminations(env.task.terminations, TerminationInputs(
            finite=np.isfinite(hr.base_pos).all(1), base_height=hr.base_pos[:, 2],
            standing_height=ref_twin._target_height + ref_twin._height_offset, gravity=hr.projected_gravity,
            height_ratio=env.task.termination_height_ratio, gravity_z=env.task.termination_gravity_z))
        np.testing.assert_array_equal(to_numpy(terminated), any_terminated(ends, env.num_envs))
        out = env_reward(r, a, terminated)
        assert isinstance(out, torch.Tensor) and out.dtype == torch.float32
        np.testing.assert_allclose(to_numpy(out), ref, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(to_numpy(env.reward_sum), ref_twin.reward_sum, rtol=RTOL, atol=ATOL)
        for k, v in env._episode_sums.items():
            np.testing.assert_allclose(to_numpy(v), ref_twin._episode_sums[k], rtol=RTOL, atol=ATOL, err_msg=k)
        checked["reward"] += 1
        checked["terminated"] += int(to_numpy(terminated).any())
        return out

    def observations(r: Readouts):
        assert all(isinstance(getattr(r, f.name), torch.Tensor) for f in dataclasses.fields(r))
        ref = twin.sync()._observations(_host_readouts(r))
        out = env_obs(r)
        for group in ("policy", "privileged", "critic"):
            assert out[group].dtype == torch.float32 and out[group].device == torch.device("cpu")
            np.testing.assert_allclose(out[group].numpy(), ref[group].numpy(), rtol=RTOL, atol=ATOL, err_msg=group)
        checked["obs"] += 1
        return out

    env._reward, env._observations = reward, observations
    try:
        env.reset_all()
        gen = torch.Generator().manual_seed(0)
        logs, pushed = [], False
        for _ in range(STEPS):
            actions = torch.randn(env.num_envs, env.num_actions, generator=gen)
            obs, rew, dones, extras = env.step(actions)
            assert isinstance(rew, torch.Tensor) and rew.shape == (4,) and dones.dtype == torch.bool
            assert extras["time_outs"].dtype == torch.bool
            for state in (env.last_action, env.command, env.push_timer, env.reward_sum, env.terminated):
                assert isinstance(state, torch.Tensor)
            pushed |= bool((env.push_timer > 0).any())
            if "episode" in extras:
                logs.append(extras["episode"])
    finally:
        del env._reward, env._observations
    assert numpy_reads == {"read": 0, "state_finite": 0}
    assert checked["reward"] == STEPS and checked["obs"] >= STEPS
    assert pushed and len(logs) >= 2  # pushes and resets happened
    np_env = _env("mujoco")
    keys = {f"rew_{k}" for k in np_env.task.weights} | {"fall_rate"} | {f"term_{k}" for k in np_env.task.terminations}
    assert all(set(log) == keys and all(np.isfinite(list(log.values()))) for log in logs)
    np_env.engine.close()
    assert env.individual_rewards().shape == (2,)


def test_the_warp_env_resets_put_the_reset_state_on_the_device(device_env: SerlEnv) -> None:
    """After the auto-reset of a time-out the reset robots' device state is the episode's
    start: step counter 0, no last action, the push state cleared, the design's target height."""
    env = device_env
    env.seed(3)
    env.reset_all()
    with torch.inference_mode():  # as the learner steps it
        for _ in range(int(round(env.task.episode_length_s / env.dt))):
            _, _, dones, extras = env.step(torch.full((env.num_envs, env.num_actions), 0.1))
    assert bool(dones.all()) and bool(extras["time_outs"].all())
    assert int(env.episode_length_buf.max()) == 0 and float(env.last_action.abs().max()) == 0.0
    assert float(env.push_timer.max()) == 0.0
    want = env.engine.home_base_height - env._height_offset
    np.testing.assert_allclose(to_numpy(env._target_height), want, rtol=1e-6)
    env.set_population(DESIGNS[::-1])  # resets outside inference mode update the same arrays
    np.testing.assert_allclose(to_numpy(env._engine_params()["designs"]), np.repeat(DESIGNS[::-1], 2, axis=0),
                               rtol=1e-6)


def test_the_warp_envs_observation_noise_on_the_device_or_from_the_host_stream(warp_kernels) -> None:
    """Noise drawn on the device is a seeded torch stream of its own; `host_noise` gives the
    mujoco backend's numpy draws instead (what the backend parity compares under)."""
    for host_noise in (False, True):
        env = _env("warp", noise=True, host_noise=host_noise)
        try:
            hr = _host_readouts(env._read())
            clean = _Twin(env).sync()._observations(hr)["policy"].numpy()
            numpy_noise = _Twin(env, noise=True).sync()._observations(hr)["policy"].numpy()
            noisy = env.get_observations()["policy"]
            assert np.abs(noisy.numpy() - clean).max() > 1e-3  # noise is there
            assert np.allclose(noisy.numpy(), numpy_noise, rtol=RTOL, atol=ATOL) == host_noise
            env.seed(3)
            assert torch.equal(env.get_observations()["policy"], noisy)  # a seeded stream either way
        finally:
            env.engine.close()
