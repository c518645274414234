"""The morphology-conditioned teacher: actor input (o_t, v_t, z_t), z_t = encoder(e_t, L).

A custom rsl_rl model (subclass of MLPModel): the `privileged` group starts with the base
linear velocity v_t, passed through as is; the rest (e_t and the design L) goes through a
small MLP encoder to the latent z_t. Observation normalisation is off: every input is
scaled by hand, so a converged population (constant L) cannot blow up a normaliser.
"""

from __future__ import annotations

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP
from tensordict import TensorDict

from serl_codesign.env import PRIVILEGED_VEL_DIM


class TeacherModel(MLPModel):
    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 encoder_dims: tuple[int, ...] | list[int] = (64, 32), latent_dim: int = 8,
                 activation: str = "elu", **kwargs) -> None:
        if obs_groups[obs_set] != ["policy", "privileged"]:
            raise ValueError(f"TeacherModel needs obs groups ['policy', 'privileged'], got {obs_groups[obs_set]}")
        self._priv_dim = int(obs["privileged"].shape[-1])
        self._z_dim = int(latent_dim)
        super().__init__(obs, obs_groups, obs_set, output_dim, activation=activation, **kwargs)
        self.encoder = MLP(self._priv_dim - PRIVILEGED_VEL_DIM, self._z_dim, list(encoder_dims), activation)

    def _get_latent_dim(self) -> int:
        return self.obs_dim - self._priv_dim + PRIVILEGED_VEL_DIM + self._z_dim

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        priv = obs["privileged"]
        z = self.encoder(priv[..., PRIVILEGED_VEL_DIM:])
        return torch.cat([obs["policy"], priv[..., :PRIVILEGED_VEL_DIM], z], dim=-1)


def ppo_train_cfg(hidden_dims: list[int], steps_per_env: int, epochs: int, mini_batches: int,
                  learning_rate: float = 1e-3, entropy_coef: float = 0.005) -> dict:
    """The rsl_rl runner config of the teacher (PPO)."""
    return {
        "num_steps_per_env": steps_per_env,
        "save_interval": 10**9,
        "obs_groups": {"actor": ["policy", "privileged"], "critic": ["policy", "privileged", "critic"]},
        "algorithm": {
            "class_name": "PPO", "learning_rate": learning_rate, "num_learning_epochs": epochs,
            "num_mini_batches": mini_batches, "clip_param": 0.2, "gamma": 0.99, "lam": 0.95,
            "value_loss_coef": 1.0, "entropy_coef": entropy_coef, "max_grad_norm": 1.0,
            "schedule": "adaptive", "desired_kl": 0.01,
        },
        "actor": {
            "class_name": "serl_codesign.teacher:TeacherModel", "hidden_dims": hidden_dims,
            "activation": "elu", "obs_normalization": False, "encoder_dims": [64, 32], "latent_dim": 8,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.8, "std_type": "scalar"},
        },
        "critic": {"class_name": "MLPModel", "hidden_dims": hidden_dims, "activation": "elu",
                   "obs_normalization": False},
    }
