"""`serl` on hostile and broken run files: a pickle payload in teacher.pt, checkpoint.pt,
distill/student.pt or --init-from is refused (the file it would write never appears); a
truncated checkpoint, a best_design.json that is a list, an empty run_config.json: each one
line `serl CMD: error: ...`, exit 2, no traceback, and nothing in the run directory is
written or overwritten. The files are copies of a committed run (results/locomotion_cpu)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from serl_codesign.cli import main

ROOT = Path(__file__).resolve().parents[3]
SOURCE_RUN = ROOT / "results" / "locomotion_cpu"
SERL = ROOT / "install" / "serl_codesign" / "lib" / "serl_codesign" / "serl"


class Payload:
    """Unpickling runs `touch marker`."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class _Stop(Exception):
    pass


def _stop(*args, **kwargs):
    raise _Stop


@pytest.fixture(scope="module")
def evolve_config(tmp_path_factory) -> str:
    """run_config.json as `serl evolve --preset smoke` writes it (what --resume compares): the
    CLI runs until it has written the file and is stopped where it would build the robots."""
    import serl_codesign.evolve as evolve_module

    out = tmp_path_factory.mktemp("evolve") / "run"
    mp = pytest.MonkeyPatch()
    mp.setattr(evolve_module, "make_env", _stop)
    try:
        with pytest.raises(_Stop):
            main(["evolve", "--preset", "smoke", "--out", str(out)])
    finally:
        mp.undo()
    return (out / "run_config.json").read_text()


@pytest.fixture
def run(tmp_path, evolve_config) -> Path:
    """A run directory: the committed run's config, best design, teacher and distilled student,
    plus evolve/ with a smoke run_config.json and a checkpoint.pt for --resume."""
    r = tmp_path / "run"
    (r / "distill").mkdir(parents=True)
    for f in ("run_config.json", "best_design.json", "teacher.pt", "distill/student.pt"):
        shutil.copyfile(SOURCE_RUN / f, r / f)
    (r / "evolve").mkdir()
    (r / "evolve" / "run_config.json").write_text(evolve_config)
    torch.save({"alg": {}, "designs": [[0.3, 0.3]]}, r / "evolve" / "checkpoint.pt")
    return r


def _snapshot(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*"))
            if p.is_file()}


def _refused(run: Path, capsys, *argv: str, words: tuple[str, ...] = ()) -> str:
    """`serl ARGV` in this process: exit 2, one stderr line naming the problem, no stdout,
    nothing written under `run`."""
    before = _snapshot(run)
    rc = main(list(argv))
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"serl {argv[0]}: error: "), err[-3000:]
    assert len(lines[0]) < 600 and "Traceback" not in err and not out.strip(), err[-3000:]
    for w in words:
        assert w in lines[0], lines[0]
    assert _snapshot(run) == before, "a refused command wrote into the run directory"
    return lines[0]


def _payload(path: Path, marker: Path, like: dict | None = None) -> None:
    """Replace `path` with a checkpoint whose entries look right but one unpickles a shell command."""
    torch.save({**(like or {}), "actor_state_dict": Payload(marker)}, path)


def test_pickle_payloads_are_refused_before_they_run(run, tmp_path, capsys) -> None:
    marker = tmp_path / "payload_ran"
    student = run / "distill" / "student.pt"
    evil_student = tmp_path / "evil_student.pt"
    torch.save({"student_state_dict": Payload(marker), "cfg": {}, "design": [0.36, 0.31]}, evil_student)
    out = tmp_path / "out"
    good_teacher = (run / "teacher.pt").read_bytes()
    _payload(run / "teacher.pt", marker)
    cases = [
        ("evaluate", "--run", str(run)),
        ("bundle", "--run", str(run), "--out", str(out)),
        ("distill", "--run", str(run), "--iterations", "1", "--out", str(out)),
        ("sweep", "--run", str(run)),
        ("finetune", "--run", str(run), "--init-from", str(student), "--iterations", "1", "--out", str(out)),
    ]
    for argv in cases:
        _refused(run, capsys, *argv, words=("teacher.pt", "not a plain checkpoint", "posix.system"))
    (run / "teacher.pt").write_bytes(good_teacher)
    shutil.copyfile(evil_student, student)
    _refused(run, capsys, "bundle", "--run", str(run), "--out", str(out), words=("distill/student.pt",))
    shutil.copyfile(SOURCE_RUN / "distill" / "student.pt", student)
    for argv in (("distill", "--run", str(run), "--iterations", "0", "--init-from", str(evil_student), "--out",
                  str(out)),
                 ("finetune", "--run", str(run), "--init-from", str(evil_student), "--iterations", "1", "--out",
                  str(out))):
        _refused(run, capsys, *argv, words=("evil_student.pt", "not a plain checkpoint"))
    _payload(run / "evolve" / "checkpoint.pt", marker, {"alg": {}})
    _refused(run, capsys, "evolve", "--preset", "smoke", "--out", str(run / "evolve"), "--resume",
             words=("checkpoint.pt", "not a plain checkpoint"))
    assert not marker.exists(), "a pickle payload ran"
    assert not out.exists()


