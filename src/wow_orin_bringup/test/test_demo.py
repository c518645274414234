"""wow-orin-demo end to end (separate sim and policy processes over DDS) with a random
student: the JSON report on the last line, the plot, children gone; no bundle -> exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import psutil
import torch
from wow_orin_policy.bundle import write_bundle
from wow_orin_policy.networks import DeployableStudent
from wow_orin_policy.observation import OBS_DIM, ObservationConfig

ROOT = Path(__file__).resolve().parents[3]
DEMO = ROOT / "install/wow_orin_bringup/lib/wow_orin_bringup/wow-orin-demo"


def _bundle(out: Path) -> Path:
    torch.manual_seed(0)
    torch.save({}, out.parent / "teacher.pt")
    return write_bundle(out, 0.31, 0.36, "locomotion", 0, DeployableStudent(OBS_DIM, [32], 32, [32]),
                        out.parent / "teacher.pt", 0.1, 5.0, 0.02, ObservationConfig(), {})


def test_demo_lockstep_reports_json(tmp_path) -> None:
    b = _bundle(tmp_path / "b")
    png = tmp_path / "v.png"
    r = subprocess.run([str(DEMO), "--bundle", str(b), "--duration", "2", "--lockstep", "--json",
                        "--plot", str(png), "--domain-id", "57"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads(r.stdout.strip().splitlines()[-1])
    for k in ("distance_m", "tracking_error_mps", "falls", "cot"):
        assert k in report, report
    assert report["sim_time_s"] >= 1.9 and png.stat().st_size > 0
    leftovers = [p for p in psutil.process_iter(["cmdline"]) if str(b) in " ".join(p.info["cmdline"] or [])]
    assert not leftovers, leftovers


def test_demo_without_bundle_is_one_clear_error(tmp_path) -> None:
    r = subprocess.run([sys.executable, "-c", "import sys; from wow_orin_bringup import demo; "
                        "demo.REPO_ROOT = demo.Path(sys.argv[1]); sys.exit(demo.main([]))", str(tmp_path)],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "serl bundle" in r.stderr and "Traceback" not in r.stderr, r.stderr
