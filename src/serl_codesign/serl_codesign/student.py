"""The student for rsl_rl's distillation: o_t (and, with `estimator_memory`, y_{t-1}) ->
velocity estimator -> v̂_t; GRU over (o_t, v̂_t) -> y_t; MLP head -> action. Same layers as
wow_orin_policy's DeployableStudent, into which `to_deployable()` copies them for the bundle."""

from __future__ import annotations

import copy

import torch
from rsl_rl.models import RNNModel
from rsl_rl.modules import RNN
from tensordict import TensorDict
from wow_orin_policy.networks import VELOCITY_DIM, DeployableStudent, estimator_input_dim, mlp


class StudentModel(RNNModel):
    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 estimator_dims: tuple[int, ...] | list[int] = (64, 32), rnn_type: str = "gru",
                 rnn_hidden_dim: int = 64, rnn_num_layers: int = 1, estimator_memory: bool = False,
                 **kwargs) -> None:
        if obs_groups[obs_set] != ["policy"]:
            raise ValueError(f"the deployable student sees only ['policy'], got {obs_groups[obs_set]}")
        super().__init__(obs, obs_groups, obs_set, output_dim, rnn_type=rnn_type, rnn_hidden_dim=rnn_hidden_dim,
                         rnn_num_layers=rnn_num_layers, **kwargs)
        self.estimator_dims = list(estimator_dims)
        self.estimator_memory = estimator_memory
        self.estimator = mlp([estimator_input_dim(self.obs_dim, rnn_hidden_dim, estimator_memory),
                              *self.estimator_dims, VELOCITY_DIM])
        self.rnn = RNN(self.obs_dim + VELOCITY_DIM, rnn_hidden_dim, rnn_num_layers, rnn_type)
        self.velocity_estimate: torch.Tensor | None = None

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        o = obs["policy"]
        if self.estimator_memory:
            if masks is not None:
                raise NotImplementedError("estimator_memory runs step by step (distillation), not in batch mode")
            h = self.rnn.hidden_state
            y_prev = o.new_zeros(o.shape[0], self.rnn.rnn.hidden_size) if h is None else h[-1]
            v = self.estimator(torch.cat([o, y_prev], dim=-1))
        else:
            v = self.estimator(o)
        self.velocity_estimate = v  # read by EstimatorDistillation's loss
        return self.rnn(torch.cat([o, v], dim=-1), masks, hidden_state).squeeze(0)

    def to_deployable(self, velocity_scale: float) -> DeployableStudent:
        """A batch-1 DeployableStudent carrying copies of these weights."""
        dep = DeployableStudent(self.obs_dim, self.estimator_dims, self.rnn.rnn.hidden_size, [],
                                velocity_scale=velocity_scale, estimator_memory=self.estimator_memory)
        dep.estimator = copy.deepcopy(self.estimator).cpu()
        dep.rnn = copy.deepcopy(self.rnn.rnn).cpu()
        dep.head = copy.deepcopy(self.mlp).cpu()
        return dep.eval()
