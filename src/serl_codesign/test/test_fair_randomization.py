"""The GA's fair rule for domain randomisation: replica k of every individual meets the same
draw k (friction, added mass, COM, motor strength, gains, damping) for a whole evolution
chunk, across resets, and a new chunk (a new seed) draws again."""

from __future__ import annotations

import numpy as np
import torch

from serl_codesign.presets import get_preset
from serl_codesign.training import make_env

FACTORS = ("friction", "added_mass", "com_offset", "motor_strength", "kp_scale", "damping_scale")
DESIGNS = np.array([[0.22, 0.38], [0.31, 0.36], [0.40, 0.21]])
R = 4


def draws(env) -> dict[str, np.ndarray]:
    """Each factor as (individual, replica, ...)."""
    e = env.engine
    return {f: getattr(e, f).reshape(len(DESIGNS), R, *getattr(e, f).shape[1:]).copy() for f in FACTORS}


def model_factors(env, i: int) -> np.ndarray:
    """What robot i's MjModel carries of its draw, design-independent: floor friction,
    added pelvis mass, torque limits, PD gains, joint damping."""
    e = env.engine
    m, b = e.models[i], e._base_model(tuple(e.designs[i]))
    floor, pelvis = m.geom("floor").id, m.body("base_link").id
    return np.concatenate([[m.geom_friction[floor, 0], m.body_mass[pelvis] - b.body_mass[pelvis]],
                           m.actuator_forcerange[:, 1], m.actuator_gainprm[:, 0], m.dof_damping])


def test_replica_k_of_every_individual_sees_draw_k_across_resets() -> None:
    env = make_env(get_preset("smoke"), "locomotion", DESIGNS, seed=5, envs_per_individual=R,
                   fair_randomization=True)
    env.seed(11)
    env.set_population(DESIGNS)
    first = draws(env)
    for f, v in first.items():
        assert np.array_equal(v, np.broadcast_to(v[:1], v.shape)), f  # same for every individual
        assert not np.allclose(v[:, 0], v[:, 1]), f  # different replicas, different draws
    for k in range(R):
        assert np.array_equal(model_factors(env, k), model_factors(env, R + k))
        assert np.array_equal(model_factors(env, k), model_factors(env, 2 * R + k))
    # Resets within the chunk keep the draws: the env's own reset path, and stepping.
    env.engine.randomize(np.array([1, 6, 11]))
    for _ in range(30):
        env.step(torch.zeros(env.num_envs, env.num_actions))
    env.reset_all()
    for f, v in draws(env).items():
        assert np.array_equal(v, first[f]), f
    # The next chunk re-seeds: new draws, again shared by replica.
    env.seed(12)
    env.set_population(DESIGNS[::-1].copy())
    second = draws(env)
    assert not np.allclose(second["friction"], first["friction"])
    assert np.array_equal(second["friction"], np.broadcast_to(second["friction"][:1], (len(DESIGNS), R)))
    # The same seed gives the same draws (a resumed run equals an uninterrupted one).
    env.seed(11)
    env.reset_all()
    assert all(np.array_equal(draws(env)[f], first[f]) for f in FACTORS)


def test_default_is_a_draw_per_robot_redrawn_at_reset() -> None:
    """Sweep, evaluation and distillation keep their own rules: each robot its own draw."""
    env = make_env(get_preset("smoke"), "locomotion", DESIGNS, seed=5, envs_per_individual=R)
    before = draws(env)["friction"]
    assert not np.allclose(before[0], before[1])
    env.engine.randomize(np.array([0]))
    assert env.engine.friction[0] != before[0, 0]
