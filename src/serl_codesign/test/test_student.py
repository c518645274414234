"""The distillation student: the estimator-memory and frame-history variants, warm starts from
a student without them, and the deployable copy that goes into a bundle."""

import torch
from tensordict import TensorDict

from serl_codesign.distill import load_widened
from serl_codesign.env import VELOCITY_SCALE
from serl_codesign.student import StudentModel
from wow_orin_policy.networks import ACTION_DIM
from wow_orin_policy.observation import OBS_DIM

GROUPS = {"student": ["policy"]}


def _student(memory: bool, seed: int, history: int = 1) -> StudentModel:
    torch.manual_seed(seed)
    obs = TensorDict({"policy": torch.zeros(4, OBS_DIM)}, batch_size=[4])
    return StudentModel(obs, GROUPS, "student", 9, hidden_dims=[32], rnn_hidden_dim=16, estimator_dims=[16],
                        estimator_memory=memory, estimator_history=history).eval()


def _rollout(model: StudentModel, steps: int = 20) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    model.reset()
    actions, velocities = [], []
    with torch.no_grad():
        for _ in range(steps):
            o = torch.randn(4, OBS_DIM, generator=g)
            actions.append(model(TensorDict({"policy": o}, batch_size=[4])))
            velocities.append(model.velocity_estimate)
    return torch.stack(actions), torch.stack(velocities)


def test_warm_start_with_memory_behaves_like_the_student_it_came_from():
    plain, widened = _student(False, 0), _student(True, 1)
    assert widened.estimator[0].in_features == plain.estimator[0].in_features + 16
    load_widened(widened, dict(plain.state_dict()))
    a0, v0 = _rollout(plain)
    a1, v1 = _rollout(widened)
    assert torch.equal(a0, a1) and torch.equal(v0, v1)


def test_memory_estimator_uses_the_previous_gru_state():
    model = _student(True, 2)
    model.reset()
    o = TensorDict({"policy": torch.ones(4, OBS_DIM)}, batch_size=[4])
    with torch.no_grad():
        model(o)
        first = model.velocity_estimate.clone()
        model(o)  # same observation, different memory
        second = model.velocity_estimate.clone()
        model.reset(torch.tensor([1, 0, 0, 0]))
        model(o)
        third = model.velocity_estimate
    assert not torch.allclose(first, second)
    assert torch.allclose(third[0], first[0]) and not torch.allclose(third[1], first[1])


def test_warm_start_with_history_behaves_like_the_memory_student_it_came_from():
    memory, widened = _student(True, 0), _student(True, 1, history=4)
    assert widened.estimator[0].in_features == memory.estimator[0].in_features + 3 * OBS_DIM
    load_widened(widened, dict(memory.state_dict()))
    a0, v0 = _rollout(memory)
    a1, v1 = _rollout(widened)
    # Zero-weight columns change only the summation order of the first layer (float rounding).
    torch.testing.assert_close(a1, a0, rtol=0, atol=1e-6)
    torch.testing.assert_close(v1, v0, rtol=0, atol=1e-6)


def test_history_estimator_sees_the_previous_frames_and_forgets_them_at_a_reset():
    model = _student(False, 2, history=3)
    model.reset()
    o = TensorDict({"policy": torch.ones(4, OBS_DIM)}, batch_size=[4])
    with torch.no_grad():
        model(o)
        first = model.velocity_estimate.clone()  # no frames before: zeros
        model(o)
        second = model.velocity_estimate.clone()  # one frame before
        model(o)
        third = model.velocity_estimate.clone()  # two
        model(o)
        fourth = model.velocity_estimate.clone()  # still two: the window is 3 frames
        model.reset(torch.tensor([1, 0, 0, 0]))
        model(o)
        after = model.velocity_estimate
    assert not torch.allclose(first, second) and not torch.allclose(second, third)
    assert torch.allclose(third, fourth)
    assert torch.allclose(after[0], first[0]) and torch.allclose(after[1], third[1])


def test_saved_state_replays_the_rollout():
    """Distillation saves the recurrent state at a rollout's start and restores it for each
    update epoch: the frame history must come back with the GRU state."""
    model = _student(True, 5, history=3)
    model.reset()
    g = torch.Generator().manual_seed(6)
    obs = [TensorDict({"policy": torch.randn(4, OBS_DIM, generator=g)}, batch_size=[4]) for _ in range(8)]
    with torch.no_grad():
        for o in obs[:3]:
            model(o)
        saved = model.get_hidden_state()
        first = [model(o).clone() for o in obs[3:]]
        model.reset(hidden_state=saved)
        again = [model(o).clone() for o in obs[3:]]
    assert all(torch.equal(a, b) for a, b in zip(first, again, strict=True))


def test_deployable_copy_matches_the_training_model_step_by_step():
    for memory, history in ((True, 1), (True, 4), (False, 2)):
        _check_deployable(_student(memory, 3, history))


def _check_deployable(model: StudentModel) -> None:
    scripted = torch.jit.script(model.to_deployable(VELOCITY_SCALE))
    scripted.reset()
    model.reset()
    g = torch.Generator().manual_seed(4)
    with torch.no_grad():
        for k in range(30):
            if k == 17:  # an episode ends: both forget
                scripted.reset()
                model.reset(torch.tensor([1]))
            o = torch.randn(1, OBS_DIM, generator=g)
            a = model(TensorDict({"policy": o}, batch_size=[1]))
            out = scripted(o)
            assert (out[:, :ACTION_DIM] - a).abs().max() < 1e-5
            assert (out[:, 9:] - model.velocity_estimate / VELOCITY_SCALE).abs().max() < 1e-5


def test_finetune_actor_with_the_copied_head_acts_like_the_student():
    """`serl finetune` runs the frozen estimator + GRU inside the env (obs group `latent`) and
    gives PPO an MLP actor holding a copy of the head: before any update it must act exactly
    as the distilled student does, step by step."""
    import numpy as np
    from rsl_rl.models import MLPModel

    from serl_codesign.env import EnvConfig, SerlEnv
    from serl_codesign.finetune import LATENT, FrozenFeatureEnv
    from serl_codesign.tasks import make_task

    env = SerlEnv(EnvConfig(num_envs=4, envs_per_individual=4, n_threads=1), make_task("locomotion"),
                  np.array([[0.31, 0.36]]))
    obs = env.get_observations()
    torch.manual_seed(7)
    student = StudentModel(obs, GROUPS, "student", 9, hidden_dims=[32], rnn_hidden_dim=16, estimator_dims=[16],
                           estimator_memory=True).eval()
    twin = StudentModel(obs, GROUPS, "student", 9, hidden_dims=[32], rnn_hidden_dim=16, estimator_dims=[16],
                        estimator_memory=True).eval()
    twin.load_state_dict(student.state_dict())
    wrapped = FrozenFeatureEnv(env, twin)
    o = wrapped.get_observations()
    actor = MLPModel(o, {"actor": [LATENT]}, "actor", 9, hidden_dims=[32], activation="elu").eval()
    actor.mlp.load_state_dict(student.mlp.state_dict())
    student.reset()
    with torch.no_grad():
        for _ in range(12):
            a = student(TensorDict({"policy": o["policy"]}, batch_size=[4]))
            torch.testing.assert_close(actor(o), a, rtol=0, atol=1e-6)
            o, _, dones, _ = wrapped.step(a)
            student.reset(dones)
