"""The deployable student: velocity estimator + GRU + MLP head, one TorchScript module.

Training (serl_codesign's rsl_rl student model) and deployment (student.pt in a bundle)
share this definition. At batch 1 the module keeps its GRU hidden state (and the estimator's
frame history) as buffers: `forward(o_t) -> [action (9), v̂_t (3)]`, `reset()` zeroes them.
"""

from __future__ import annotations

import torch
from torch import nn

ACTION_DIM = 9
VELOCITY_DIM = 3


def mlp(sizes: list[int], activation: type[nn.Module] = nn.ELU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


def estimator_input_dim(obs_dim: int, rnn_hidden_dim: int, estimator_memory: bool,
                        estimator_history: int = 1) -> int:
    """Width of the estimator's input, in this order: o_t; y_{t-1} with `estimator_memory`;
    the `estimator_history - 1` frames before o_t, newest first. (New inputs go last, so a
    warm start from a narrower estimator only appends zero-weight columns.)"""
    if estimator_history < 1:
        raise ValueError(f"estimator_history must be >= 1 frame, got {estimator_history}")
    return obs_dim * estimator_history + (rnn_hidden_dim if estimator_memory else 0)


class DeployableStudent(nn.Module):
    """o_t -> estimator -> v̂_t; GRU over (o_t, v̂_t) -> y_t; head(y_t) -> action.

    Velocity is not observable from one proprioceptive frame, but it is from its history:
    with `estimator_memory` the estimator also sees the GRU's previous state y_{t-1}, and with
    `estimator_history` = k > 1 the k - 1 frames before o_t as well (joint positions, nearly
    noise-free, differenced over a few steps give the leg velocities that the ±1.5 rad/s
    noise on measured joint velocities hides)."""

    def __init__(self, obs_dim: int, estimator_dims: list[int], rnn_hidden_dim: int, head_dims: list[int],
                 velocity_scale: float = 2.0, estimator_memory: bool = False, estimator_history: int = 1):
        super().__init__()
        self.obs_dim = obs_dim
        self.velocity_scale = velocity_scale  # the estimator predicts v × scale (as in privileged obs)
        self.estimator_memory = estimator_memory
        self.estimator_history = estimator_history
        self.estimator = mlp([estimator_input_dim(obs_dim, rnn_hidden_dim, estimator_memory, estimator_history),
                              *estimator_dims, VELOCITY_DIM])
        self.rnn = nn.GRU(obs_dim + VELOCITY_DIM, rnn_hidden_dim, num_layers=1)
        self.head = mlp([rnn_hidden_dim, *head_dims, ACTION_DIM])
        self.register_buffer("hidden_state", torch.zeros(1, 1, rnn_hidden_dim))
        self.register_buffer("obs_history", torch.zeros(1, obs_dim * (estimator_history - 1)))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        parts = [obs]
        if self.estimator_memory:
            parts.append(self.hidden_state[-1])
        if self.estimator_history > 1:
            parts.append(self.obs_history)
        v = self.estimator(torch.cat(parts, dim=-1))
        if self.estimator_history > 1:  # shift in o_t, drop the oldest frame
            keep = self.obs_history.shape[1] - self.obs_dim
            self.obs_history[:] = torch.cat([obs, self.obs_history[:, :keep]], dim=-1)
        y, h = self.rnn(torch.cat([obs, v], dim=-1).unsqueeze(0), self.hidden_state)
        self.hidden_state[:] = h
        action = self.head(y.squeeze(0))
        return torch.cat([action, v / self.velocity_scale], dim=-1)

    @torch.jit.export
    def reset(self) -> None:
        self.hidden_state.zero_()
        self.obs_history.zero_()


def export_student(student: DeployableStudent, path: str) -> None:
    """Write the TorchScript student (batch 1, CPU, eval mode)."""
    scripted = torch.jit.script(student.cpu().eval())
    scripted.save(path)
