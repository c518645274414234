"""The deployable student: velocity estimator + GRU + MLP head.

Training (serl_codesign's rsl_rl student model) and deployment share this definition. A
bundle stores only its weights (student.safetensors) and its layout (policy.yaml), never
code: the runtime builds this class from the layout and loads the tensors into it, so a
model file cannot run anything. At batch 1 the module keeps its GRU hidden state (and the
estimator's frame history) as buffers: `forward(o_t) -> [action (9), v̂_t (3)]`, `reset()`
zeroes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import nn

from wow_orin_policy.observation import NUM_JOINTS

ACTION_DIM = NUM_JOINTS  # one position-target offset per actuated joint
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

    __jit_unused_properties__ = ["layout"]  # still scriptable (serl_codesign's parity tests)
    if TYPE_CHECKING:  # the buffers' types for the checker; TorchScript cannot read string annotations
        hidden_state: torch.Tensor
        obs_history: torch.Tensor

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


    @property
    def layout(self) -> StudentLayout:
        """The sizes that rebuild this network (what policy.yaml records)."""
        linears = [m for m in self.head if isinstance(m, nn.Linear)]
        est = [m for m in self.estimator if isinstance(m, nn.Linear)]
        return StudentLayout(obs_dim=self.obs_dim, estimator_dims=tuple(m.out_features for m in est[:-1]),
                             rnn_hidden_dim=self.rnn.hidden_size, head_dims=tuple(m.out_features for m in linears[:-1]),
                             velocity_scale=float(self.velocity_scale), estimator_memory=bool(self.estimator_memory),
                             estimator_history=int(self.estimator_history))

    def weights(self) -> dict[str, torch.Tensor]:
        """The parameters (no recurrent-state buffers), contiguous float32 CPU copies."""
        return {k: v.detach().to("cpu", torch.float32).contiguous().clone() for k, v in self.named_parameters()}


MAX_WIDTH = 1024  # units per layer: bounds the memory a hostile layout can ask for
MAX_LAYERS = 6
MAX_HISTORY = 16
ACTIVATION = "elu"  # the only activation mlp() builds (rsl_rl's "elu")


@dataclass(frozen=True)
class StudentLayout:
    """Everything that determines the student's tensors: the runtime builds DeployableStudent
    from this and accepts a weights file only if its tensors have exactly these shapes."""

    obs_dim: int
    estimator_dims: tuple[int, ...]
    rnn_hidden_dim: int
    head_dims: tuple[int, ...]
    velocity_scale: float = 2.0
    estimator_memory: bool = False
    estimator_history: int = 1

    def __post_init__(self) -> None:
        def width(name: str, v) -> None:
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_WIDTH:
                raise ValueError(f"{name} must be an integer in [1, {MAX_WIDTH}]")

        width("obs_dim", self.obs_dim)
        width("rnn_hidden_dim", self.rnn_hidden_dim)
        for name in ("estimator_dims", "head_dims"):
            dims = getattr(self, name)
            if not isinstance(dims, tuple) or len(dims) > MAX_LAYERS:
                raise ValueError(f"{name} must be a list of at most {MAX_LAYERS} layer widths")
            for d in dims:
                width(name, d)
        v = self.velocity_scale
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and 0 < v <= 100):
            raise ValueError("velocity_scale must be a number in (0, 100]")
        if not isinstance(self.estimator_memory, bool):
            raise ValueError("estimator_memory must be true or false")
        h = self.estimator_history
        if isinstance(h, bool) or not isinstance(h, int) or not 1 <= h <= MAX_HISTORY:
            raise ValueError(f"estimator_history must be an integer in [1, {MAX_HISTORY}]")

    def to_dict(self) -> dict:
        return {"activation": ACTIVATION, "obs_dim": self.obs_dim, "estimator_dims": list(self.estimator_dims),
                "rnn_type": "gru", "rnn_hidden_dim": self.rnn_hidden_dim, "head_dims": list(self.head_dims),
                "velocity_scale": float(self.velocity_scale), "estimator_memory": self.estimator_memory,
                "estimator_history": self.estimator_history}

    @staticmethod
    def from_dict(d) -> StudentLayout:
        """Validated; a ValueError names the field, never echoes its value."""
        if not isinstance(d, dict):
            raise ValueError("must be a mapping")
        fixed = {"activation": ACTIVATION, "rnn_type": "gru"}
        keys = set(StudentLayout.__dataclass_fields__)
        unknown = [k for k in d if k not in keys and k not in fixed]
        if unknown:
            raise ValueError(f"{len(unknown)} unknown key(s), e.g. {str(unknown[0])[:40]!r}")
        for k, want in fixed.items():
            if d.get(k, want) != want:
                raise ValueError(f"{k} must be {want!r}")
        missing = [k for k in ("obs_dim", "estimator_dims", "rnn_hidden_dim", "head_dims") if k not in d]
        if missing:
            raise ValueError(f"{missing[0]} is missing")
        args = {k: d[k] for k in keys if k in d}
        for k in ("estimator_dims", "head_dims"):
            if not isinstance(args[k], list) or len(args[k]) > MAX_LAYERS:
                raise ValueError(f"{k} must be a list of at most {MAX_LAYERS} layer widths")
            args[k] = tuple(args[k])
        return StudentLayout(**args)

    def build(self) -> DeployableStudent:
        return DeployableStudent(self.obs_dim, list(self.estimator_dims), self.rnn_hidden_dim, list(self.head_dims),
                                 velocity_scale=float(self.velocity_scale), estimator_memory=self.estimator_memory,
                                 estimator_history=self.estimator_history)

    def shapes(self) -> dict[str, tuple[int, ...]]:
        """Name -> shape of every parameter the network has (what a weights file must hold)."""
        shapes: dict[str, tuple[int, ...]] = {}

        def linears(prefix: str, sizes: list[int]) -> None:
            for i in range(len(sizes) - 1):  # mlp(): Linear at 0, 2, 4, ... with activations between
                shapes[f"{prefix}.{2 * i}.weight"] = (sizes[i + 1], sizes[i])
                shapes[f"{prefix}.{2 * i}.bias"] = (sizes[i + 1],)

        est_in = estimator_input_dim(self.obs_dim, self.rnn_hidden_dim, self.estimator_memory, self.estimator_history)
        linears("estimator", [est_in, *self.estimator_dims, VELOCITY_DIM])
        h, x = self.rnn_hidden_dim, self.obs_dim + VELOCITY_DIM
        shapes.update({"rnn.weight_ih_l0": (3 * h, x), "rnn.weight_hh_l0": (3 * h, h),
                       "rnn.bias_ih_l0": (3 * h,), "rnn.bias_hh_l0": (3 * h,)})
        linears("head", [h, *self.head_dims, ACTION_DIM])
        return shapes

    def num_parameters(self) -> int:
        return sum(math.prod(s) for s in self.shapes().values())


def student_from_weights(layout: StudentLayout, tensors: dict[str, torch.Tensor]) -> DeployableStudent:
    """DeployableStudent of `layout` carrying `tensors` (names and shapes exactly as
    `layout.shapes()`, float32, finite); a ValueError says what differs, without values."""
    want = layout.shapes()
    missing = [k for k in want if k not in tensors]
    if missing:
        raise ValueError(f"lacks tensor {missing[0]!r} of the layout ({len(missing)} missing)")
    extra = [k for k in tensors if k not in want]
    if extra:
        raise ValueError(f"holds {len(extra)} tensor(s) the layout does not have, e.g. {str(extra[0])[:60]!r}")
    for k, shape in want.items():
        t = tensors[k]
        if t.dtype != torch.float32:
            raise ValueError(f"tensor {k!r} is {str(t.dtype)[:20]}, expected float32")
        if tuple(t.shape) != shape:
            raise ValueError(f"tensor {k!r} has shape {tuple(t.shape)[:4]}, the layout needs {shape}")
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"tensor {k!r} holds NaN/inf")
    model = layout.build()
    state = model.state_dict()  # the zero recurrent-state buffers stay as built
    state.update({k: tensors[k] for k in want})
    model.load_state_dict(state, strict=True)
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model
