"""`serl replicate` (issue 14): seeds run end to end on the smoke preset, replication.json
holds both answers per seed and their spread, and a rerun skips what is finished."""

from __future__ import annotations

import json

from serl_codesign.replication import replicate

SHORT = {"sweep_args": {"replicas": 1, "episode_s": 0.2}, "evaluate_args": {"num_envs": 2, "episode_s": 0.2}}


def test_two_seeds_give_a_replication_summary_and_a_rerun_skips_them(tmp_path) -> None:
    out = tmp_path / "locomotion"
    summary = replicate("locomotion", "smoke", [0, 1], out, **SHORT)
    saved = json.loads((out / "replication.json").read_text())
    assert saved == json.loads(json.dumps(summary))
    assert saved["seeds"] == [0, 1]
    for answer in ("paper_rule", "history_fit"):
        pairs = saved["answers"][answer]
        assert len(pairs) == 2 and all(0.2 <= x <= 0.4 for p in pairs for x in p)
        spread = saved["spread_m"][answer]
        assert spread["thigh"] == round(abs(pairs[0][0] - pairs[1][0]), 3)
        assert spread["shin"] == round(abs(pairs[0][1] - pairs[1][1]), 3)
    assert [s["seed"] for s in saved["sweeps"]] == [0, 1]
    for seed in (0, 1):
        assert (out / f"seed{seed}" / "metrics.json").exists()
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.json") if p.name != "replication.json"}
    replicate("locomotion", "smoke", [0, 1], out, **SHORT)  # everything exists: nothing reruns
    assert stamps == {p: p.stat().st_mtime_ns for p in stamps}
