"""sim.launch.py gives every node use_sim_time (the sim is the clock): checked on the parsed
launch file, because this machine has no `launch` package to run it."""

from __future__ import annotations

import ast
from pathlib import Path

LAUNCH = Path(__file__).resolve().parents[1] / "launch"


def _nodes(tree: ast.AST) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Node"]


def _gets_sim_time(call: ast.Call, sim_time_names: set[str]) -> bool:
    for kw in call.keywords:
        if kw.arg == "parameters" and isinstance(kw.value, ast.List):
            for item in kw.value.elts:
                if isinstance(item, ast.Name) and item.id in sim_time_names:
                    return True
                if isinstance(item, ast.Dict) and any(
                        isinstance(k, ast.Constant) and k.value == "use_sim_time" for k in item.keys):
                    return True
    return False


def test_every_node_of_the_sim_launch_uses_sim_time() -> None:
    tree = ast.parse((LAUNCH / "sim.launch.py").read_text())
    sim_time_names = {t.id for a in ast.walk(tree) if isinstance(a, ast.Assign)
                      for t in a.targets if isinstance(t, ast.Name) and isinstance(a.value, ast.Dict)
                      and any(isinstance(k, ast.Constant) and k.value == "use_sim_time" for k in a.value.keys)}
    nodes = _nodes(tree)
    assert len(nodes) >= 3
    missing = [ast.unparse(n)[:60] for n in nodes if not _gets_sim_time(n, sim_time_names)]
    assert not missing, f"nodes without use_sim_time: {missing}"
