"""The SERL training environment over the batched engine, in rsl_rl's VecEnv contract.

Each environment carries one individual of the population (`envs_per_individual`
replicas each). Observation groups: `policy` (o_t, deployable), `privileged` (base linear
velocity v_t, then e_t = friction, added mass, motor strength, push state, and the design
L = (l_t, l_s)), `critic` (extra state for the value function only). Auto-reset on falls
and time-outs; per-episode reward terms in `extras["episode"]`. `EnvConfig.robot` picks the
robot (Wow Orin by default); what differs per robot follows tasks.robot_rules.

The MDP (observations, rewards, terminations, the gait clock, commands, episode sums and
the auto-reset bookkeeping) runs on the engine's arrays: numpy float64 on the mujoco
backend, torch float32 tensors on `EnvConfig.device` on the warp backend (the engine's
readouts stay there, wow_orin_policy.arrays picks the operations). What stays on the host
on both: the random draws of the events (randomisation, pushes, commands) and the resets,
which run C MuJoCo on the per-robot MjModels; docs/gpu.md names what crosses per step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from serl_codesign.tasks import robot_rules
from serl_codesign.tasks.base import RewardInputs, TaskConfig, compute_rewards
from serl_codesign.tasks.events import run_events
from serl_codesign.tasks.observations import (
    CRITIC_TERMS,
    PRIVILEGED_TERMS,
    PRIVILEGED_VEL_DIM,
    VELOCITY_SCALE,
    ObservationInputs,
    observation_group,
)
from serl_codesign.tasks.terminations import TerminationInputs, any_terminated, compute_terminations
from wow_orin_description import load_robot, registry
from wow_orin_policy import observation as obs_lib
from wow_orin_policy.arrays import NUMPY, Array, Ops, to_numpy, torch_ops
from wow_orin_sim.backends import make_engine
from wow_orin_sim.config import EngineConfig, PushConfig, RandomizationConfig, check_backend
from wow_orin_sim.engine import BatchedEngine, Readouts

__all__ = ["PRIVILEGED_VEL_DIM", "VELOCITY_SCALE", "EnvConfig", "SerlEnv"]

PUSH_MODES = ("shared", "per_replica", "per_robot")
# The engine's host-side per-robot values the observations read (randomisation draws, the
# last push, the designs) and the action's offset (the default pose).
ENGINE_PARAMS = ("friction", "added_mass", "motor_strength", "last_push", "designs", "default_pose")
COMMAND_MODES = ("shared", "per_robot")


@dataclass(frozen=True)
class EnvConfig:
    num_envs: int
    envs_per_individual: int = 1
    physics_dt: float = field(default_factory=lambda: load_robot().timing.physics_dt_s)
    control_dt: float = field(default_factory=lambda: load_robot().timing.control_dt_s)
    n_threads: int = 0
    randomization: RandomizationConfig = RandomizationConfig(enabled=True)
    observation: obs_lib.ObservationConfig = obs_lib.ObservationConfig()
    observation_noise: bool = True
    # shared: one push for all robots per interval, the GA's fair rule (phase 1).
    # per_replica: replica k of every design gets push k (still fair between designs; the
    # sweep: a cell's replicas see different pushes). per_robot: each robot its own (phase 2,
    # the design fixed: a rollout sees hundreds of different pushes instead of one).
    pushes: str = "shared"
    robot: str = registry.DEFAULT  # wow_orin_description.registry.ROBOTS
    # shared: one command draw per replica index, the same for every individual (fair
    # rules). per_robot: each robot its own draw (a fixed design: the deployment teacher).
    commands: str = "shared"
    # The engine (wow_orin_sim.config.BACKENDS): C MuJoCo on CPU threads, or MuJoCo Warp on
    # `device` (cpu or cuda; the observations, rewards and the learner then live there too).
    backend: str = "mujoco"
    device: str = "cpu"
    # warp: draw the observation noise on the host from the mujoco backend's numpy stream and
    # upload it each step, instead of on the device (its own stream): to compare the two
    # backends under the same noise (serl_codesign.backend_parity).
    host_noise: bool = False

    def __post_init__(self) -> None:
        registry.check_name(self.robot)
        check_backend(self.backend, self.device)
        if self.num_envs % self.envs_per_individual:
            raise ValueError("num_envs must be a multiple of envs_per_individual")
        if self.pushes not in PUSH_MODES:
            raise ValueError(f"pushes must be one of {PUSH_MODES}, got {self.pushes!r}")
        if self.commands not in COMMAND_MODES:
            raise ValueError(f"commands must be one of {COMMAND_MODES}, got {self.commands!r}")


class DeviceEngine(Protocol):
    """What the env calls on the warp backend's engine (wow_orin_sim.warp_engine.WarpEngine)."""

    def advance(self, targets: torch.Tensor) -> None: ...

    def read_tensors(self) -> dict[str, torch.Tensor]: ...

    def state_finite_tensor(self) -> torch.Tensor: ...


