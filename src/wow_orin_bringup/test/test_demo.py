"""wow-orin-demo end to end (separate sim and policy processes over DDS) with a random
student: the JSON report on the last line, the plot, children gone; no bundle, a
non-finite or out-of-range number -> one line, exit 2; SIGINT/SIGTERM at start-up or while
walking -> sim_node then policy_node stopped, exit 0, no traceback."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import torch

from wow_orin_policy.bundle import write_bundle
from wow_orin_policy.networks import DeployableStudent
from wow_orin_policy.observation import OBS_DIM, ObservationConfig

ROOT = Path(__file__).resolve().parents[3]
DEMO = ROOT / "install/wow_orin_bringup/lib/wow_orin_bringup/wow-orin-demo"


def _bundle(out: Path, extra: dict | None = None) -> Path:
    torch.manual_seed(0)
    torch.save({}, out.parent / "teacher.pt")
    return write_bundle(out, 0.31, 0.36, "locomotion", 0, DeployableStudent(OBS_DIM, [32], 32, [32]),
                        out.parent / "teacher.pt", 0.1, 5.0, 0.02, ObservationConfig(), {}, extra)


def _leftovers(b: Path) -> list:
    return [p for p in psutil.process_iter(["cmdline"]) if str(b) in " ".join(p.info["cmdline"] or [])]


def test_demo_lockstep_reports_json(ros_env, tmp_path) -> None:
    b = _bundle(tmp_path / "b")
    png = tmp_path / "v.png"
    r = subprocess.run([str(DEMO), "--bundle", str(b), "--duration", "2", "--lockstep", "--json",
                        "--plot", str(png)], capture_output=True, text=True, timeout=300, env=ros_env)
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert report["ros_domain_id"] == int(ros_env["ROS_DOMAIN_ID"])  # the exported domain, honoured
    for k in ("distance_m", "tracking_error_mps", "falls", "cot"):
        assert k in report, report
    assert report["sim_time_s"] >= 1.9 and png.stat().st_size > 0
    assert not _leftovers(b)


def test_demo_without_bundle_is_one_clear_error(tmp_path) -> None:
    r = subprocess.run([sys.executable, "-c", "import sys; from wow_orin_bringup import demo; "
                        "demo.REPO_ROOT = demo.Path(sys.argv[1]); sys.exit(demo.main([]))", str(tmp_path)],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "serl bundle" in r.stderr and "Traceback" not in r.stderr, r.stderr


BAD_NUMBERS = [["--speed", "nan"], ["--speed", "inf"], ["--speed", "99"], ["--yaw-rate", "nan"],
               ["--yaw-rate", "-1e9"], ["--duration", "0"], ["--duration", "-1"], ["--duration", "nan"],
               ["--domain-id", "-1"], ["--domain-id", "300"], ["--speed", "fast"], ["--plot", "."],
               ["--plot", "v.xyz"], ["--video", "."]]


def test_demo_bad_numbers_one_line_exit_2(tmp_path) -> None:
    for args in BAD_NUMBERS:
        r = subprocess.run([str(DEMO), *args], capture_output=True, text=True, timeout=60, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, (args, r.stderr)
        assert lines[0].startswith("wow-orin-demo: error: ") and args[0] in lines[0], (args, r.stderr)
        assert list(tmp_path.iterdir()) == []


def test_demo_refuses_commands_outside_the_trained_ranges(tmp_path) -> None:
    b = _bundle(tmp_path / "b", {"commands": {"vx": [-0.2, 0.8], "yaw_rate": [-0.5, 0.5]}})
    outside = "is outside the bundle's trained"
    for args, words in ((["--speed", "1.5"], f"--speed 1.5 {outside} vx range [-0.2, 0.8]"),
                        (["--yaw-rate", "-2"], f"--yaw-rate -2 {outside} yaw_rate range [-0.5, 0.5]")):
        r = subprocess.run([str(DEMO), "--bundle", str(b), *args], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stderr.strip() == f"wow-orin-demo: error: {words}", r.stderr
    assert not _leftovers(b)


def test_demo_help_starts_nothing(tmp_path) -> None:
    r = subprocess.run([str(DEMO), "--help"], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode == 0 and "usage: wow-orin-demo" in r.stdout
    assert list(tmp_path.iterdir()) == []


def _children_gone_order(pids: dict[str, int], timeout: float = 30.0) -> dict[str, float]:
    """When each child stopped running (exited or a zombie awaiting its parent)."""
    ended: dict[str, float] = {}
    deadline = time.monotonic() + timeout
    while len(ended) < len(pids) and time.monotonic() < deadline:
        for name, pid in pids.items():
            if name in ended:
                continue
            try:
                gone = psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
            except psutil.NoSuchProcess:
                gone = True
            if gone:
                ended[name] = time.monotonic()
        time.sleep(0.005)
    return ended


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("moment", ["start-up", "walking"])
def test_demo_signal_stops_sim_then_policy(ros_env, tmp_path, moment, sig) -> None:
    b = _bundle(tmp_path / "b")
    p = subprocess.Popen([str(DEMO), "--bundle", str(b), "--duration", "60", "--plot", str(tmp_path / "v.png"),
                          "--domain-id", ros_env["ROS_DOMAIN_ID"]], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=ros_env)
    try:
        demo = psutil.Process(p.pid)
        pids: dict[str, int] = {}
        if moment == "start-up":
            deadline = time.monotonic() + 30
            while not demo.children() and time.monotonic() < deadline:  # policy_node starting
                time.sleep(0.01)
        else:
            deadline = time.monotonic() + 120
            while len(pids) < 2 and time.monotonic() < deadline:
                for c in demo.children():
                    cmd = " ".join(c.cmdline())
                    pids.update({n: c.pid for n in ("sim_node", "policy_node") if f"/{n} " in cmd})
                time.sleep(0.05)
            assert len(pids) == 2, pids
            time.sleep(2.0)  # walking: sim time advancing, /cmd_vel flowing
        p.send_signal(sig)
        ended = _children_gone_order(pids)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 0 and "Traceback" not in out + err, (p.returncode, out, err)
    assert "interrupted: sim_node and policy_node stopped" in err, err
    if pids:
        assert set(ended) == {"sim_node", "policy_node"} and ended["sim_node"] <= ended["policy_node"], ended
    assert not _leftovers(b)
