"""numpy or torch, chosen from an input's type, under one set of names: so that one
definition of an observation, reward or termination term serves the robot and the C MuJoCo
env (numpy float64, the very numpy calls) and the GPU env (torch tensors on the device).

`namespace(x)` gives `NUMPY` for anything but a tensor, else the `TorchOps` of the tensor's
device. Operations numpy and torch share under the same name and arguments (`+`, `**`,
comparisons, indexing, `x[:, None]`) need no helper; the ones here differ in name, keyword
or dtype handling between the two."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import torch

Array = Any  # a numpy array or a torch tensor (what the terms read and return)


class NumpyOps:
    """numpy itself (each attribute is the numpy function), float64."""

    real = np.float64  # the float this path computes in
    float32 = np.float32
    float64 = np.float64
    bool_ = np.bool_
    pi = np.pi
    sum = staticmethod(np.sum)
    exp = staticmethod(np.exp)
    abs = staticmethod(np.abs)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    clip = staticmethod(np.clip)
    stack = staticmethod(np.stack)
    concatenate = staticmethod(np.concatenate)
    atleast_1d = staticmethod(np.atleast_1d)
    atleast_2d = staticmethod(np.atleast_2d)
    broadcast_to = staticmethod(np.broadcast_to)
    ones_like = staticmethod(np.ones_like)

    @staticmethod
    def zeros(shape: int | tuple[int, ...], dtype: Any = np.float64) -> np.ndarray:
        return np.zeros(shape, dtype=dtype)

    @staticmethod
    def asarray(x: Any, dtype: Any = None) -> np.ndarray:
        return np.asarray(x, dtype=dtype)

    @staticmethod
    def astype(x: np.ndarray, dtype: Any) -> np.ndarray:
        return x.astype(dtype)

    @staticmethod
    def norm(x: np.ndarray, axis: int) -> np.ndarray:
        return np.linalg.norm(x, axis=axis)

    @staticmethod
    def maximum_(x: np.ndarray, value: float) -> None:
        """x = max(x, value) in place."""
        np.maximum(x, value, out=x)

    @staticmethod
    def nan_to_zero_(x: np.ndarray) -> None:
        np.nan_to_num(x, copy=False, nan=0.0)

    @staticmethod
    def uniform(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Uniform noise in [-1, 1) from a numpy Generator."""
        return rng.uniform(-1, 1, shape)

    @staticmethod
    def index(ids: np.ndarray) -> np.ndarray:
        """Host robot ids as an index of this path's arrays."""
        return ids


class TorchOps:
    """torch on one device, float32 (what MuJoCo Warp computes in). torch is imported here, on
    first use: numpy-only users (the robot's observation builder) never load it."""

    pi = np.pi

    def __init__(self, device: torch.device | str) -> None:
        import torch

        self._torch = torch
        self.device = torch.device(device)
        self.real = self.float32 = torch.float32
        self.float64, self.bool_ = torch.float64, torch.bool
        self.sum, self.exp, self.abs, self.sin, self.cos = torch.sum, torch.exp, torch.abs, torch.sin, torch.cos
        self.clip, self.stack, self.concatenate = torch.clip, torch.stack, torch.cat
        self.atleast_1d, self.atleast_2d, self.broadcast_to = torch.atleast_1d, torch.atleast_2d, torch.broadcast_to
        self.ones_like = torch.ones_like

    def zeros(self, shape: int | tuple[int, ...], dtype: Any = None) -> torch.Tensor:
        return self._torch.zeros(shape, dtype=dtype or self.real, device=self.device)

    def asarray(self, x: Any, dtype: Any = None) -> torch.Tensor:
        """On this device; host floats become float32 unless `dtype` says otherwise."""
        if isinstance(x, self._torch.Tensor):
            return x.to(device=self.device, dtype=dtype or x.dtype)
        a = np.ascontiguousarray(x)
        if dtype is None and a.dtype.kind == "f":
            dtype = self.real
        return self._torch.as_tensor(a, dtype=dtype, device=self.device)

    @staticmethod
    def astype(x: torch.Tensor, dtype: Any) -> torch.Tensor:
        return x.to(dtype)

    def norm(self, x: torch.Tensor, axis: int) -> torch.Tensor:
        return self._torch.linalg.vector_norm(x, dim=axis)

    @staticmethod
    def maximum_(x: torch.Tensor, value: float) -> None:
        x.clamp_(min=value)

    @staticmethod
    def nan_to_zero_(x: torch.Tensor) -> None:
        x.nan_to_num_(nan=0.0)

    def uniform(self, rng: torch.Generator | np.random.Generator, shape: tuple[int, ...]) -> torch.Tensor:
        """Uniform noise in [-1, 1): drawn on this device from a torch Generator, or drawn on
        the host from a numpy Generator (numpy's numbers) and uploaded."""
        if isinstance(rng, np.random.Generator):
            return self.asarray(rng.uniform(-1, 1, shape))
        return self._torch.rand(shape, generator=rng, device=self.device) * 2.0 - 1.0

    def index(self, ids: np.ndarray) -> torch.Tensor:
        return self._torch.as_tensor(ids, device=self.device)


NUMPY = NumpyOps()
# A NumpyOps or a TorchOps; typed Any, as Array is: each one's functions take and give its own
# kind, which the callers' annotations (Array) cannot tell apart.
Ops = Any


_TORCH_OPS: dict[Any, TorchOps] = {}


def torch_ops(device: Any) -> TorchOps:
    """The TorchOps of `device` (one per device)."""
    if device not in _TORCH_OPS:
        _TORCH_OPS[device] = TorchOps(device)
    return _TORCH_OPS[device]


def _is_tensor(x: Any) -> bool:
    torch = sys.modules.get("torch")  # no tensor exists before torch is imported
    return torch is not None and isinstance(x, torch.Tensor)


def namespace(x: Any) -> Ops:
    """The operations of `x`'s kind: torch on its device for a tensor, else numpy."""
    return torch_ops(x.device) if _is_tensor(x) else NUMPY


def to_numpy(x: Any) -> np.ndarray:
    """A host numpy view: a numpy array itself (no copy), a tensor from its device."""
    return x.detach().cpu().numpy() if _is_tensor(x) else np.asarray(x)