class SerlEnv(VecEnv):
    """Batched locomotion of one robot kind (Wow Orin by default) for PPO (teacher) and
    distillation (student): rsl_rl's VecEnv over the batched engine (EnvConfig.backend). The
    MDP's arrays below are numpy (mujoco backend) or tensors on `EnvConfig.device` (warp);
    `wow_orin_policy.arrays.to_numpy` gives either as a host numpy array."""

    cfg: EnvConfig
    task: TaskConfig
    engine: BatchedEngine
    num_envs: int
    num_actions: int
    max_episode_length: int
    episode_length_buf: torch.Tensor
    device: str
    dt: float
    last_action: Array  # (N, nu) the previous step's clipped actions
    command: Array  # (N, 3) vx, vy, yaw rate
    push_timer: Array  # (N,) s left of the push state's window
    reward_sum: Array  # (N,) float64, accumulated reward since `begin_fitness` (GA fitness)
    terminated: Array  # (N,) bool, the last step's falls
    global_step: int
    fixed_command: np.ndarray | None

    def __init__(self, cfg: EnvConfig, task: TaskConfig, designs: np.ndarray, seed: int = 0) -> None:
        spec = registry.load_robot(cfg.robot)
        cfg = dataclasses.replace(cfg, observation=robot_rules.observation_for(cfg.observation, spec))
        self.cfg = cfg
        task = robot_rules.task_for(task, spec)
        self.task = task
        self.num_envs = cfg.num_envs
        self.device = cfg.device
        n = self.num_envs
        # First push half an interval in, so that short chunks of PPO iterations see pushes too.
        pushes_on = "push_robots" in task.events
        push = PushConfig(interval_s=task.push_interval_s if pushes_on else 0.0,
                          max_velocity_mps=task.push_max_velocity_mps,
                          shared=cfg.pushes != "per_robot", first_s=task.push_interval_s / 2,
                          streams=cfg.envs_per_individual if cfg.pushes == "per_replica" else 1)
        self.engine = make_engine(
            self._expand(designs),
            EngineConfig(physics_dt=cfg.physics_dt, control_dt=cfg.control_dt, n_threads=cfg.n_threads,
                         randomization=cfg.randomization, push=push, backend=cfg.backend, device=cfg.device),
            seed=seed, robot=spec,
        )
        self.num_actions = self.engine.nu
        self._on_device = cfg.backend == "warp"
        self._xp: Ops = torch_ops(cfg.device) if self._on_device else NUMPY
        xp = self._xp
        self._params: dict[str, Array] | None = None  # device copies of ENGINE_PARAMS (warp)
        self.dt = cfg.control_dt
        self.max_episode_length = int(round(task.episode_length_s / self.dt))
        self._weight_n = 9.81 * spec.nominal_mass_kg  # the critic's foot-force scale: the robot's weight
        self._height_offset = robot_rules.target_height_offset(spec)
        self._torque_unit = robot_rules.torque_unit(spec)
        self._lower = xp.asarray(np.array([j.lower for j in spec.joints]))
        self._upper = xp.asarray(np.array([j.upper for j in spec.joints]))
        hips = [i for i, j in enumerate(spec.joints) if j.kind in ("hip_roll", "hip_yaw")]
        self._hip_idx = xp.asarray(np.array(hips))
        self.seed(seed)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=cfg.device if self._on_device else None)
        self.last_action = xp.zeros((n, self.num_actions))
        self.command = xp.zeros((n, 3))
        self.push_timer = xp.zeros(n)
        self.reward_sum = xp.zeros(n, dtype=xp.float64)
        self.terminated = xp.zeros(n, dtype=xp.bool_)
        self._episode_sums: dict[str, Array] = {k: xp.zeros(n, dtype=xp.float64) for k in task.weights}
        self._target_height = xp.zeros(n)
        self.global_step = 0
        self.fixed_command: np.ndarray | None = None
        self.reset_all()

    # -- population ------------------------------------------------------------------------
    def _expand(self, designs: np.ndarray) -> np.ndarray:
        designs = np.asarray(designs, dtype=np.float64).reshape(-1, 2)
        return np.repeat(designs, self.cfg.envs_per_individual, axis=0)

    @property
    def designs(self) -> np.ndarray:
        return self.engine.designs

    def set_population(self, designs: np.ndarray) -> None:
        """Give each individual's environments its design (geometry, mass, inertia) and reset."""
        self.engine.set_designs(self._expand(designs))
        self.reset_all()

    def seed(self, seed: int) -> None:
        """Re-seed every random stream (commands, noise, DR, pushes): the GA restarts each
        evolution iteration from a seed so a resumed run equals an uninterrupted one."""
        self._cmd_rng = np.random.default_rng([seed, 10])
        self._noise_rng: np.random.Generator | torch.Generator = np.random.default_rng([seed, 11])
        if self._on_device and not self.cfg.host_noise:  # drawn where the observations are
            state = int(np.random.SeedSequence([seed, 11]).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
            self._noise_rng = torch.Generator(device=self.cfg.device).manual_seed(state)
        self.engine.seed(seed)

    def reset_all(self) -> None:
        ids = np.arange(self.num_envs)
        run_events(self.task.events, "reset", self, ids)
        self._reset(ids)
        self.global_step = 0
        run_events(self.task.events, "interval", self, ids)
        self.reward_sum[:] = 0.0
        for v in self._episode_sums.values():
            v[:] = 0.0

    def begin_fitness(self) -> None:
        self.reward_sum[:] = 0.0

    def individual_rewards(self) -> np.ndarray:
        """Accumulated reward per individual (mean over its replicas)."""
        return to_numpy(self.reward_sum).reshape(-1, self.cfg.envs_per_individual).mean(axis=1)

    # -- commands --------------------------------------------------------------------------
    def resample_commands(self) -> None:
        """One draw per replica index, shared by every individual (fair rules), or one per
        robot (`EnvConfig.commands` per_robot)."""
        c = self.task.commands
        per_robot = self.cfg.commands == "per_robot"
        r = self.num_envs if per_robot else self.cfg.envs_per_individual
        u = self._cmd_rng.uniform
        cmd = np.stack([u(*c.vx, r), u(*c.vy, r), u(*c.yaw_rate, r)], axis=1)
        cmd[u(0, 1, r) < c.standing_prob] = 0.0
        if c.axis_zero_prob > 0.0:
            cmd[u(0, 1, (r, 3)) < c.axis_zero_prob] = 0.0
        if self.fixed_command is not None:
            cmd[:] = self.fixed_command
        self.command[:] = self._xp.asarray(cmd if per_robot else np.tile(cmd, (self.num_envs // r, 1)))

    def fix_command(self, command: np.ndarray | None) -> None:
        """Hold every env at this command, no resampling (evaluation); None resumes sampling."""
        self.fixed_command = None if command is None else np.asarray(command, dtype=np.float64)
        if command is None:
            self.resample_commands()
        else:
            self.command[:] = self._xp.asarray(np.broadcast_to(np.asarray(command, dtype=np.float64),
                                                               tuple(self.command.shape)))

    # -- the MDP's arrays ------------------------------------------------------------------
    def _engine_params(self) -> dict[str, Array]:
        """ENGINE_PARAMS as the MDP's arrays: the engine's own numpy arrays, or device copies
        made again only when they can have changed (a reset, a new population, a push)."""
        e = self.engine
        if not self._on_device:
            return {k: getattr(e, k) for k in ENGINE_PARAMS}
        if self._params is None or e.push_active.any():
            self._params = {k: self._xp.asarray(getattr(e, k)) for k in ENGINE_PARAMS}
        return self._params

    def _device_engine(self) -> DeviceEngine:
        return cast(DeviceEngine, self.engine)

    def _read(self) -> Readouts:
        """The readouts: numpy from the engine, or (warp) its device tensors under the same names."""
        if not self._on_device:
            return self.engine.read()
        return Readouts(**cast(dict[str, Any], self._device_engine().read_tensors()))

    def _finite(self) -> Array:
        return self._device_engine().state_finite_tensor() if self._on_device else self.engine.state_finite()

    def _steps(self) -> Array:
        """Control steps into each episode (episode_length_buf) as the MDP's array. On the
        device as float64, so that the gait clock (and the stance flags at a phase boundary)
        come out the same as numpy's (a float32 phase flips stance at exact boundaries)."""
        return self.episode_length_buf.double() if self._on_device else self.episode_length_buf.numpy()

    def _tensor(self, x: Array) -> torch.Tensor:
        """An MDP array as the tensor handed to the learner (a device tensor is passed as is)."""
        return x if isinstance(x, torch.Tensor) else torch.from_numpy(x).to(self.device)

    # -- rsl_rl contract -------------------------------------------------------------------
    def _reset(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        self.engine.reset(ids)
        ix = self._xp.index(ids)
        self.last_action[ix] = 0.0
        self.push_timer[ix] = 0.0
        self.episode_length_buf[torch.as_tensor(ids, device=self.episode_length_buf.device)] = 0
        self._target_height[ix] = self._xp.asarray(self.engine.home_base_height[ids] - self._height_offset)
        self._params = None

    def _phase(self) -> Array:
        t = self._steps() * self.dt
        return (t / self.cfg.observation.gait_period_s) % 1.0

    def get_observations(self) -> TensorDict:
        return self._observations(self._read())

    def _observations(self, r: Readouts) -> TensorDict:
        p = self._engine_params()
        noise = self._noise_rng if self.cfg.observation_noise else None
        policy = obs_lib.from_readouts(self.cfg.observation, r, self.command, p["default_pose"],
                                       self.last_action, self._phase(), noise)
        inputs = ObservationInputs(
            base_lin_vel_body=r.base_lin_vel_body, base_height=r.base_pos[:, 2], target_height=self._target_height,
            friction=p["friction"], added_mass=p["added_mass"], motor_strength=p["motor_strength"],
            last_push=p["last_push"], push_active=self.push_timer > 0, designs=p["designs"], foot_force=r.foot_force,
            foot_z=r.foot_pos[:, :, 2], weight_n=self._weight_n)
        return TensorDict({
            "policy": self._tensor(policy),
            "privileged": self._tensor(observation_group(PRIVILEGED_TERMS, self.task.privileged, inputs)),
            "critic": self._tensor(observation_group(CRITIC_TERMS, self.task.critic, inputs)),
        }, batch_size=[self.num_envs], device=self.device)

    def targets(self, actions: np.ndarray) -> np.ndarray:
        a = np.clip(actions, -self.task.action_clip, self.task.action_clip)
        return self.engine.default_pose + self.task.action_scale * a

    def _actions(self, actions: torch.Tensor) -> Array:
        """The policy's actions as a fresh array (it becomes `last_action`): NaN -> 0, clipped,
        in place. numpy float64 (one copy from the tensor, no temporaries), or a float32 tensor
        on the device."""
        clip = self.task.action_clip
        if self._on_device:
            a_t = torch.nan_to_num(actions.detach().to(device=self.device, dtype=torch.float32), nan=0.0)
            return a_t.clamp_(-clip, clip)
        a = np.array(actions.detach().cpu().numpy(), dtype=np.float64)
        np.nan_to_num(a, copy=False, nan=0.0)
        return np.clip(a, -clip, clip, out=a)

    def _advance(self, targets: Array) -> Readouts:
        """One control period: the readouts after it (numpy, or device tensors on warp)."""
        if not self._on_device:
            return self.engine.step(targets)
        self._device_engine().advance(targets)
        return self._read()

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        a = self._actions(actions)
        targets = self.task.action_scale * a
        targets += self._engine_params()["default_pose"]  # = targets(a), `a` already clipped
        r = self._advance(targets)
        self.global_step += 1
        self.episode_length_buf += 1
        all_ids = np.arange(self.num_envs)
        run_events(self.task.events, "step", self, all_ids)
        if self.global_step % max(1, round(self.task.commands.resample_s / self.dt)) == 0:
            run_events(self.task.events, "interval", self, all_ids)

        ends = compute_terminations(self.task.terminations, TerminationInputs(
            finite=self._finite(), base_height=r.base_pos[:, 2],
            standing_height=self._target_height + self._height_offset, gravity=r.projected_gravity,
            height_ratio=self.task.termination_height_ratio, gravity_z=self.task.termination_gravity_z))
        terminated = any_terminated(ends, self.num_envs, like=r.base_pos)
        time_outs = self._steps() >= self.max_episode_length
        reward = self._reward(r, a, terminated)
        # Copied into the env's own arrays, not rebound: tensors made under the learner's
        # inference mode could not be updated in place after it (resets outside it).
        self.last_action[:] = a

        dones = terminated | time_outs
        extras: dict[str, Any] = {"time_outs": self._tensor(time_outs & ~terminated).to(self.device)}
        done_ids = np.flatnonzero(to_numpy(dones))  # the host's one look per step (which robots reset)
        if len(done_ids):
            extras["episode"] = self._episode_log(done_ids, terminated, ends)
            ix = self._xp.index(done_ids)
            for v in self._episode_sums.values():
                v[ix] = 0.0
            run_events(self.task.events, "reset", self, done_ids)
            self._reset(done_ids)
        self.terminated[:] = terminated
        obs = self._observations(self._read() if len(done_ids) else r)
        xp = self._xp
        return (obs, self._tensor(xp.astype(reward, xp.float32)).to(self.device),
                self._tensor(dones).to(self.device), extras)

    def _episode_log(self, done_ids: np.ndarray, terminated: Array, ends: dict[str, Array]) -> dict[str, float]:
        """Means over the episodes that ended: each reward term's sum, the fall rate and each
        termination term's rate (on the device: one transfer for all of them)."""
        names = [f"rew_{k}" for k in self._episode_sums] + ["fall_rate"] + [f"term_{k}" for k in ends]
        columns = [*self._episode_sums.values(), terminated, *ends.values()]
        if not self._on_device:
            return {k: float(np.mean(v[done_ids])) for k, v in zip(names, columns, strict=True)}
        ix = self._xp.index(done_ids)
        means = torch.stack([v[ix].to(torch.float64) for v in columns]).mean(dim=1)
        return dict(zip(names, means.tolist(), strict=True))

    def _reward(self, r: Readouts, a: Array, terminated: Array) -> Array:
        """This step's reward (the task's weighted terms, summed in order), added to the episode
        sums and the GA's fitness sum."""
        xp = self._xp
        phase = self._phase()
        stance = xp.stack([phase < self.task.stance_fraction,
                           ((phase + 0.5) % 1.0) < self.task.stance_fraction], axis=1)
        inputs = RewardInputs(
            command=self.command, lin_vel_body=r.base_lin_vel_body, ang_vel_body=r.base_ang_vel_body,
            gravity=r.projected_gravity, base_height=r.base_pos[:, 2], target_height=self._target_height,
            joint_pos=r.joint_pos, joint_vel=r.joint_vel,
            joint_torque=r.joint_torque if self._torque_unit == 1.0 else r.joint_torque / self._torque_unit,
            joint_power=r.joint_power, action=a, last_action=self.last_action,
            lower=self._lower, upper=self._upper, foot_z=r.foot_pos[:, :, 2], foot_force=r.foot_force,
            foot_speed_xy=xp.norm(r.foot_vel[:, :, :2], axis=2), stance=stance,
            terminated=terminated, hip_idx=self._hip_idx, sigma=self.task.tracking_sigma,
            swing_height=self.task.swing_height_m,
        )
        terms = compute_rewards(self.task.weights, inputs, self.dt)
        reward = xp.zeros(self.num_envs)
        for k, v in terms.items():  # term by term, in order: the same sum as np.sum over the stack
            reward += v
            self._episode_sums[k] += v
        if self.task.only_positive_rewards:
            xp.maximum_(reward, 0.0)
        xp.nan_to_zero_(reward)
        self.reward_sum += reward
        return reward
