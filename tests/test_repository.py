"""The repository stands alone (issue 20): nothing cites design files a clone does not have
(nor names a variable SPEC as if it did), no torch.load that unpickles code is left,
and results/ tracks no regenerable bulk (TensorBoard folders with their intermediate models,
resume checkpoints)."""

from __future__ import annotations

import re
import subprocess

from conftest import ROOT

OUTSIDE = re.compile(r"\bSPEC\b|\.\./shared\b|\bshared/notes\b|weights_only=False")
BULK = re.compile(r"^results/.*(/tensorboard/|/checkpoint\.pt|distill_not_kept/)")


def _tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return out.splitlines()


def test_no_file_cites_what_a_clone_lacks() -> None:
    bad = []
    for rel in _tracked():
        path = ROOT / rel
        if rel == "tests/test_repository.py" or not path.is_file() or path.stat().st_size > 2_000_000:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        bad += [f"{rel}:{n}" for n, line in enumerate(text.splitlines(), 1) if OUTSIDE.search(line)]
    assert not bad, f"point these at docs/ instead: {bad[:20]}"


def test_results_track_no_regenerable_bulk() -> None:
    bulk = [rel for rel in _tracked() if BULK.match(rel)]
    assert not bulk, f"regenerable files tracked under results/: {bulk[:10]}"
