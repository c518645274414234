"""The SERL training environment over the batched engine, in rsl_rl's VecEnv contract.

Each environment carries one individual of the population (`envs_per_individual`
replicas each). Observation groups: `policy` (o_t, deployable), `privileged` (base linear
velocity v_t, then e_t = friction, added mass, motor strength, push state, and the design
L = (l_t, l_s)), `critic` (extra state for the value function only). Auto-reset on falls
and time-outs; per-episode reward terms in `extras["episode"]`. `EnvConfig.robot` picks the
robot (Wow Orin by default); what differs per robot follows tasks.robot_rules.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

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
from wow_orin_sim.backends import make_engine
from wow_orin_sim.config import EngineConfig, PushConfig, RandomizationConfig, check_backend
from wow_orin_sim.engine import BatchedEngine, Readouts

__all__ = ["PRIVILEGED_VEL_DIM", "VELOCITY_SCALE", "EnvConfig", "SerlEnv"]

PUSH_MODES = ("shared", "per_replica", "per_robot")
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

    def __post_init__(self) -> None:
        registry.check_name(self.robot)
        check_backend(self.backend, self.device)
        if self.num_envs % self.envs_per_individual:
            raise ValueError("num_envs must be a multiple of envs_per_individual")
        if self.pushes not in PUSH_MODES:
            raise ValueError(f"pushes must be one of {PUSH_MODES}, got {self.pushes!r}")
        if self.commands not in COMMAND_MODES:
            raise ValueError(f"commands must be one of {COMMAND_MODES}, got {self.commands!r}")


class SerlEnv(VecEnv):
    """Batched locomotion of one robot kind (Wow Orin by default) for PPO (teacher) and
    distillation (student): rsl_rl's VecEnv over the batched engine (EnvConfig.backend). The
    MDP terms run on the CPU; the tensors it hands the learner are on `EnvConfig.device`."""

    cfg: EnvConfig
    task: TaskConfig
    engine: BatchedEngine
    num_envs: int
    num_actions: int
    max_episode_length: int
    episode_length_buf: torch.Tensor
    device: str
    dt: float
    last_action: np.ndarray  # (N, nu) the previous step's clipped actions
    command: np.ndarray  # (N, 3) vx, vy, yaw rate
    push_timer: np.ndarray  # (N,) s left of the push state's window
    reward_sum: np.ndarray  # (N,) accumulated reward since `begin_fitness` (GA fitness)
    terminated: np.ndarray  # (N,) bool, the last step's falls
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
        self.dt = cfg.control_dt
        self.max_episode_length = int(round(task.episode_length_s / self.dt))
        self._weight_n = 9.81 * spec.nominal_mass_kg  # the critic's foot-force scale: the robot's weight
        self._height_offset = robot_rules.target_height_offset(spec)
        self._torque_unit = robot_rules.torque_unit(spec)
        self._lower = np.array([j.lower for j in spec.joints])
        self._upper = np.array([j.upper for j in spec.joints])
        self._hip_idx = np.array([i for i, j in enumerate(spec.joints) if j.kind in ("hip_roll", "hip_yaw")])
        self.seed(seed)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.last_action = np.zeros((n, self.num_actions))
        self.command = np.zeros((n, 3))
        self.push_timer = np.zeros(n)
        self.reward_sum = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self._episode_sums: dict[str, np.ndarray] = {k: np.zeros(n) for k in task.weights}
        self._target_height = np.zeros(n)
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
        self._noise_rng = np.random.default_rng([seed, 11])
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
        return self.reward_sum.reshape(-1, self.cfg.envs_per_individual).mean(axis=1)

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
        self.command[:] = cmd if per_robot else np.tile(cmd, (self.num_envs // r, 1))

    def fix_command(self, command: np.ndarray | None) -> None:
        """Hold every env at this command, no resampling (evaluation); None resumes sampling."""
        self.fixed_command = None if command is None else np.asarray(command, dtype=np.float64)
        if command is None:
            self.resample_commands()
        else:
            self.command[:] = np.broadcast_to(np.asarray(command, dtype=np.float64), self.command.shape)

    # -- rsl_rl contract -------------------------------------------------------------------
    def _reset(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        self.engine.reset(ids)
        self.last_action[ids] = 0.0
        self.push_timer[ids] = 0.0
        self.episode_length_buf[torch.as_tensor(ids)] = 0
        self._target_height[ids] = self.engine.home_base_height[ids] - self._height_offset

    def _phase(self) -> np.ndarray:
        t = self.episode_length_buf.numpy() * self.dt
        return (t / self.cfg.observation.gait_period_s) % 1.0

    def get_observations(self) -> TensorDict:
        r = self.engine.read()
        e = self.engine
        noise = self._noise_rng if self.cfg.observation_noise else None
        policy = obs_lib.from_readouts(self.cfg.observation, r, self.command, e.default_pose,
                                       self.last_action, self._phase(), noise)
        inputs = ObservationInputs(
            base_lin_vel_body=r.base_lin_vel_body, base_height=r.base_pos[:, 2], target_height=self._target_height,
            friction=e.friction, added_mass=e.added_mass, motor_strength=e.motor_strength, last_push=e.last_push,
            push_active=self.push_timer > 0, designs=e.designs, foot_force=r.foot_force, foot_z=r.foot_pos[:, :, 2],
            weight_n=self._weight_n)
        return TensorDict({
            "policy": torch.from_numpy(policy),
            "privileged": torch.from_numpy(observation_group(PRIVILEGED_TERMS, self.task.privileged, inputs)),
            "critic": torch.from_numpy(observation_group(CRITIC_TERMS, self.task.critic, inputs)),
        }, batch_size=[self.num_envs], device=self.device)

    def targets(self, actions: np.ndarray) -> np.ndarray:
        a = np.clip(actions, -self.task.action_clip, self.task.action_clip)
        return self.engine.default_pose + self.task.action_scale * a

    def _actions(self, actions: torch.Tensor) -> np.ndarray:
        """The policy's actions as a fresh float64 array (it becomes `last_action`): NaN -> 0,
        clipped, in place (one copy from the tensor, no temporaries)."""
        a = np.array(actions.detach().cpu().numpy(), dtype=np.float64)
        np.nan_to_num(a, copy=False, nan=0.0)
        return np.clip(a, -self.task.action_clip, self.task.action_clip, out=a)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        a = self._actions(actions)
        targets = self.task.action_scale * a
        targets += self.engine.default_pose  # = targets(a), `a` already clipped
        r = self.engine.step(targets)
        self.global_step += 1
        self.episode_length_buf += 1
        all_ids = np.arange(self.num_envs)
        run_events(self.task.events, "step", self, all_ids)
        if self.global_step % max(1, round(self.task.commands.resample_s / self.dt)) == 0:
            run_events(self.task.events, "interval", self, all_ids)

        ends = compute_terminations(self.task.terminations, TerminationInputs(
            finite=self.engine.state_finite(), base_height=r.base_pos[:, 2],
            standing_height=self._target_height + self._height_offset, gravity=r.projected_gravity,
            height_ratio=self.task.termination_height_ratio, gravity_z=self.task.termination_gravity_z))
        terminated = any_terminated(ends, self.num_envs)
        time_outs = self.episode_length_buf.numpy() >= self.max_episode_length
        reward = self._reward(r, a, terminated)
        self.last_action = a

        dones = terminated | time_outs
        extras: dict[str, Any] = {"time_outs": torch.from_numpy(time_outs & ~terminated).to(self.device)}
        done_ids = np.flatnonzero(dones)
        if len(done_ids):
            ep = {f"rew_{k}": float(np.mean(v[done_ids])) for k, v in self._episode_sums.items()}
            ep["fall_rate"] = float(np.mean(terminated[done_ids]))
            ep |= {f"term_{k}": float(np.mean(v[done_ids])) for k, v in ends.items()}
            extras["episode"] = ep
            for v in self._episode_sums.values():
                v[done_ids] = 0.0
            run_events(self.task.events, "reset", self, done_ids)
            self._reset(done_ids)
        self.terminated = terminated
        obs = self.get_observations()
        return (obs, torch.from_numpy(reward.astype(np.float32)).to(self.device),
                torch.from_numpy(dones).to(self.device), extras)

    def _reward(self, r: Readouts, a: np.ndarray, terminated: np.ndarray) -> np.ndarray:
        """This step's reward (the task's weighted terms, summed in order), added to the episode
        sums and the GA's fitness sum."""
        phase = self._phase()
        stance = np.stack([phase < self.task.stance_fraction,
                           ((phase + 0.5) % 1.0) < self.task.stance_fraction], axis=1)
        inputs = RewardInputs(
            command=self.command, lin_vel_body=r.base_lin_vel_body, ang_vel_body=r.base_ang_vel_body,
            gravity=r.projected_gravity, base_height=r.base_pos[:, 2], target_height=self._target_height,
            joint_pos=r.joint_pos, joint_vel=r.joint_vel,
            joint_torque=r.joint_torque if self._torque_unit == 1.0 else r.joint_torque / self._torque_unit,
            joint_power=r.joint_power, action=a, last_action=self.last_action,
            lower=self._lower, upper=self._upper, foot_z=r.foot_pos[:, :, 2], foot_force=r.foot_force,
            foot_speed_xy=np.linalg.norm(r.foot_vel[:, :, :2], axis=2), stance=stance,
            terminated=terminated, hip_idx=self._hip_idx, sigma=self.task.tracking_sigma,
            swing_height=self.task.swing_height_m,
        )
        terms = compute_rewards(self.task.weights, inputs, self.dt)
        reward = np.zeros(self.num_envs)
        for k, v in terms.items():  # term by term, in order: the same sum as np.sum over the stack
            reward += v
            self._episode_sums[k] += v
        if self.task.only_positive_rewards:
            np.maximum(reward, 0.0, out=reward)
        np.nan_to_num(reward, copy=False, nan=0.0)
        self.reward_sum += reward
        return reward