@pytest.mark.parametrize("name", ["teacher.pt", "distill/student.pt", "evolve/checkpoint.pt"])
def test_truncated_checkpoints(run, capsys, name) -> None:
    f = run / name
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    if name == "evolve/checkpoint.pt":
        argvs = [("evolve", "--preset", "smoke", "--out", str(run / "evolve"), "--resume")]
    elif name == "teacher.pt":
        argvs = [("evaluate", "--run", str(run)), ("sweep", "--run", str(run)),
                 ("distill", "--run", str(run), "--iterations", "1", "--out", str(run / "d2"))]
    else:
        argvs = [("bundle", "--run", str(run), "--out", str(run / "b")),
                 ("distill", "--run", str(run), "--iterations", "0", "--init-from", str(f), "--out", str(run / "d2"))]
    for argv in argvs:
        _refused(run, capsys, *argv, words=(name.split("/")[-1], "cannot be read"))


@pytest.mark.parametrize("content,words", [
    ("[0.36, 0.31]", ("best_design.json", "JSON object", "list")),
    ('{"thigh_m": "0.36", "shin_m": 0.31}', ("best_design.json", "thigh_m")),
    ("", ("best_design.json", "empty")),
    ("{" * 100_000, ("best_design.json", "not valid JSON")),
])
def test_malformed_best_design(run, capsys, content, words) -> None:
    (run / "best_design.json").write_text(content)
    for argv in (("evaluate", "--run", str(run)), ("bundle", "--run", str(run), "--out", str(run / "b")),
                 ("distill", "--run", str(run), "--iterations", "1", "--out", str(run / "d2")),
                 ("sweep", "--run", str(run))):
        _refused(run, capsys, *argv, words=words)


@pytest.mark.parametrize("content,words", [
    ("", ("run_config.json", "empty")),
    ("[]", ("run_config.json", "JSON object")),
    ('{"task": "locomotion"}', ("run_config.json", "'preset'")),
    ("not json", ("run_config.json", "not valid JSON")),
])
def test_malformed_run_config(run, capsys, content, words) -> None:
    (run / "run_config.json").write_text(content)
    (run / "evolve" / "run_config.json").write_text(content)
    for argv in (("evaluate", "--run", str(run)), ("bundle", "--run", str(run), "--out", str(run / "b")),
                 ("distill", "--run", str(run), "--iterations", "1", "--out", str(run / "d2")),
                 ("sweep", "--run", str(run)),
                 ("finetune", "--run", str(run), "--init-from", str(run / "distill" / "student.pt"), "--out",
                  str(run / "f"))):
        _refused(run, capsys, *argv, words=words)
    if content in ("", "[]", "not json"):  # --resume reads the file itself (only the keys it compares)
        _refused(run, capsys, "evolve", "--preset", "smoke", "--out", str(run / "evolve"), "--resume",
                 words=("run_config.json",))


def test_installed_serl_refuses_a_payload_with_exit_2(run, tmp_path) -> None:
    """The console entry point, as a user runs it: exit 2, one line, no traceback, no payload."""
    marker = tmp_path / "payload_ran"
    _payload(run / "teacher.pt", marker)
    before = _snapshot(run)
    r = subprocess.run([sys.executable, str(SERL), "evaluate", "--run", str(run)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-3000:]
    assert len(r.stderr.strip().splitlines()) == 1 and "not a plain checkpoint" in r.stderr, r.stderr[-3000:]
    assert not marker.exists() and _snapshot(run) == before


def test_configs_that_name_code_are_refused(run, tmp_path, capsys) -> None:
    """rsl_rl imports and calls a config's class_name: from a file only this project's classes
    are accepted (importing `this` would print the Zen of Python), and no other string may be
    a dotted or module:name path."""
    rc_path = run / "run_config.json"
    rc = json.loads(rc_path.read_text())
    rc["train_cfg"]["algorithm"]["class_name"] = "this:s"
    rc_path.write_text(json.dumps(rc))
    for argv in (("evaluate", "--run", str(run)), ("sweep", "--run", str(run))):
        line = _refused(run, capsys, *argv, words=("run_config.json", "class_name", "this:s"))
        assert "Zen" not in line
    shutil.copyfile(SOURCE_RUN / "run_config.json", rc_path)
    student = run / "distill" / "student.pt"
    ck = torch.load(student, weights_only=True)
    ck["cfg"]["algorithm"]["symmetry_cfg"] = {"data_augmentation_func": "os:system"}
    torch.save(ck, student)
    _refused(run, capsys, "bundle", "--run", str(run), "--out", str(tmp_path / "b"),
             words=("student.pt", "os:system", "not a plain word"))
