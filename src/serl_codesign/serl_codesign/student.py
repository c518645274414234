"""The student for rsl_rl's distillation: o_t (and, with `estimator_memory`, y_{t-1}; with
`estimator_history` = k, the k - 1 frames before o_t) -> velocity estimator -> v̂_t;
GRU over (o_t, v̂_t) -> y_t; MLP head -> action. Same layers as wow_orin_policy's
DeployableStudent, into which `to_deployable()` copies them for the bundle."""

from __future__ import annotations

import torch
from rsl_rl.models import RNNModel
from rsl_rl.modules import RNN
from tensordict import TensorDict

from wow_orin_policy.networks import VELOCITY_DIM, DeployableStudent, estimator_input_dim, mlp


class StudentModel(RNNModel):
    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 estimator_dims: tuple[int, ...] | list[int] = (64, 32), rnn_type: str = "gru",
                 rnn_hidden_dim: int = 64, rnn_num_layers: int = 1, estimator_memory: bool = False,
                 estimator_history: int = 1, **kwargs) -> None:
        if obs_groups[obs_set] != ["policy"]:
            raise ValueError(f"the deployable student sees only ['policy'], got {obs_groups[obs_set]}")
        super().__init__(obs, obs_groups, obs_set, output_dim, rnn_type=rnn_type, rnn_hidden_dim=rnn_hidden_dim,
                         rnn_num_layers=rnn_num_layers, **kwargs)
        self.estimator_dims = list(estimator_dims)
        self.estimator_memory = estimator_memory
        self.estimator_history = estimator_history
        self.estimator = mlp([estimator_input_dim(self.obs_dim, rnn_hidden_dim, estimator_memory, estimator_history),
                              *self.estimator_dims, VELOCITY_DIM])
        self._frames: torch.Tensor | None = None  # (N, (k-1) * obs_dim): the frames before o_t, newest first
        self.rnn = RNN(self.obs_dim + VELOCITY_DIM, rnn_hidden_dim, rnn_num_layers, rnn_type)
        self.velocity_estimate: torch.Tensor | None = None

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        o = obs["policy"]
        if (self.estimator_memory or self.estimator_history > 1) and masks is not None:
            raise NotImplementedError("estimator memory / history run step by step (distillation), not in batch mode")
        parts = [o]
        if self.estimator_memory:
            h = self.rnn.hidden_state
            parts.append(o.new_zeros(o.shape[0], self.rnn.rnn.hidden_size) if h is None else h[-1])
        if self.estimator_history > 1:
            if self._frames is None or self._frames.shape[0] != o.shape[0]:
                self._frames = o.new_zeros(o.shape[0], self.obs_dim * (self.estimator_history - 1))
            parts.append(self._frames)
            self._frames = torch.cat([o, self._frames[:, :self._frames.shape[1] - self.obs_dim]], dim=-1).detach()
        v = self.estimator(torch.cat(parts, dim=-1))
        self.velocity_estimate = v  # read by EstimatorDistillation's loss
        return self.rnn(torch.cat([o, v], dim=-1), masks, hidden_state).squeeze(0)

    # The frame history is recurrent state like the GRU's: rsl_rl saves it at the start of a
    # rollout and restores it for each update epoch, and zeroes it where an episode ended.
    def reset(self, dones: torch.Tensor | None = None, hidden_state=None) -> None:
        if self.estimator_history == 1:
            return super().reset(dones, hidden_state)
        if dones is None:
            h, frames = hidden_state if hidden_state is not None else (None, None)
            self.rnn.reset(None, h)
            self._frames = None if frames is None else frames.clone()
            return
        self.rnn.reset(dones, hidden_state)
        if self._frames is not None:
            self._frames = self._frames * (dones.view(-1, 1) != 1)

    def get_hidden_state(self):
        if self.estimator_history == 1:
            return super().get_hidden_state()
        return self.rnn.hidden_state, self._frames

    def to_deployable(self, velocity_scale: float) -> DeployableStudent:
        """A batch-1 DeployableStudent carrying copies of these weights. It is built from its
        own layout (what the bundle records) and loaded strictly, so what deploys is exactly
        the network the runtime rebuilds from policy.yaml."""
        linears = [m for m in self.mlp if isinstance(m, torch.nn.Linear)]
        others = [m for m in self.mlp if not isinstance(m, torch.nn.Linear | torch.nn.ELU)]
        rnn = self.rnn.rnn
        if others or not isinstance(rnn, torch.nn.GRU) or rnn.num_layers != 1:
            raise ValueError("the deployable student is an ELU MLP head on a 1-layer GRU; this model differs")
        dep = DeployableStudent(self.obs_dim, self.estimator_dims, rnn.hidden_size,
                                [m.out_features for m in linears[:-1]], velocity_scale=velocity_scale,
                                estimator_memory=self.estimator_memory, estimator_history=self.estimator_history)
        dep.estimator.load_state_dict(self.estimator.state_dict())
        dep.rnn.load_state_dict(rnn.state_dict())
        dep.head.load_state_dict(self.mlp.state_dict())
        return dep.eval()
