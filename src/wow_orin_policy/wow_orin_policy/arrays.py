"""numpy or torch, chosen from an input's type, under one set of names: so that one
definition of an observation, reward or termination term serves the robot and the C MuJoCo
env (numpy float64, the very numpy calls) and the GPU env (torch tensors on the device).

`namespace(x)` gives `NUMPY` for anything but a tensor, else a `TorchOps` on the tensor's
device. Operations numpy and torch share under the same name and arguments (`+`, `**`,
comparisons, indexing, `x[:, None]`) need no helper; the ones here differ in name, keyword
or dtype handling between the two."""

from __future__ import annotations

from typing import Any

import numpy as np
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
    """torch on one device, float32 (what MuJoCo Warp computes in)."""

    real = torch.float32
    float32 = torch.float32
    float64 = torch.float64
    bool_ = torch.bool
    pi = np.pi
    sum = staticmethod(torch.sum)
    exp = staticmethod(torch.exp)
    abs = staticmethod(torch.abs)
    sin = staticmethod(torch.sin)
    cos = staticmethod(torch.cos)
    clip = staticmethod(torch.clip)
    stack = staticmethod(torch.stack)
    concatenate = staticmethod(torch.cat)
    atleast_1d = staticmethod(torch.atleast_1d)
    atleast_2d = staticmethod(torch.atleast_2d)
    broadcast_to = staticmethod(torch.broadcast_to)
    ones_like = staticmethod(torch.ones_like)

    def __init__(self, device: torch.device | str) -> None:
        self.device = torch.device(device)

    def zeros(self, shape: int | tuple[int, ...], dtype: Any = torch.float32) -> torch.Tensor:
        return torch.zeros(shape, dtype=dtype, device=self.device)

    def asarray(self, x: Any, dtype: Any = None) -> torch.Tensor:
        """On this device; host floats become float32 unless `dtype` says otherwise."""
        if isinstance(x, torch.Tensor):
            return x.to(device=self.device, dtype=dtype or x.dtype)
        a = np.ascontiguousarray(x)
        if dtype is None and a.dtype.kind == "f":
            dtype = torch.float32
        return torch.as_tensor(a, dtype=dtype, device=self.device)

    @staticmethod
    def astype(x: torch.Tensor, dtype: Any) -> torch.Tensor:
        return x.to(dtype)

    @staticmethod
    def norm(x: torch.Tensor, axis: int) -> torch.Tensor:
        return torch.linalg.vector_norm(x, dim=axis)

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
        return torch.rand(shape, generator=rng, device=self.device) * 2.0 - 1.0

    def index(self, ids: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(ids, device=self.device)


NUMPY = NumpyOps()
# A NumpyOps or a TorchOps; typed Any, as Array is: each one's functions take and give its own
# kind, which the callers' annotations (Array) cannot tell apart.
Ops = Any


def namespace(x: Any) -> Ops:
    """The operations of `x`'s kind: torch on its device for a tensor, else numpy."""
    return TorchOps(x.device) if isinstance(x, torch.Tensor) else NUMPY


def to_numpy(x: Any) -> np.ndarray:
    """A host numpy view: a numpy array itself (no copy), a tensor from its device."""
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)
