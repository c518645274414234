"""Every numeric `serl` option is finite and in range, else one line and exit 2 before any
work: `sweep --replicas 0` no longer runs the preset's full size, and `sweep --episode-s -1`
leaves an existing sweep.json as it was."""

from __future__ import annotations

import json

import pytest

from serl_codesign.cli import main
from serl_codesign.sweep import sweep

BAD = [
    ["sweep", "--run", "{run}", "--replicas", "0"], ["sweep", "--run", "{run}", "--replicas", "-3"],
    ["sweep", "--run", "{run}", "--episode-s", "-1"], ["sweep", "--run", "{run}", "--episode-s", "nan"],
    ["sweep", "--run", "{run}", "--episode-s", "0"], ["sweep", "--run", "{run}", "--name", "../../x"],
    ["evolve", "--out", "{run}", "--seed", "-1"], ["evolve", "--out", "{run}", "--evolutions", "0"],
    ["evaluate", "--run", "{run}", "--num-envs", "0"], ["evaluate", "--run", "{run}", "--episode-s", "inf"],
    ["distill", "--run", "{run}", "--design", "nan,0.3"], ["distill", "--run", "{run}", "--design", "0.3"],
    ["distill", "--run", "{run}", "--iterations", "-1"], ["distill", "--run", "{run}", "--learning-rate", "0"],
    ["distill", "--run", "{run}", "--learning-rate", "nan"], ["distill", "--run", "{run}", "--estimator-history", "0"],
    ["distill", "--run", "{run}", "--eval-seed", "1.5"], ["distill", "--run", "{run}", "--push-interval", "-2"],
    ["finetune", "--run", "{run}", "--init-from", "s.pt", "--out", "o", "--iterations", "0"],
    ["finetune", "--run", "{run}", "--init-from", "s.pt", "--out", "o", "--learning-rate", "inf"],
]


@pytest.mark.parametrize("args", BAD, ids=lambda a: " ".join(a[:1] + a[-2:]))
def test_bad_number_one_line_exit_2_nothing_overwritten(tmp_path, capsys, args):
    run = tmp_path / "run"
    run.mkdir()
    (run / "sweep.json").write_text('{"kept": true}')
    with pytest.raises(SystemExit) as e:
        main([a.format(run=run) for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2
    assert len(err) == 1 and err[0].startswith(f"serl {args[0]}: error: argument {args[-2]}"), err
    assert json.loads((run / "sweep.json").read_text()) == {"kept": True}
    assert sorted(p.name for p in run.iterdir()) == ["sweep.json"]


@pytest.mark.parametrize("kw", [{"replicas": 0}, {"episode_s": -1.0}, {"episode_s": float("nan")}])
def test_sweep_function_refuses_before_reading_the_run(tmp_path, kw):
    with pytest.raises(ValueError, match="replicas|episode_s"):
        sweep(tmp_path / "missing", **kw)
