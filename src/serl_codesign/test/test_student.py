"""The distillation student: the estimator-memory variant, warm starts from a student without
it, and the deployable copy that goes into a bundle."""

import torch
from serl_codesign.distill import VELOCITY_SCALE, load_widened
from serl_codesign.student import StudentModel
from tensordict import TensorDict
from wow_orin_policy.observation import OBS_DIM

GROUPS = {"student": ["policy"]}


def _student(memory: bool, seed: int) -> StudentModel:
    torch.manual_seed(seed)
    obs = TensorDict({"policy": torch.zeros(4, OBS_DIM)}, batch_size=[4])
    return StudentModel(obs, GROUPS, "student", 9, hidden_dims=[32], rnn_hidden_dim=16, estimator_dims=[16],
                        estimator_memory=memory).eval()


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


def test_deployable_copy_matches_the_training_model_step_by_step():
    model = _student(True, 3)
    scripted = torch.jit.script(model.to_deployable(VELOCITY_SCALE))
    scripted.reset()
    model.reset()
    g = torch.Generator().manual_seed(4)
    with torch.no_grad():
        for _ in range(30):
            o = torch.randn(1, OBS_DIM, generator=g)
            a = model(TensorDict({"policy": o}, batch_size=[1]))
            out = scripted(o)
            assert (out[:, :9] - a).abs().max() < 1e-5
            assert (out[:, 9:] - model.velocity_estimate / VELOCITY_SCALE).abs().max() < 1e-5
