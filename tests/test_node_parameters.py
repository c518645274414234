"""Node parameters mean what they say: every declared parameter of every node, changed while
the node runs, is either applied at once or refused as read-only with the reason (one test
per declared parameter); an override the node does not declare is named in one warning line,
and refused by hw_node; words before --ros-args are refused with the command that works;
`--help` lists every parameter (type, default, bounds, meaning) from the one declaration
without loading torch, MuJoCo or rclpy."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from conftest import installed_exe, ros_variables
from diagnostic_msgs.msg import DiagnosticArray
from policy_util import make_bundle, start, stop
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger

from wow_orin_hil.plant_node import PARAMETERS as HIL_PLANT
from wow_orin_hw.imu_params import IMU_PARAMETERS as IMU
from wow_orin_hw.params import PARAMETERS as HW
from wow_orin_hw.vn100_emulator import Vn100Emulator
from wow_orin_policy.node_parameters import PARAMETERS as POLICY
from wow_orin_runtime.parameters import Param
from wow_orin_sim.node_parameters import PARAMETERS as SIM

TABLES = {"sim_node": ("wow_orin_sim", SIM), "hw_node": ("wow_orin_hw", HW), "imu_node": ("wow_orin_hw", IMU),
          "hil_plant": ("wow_orin_hil", HIL_PLANT),
          "policy_node": ("wow_orin_policy", POLICY)}  # policy last: test_undeclared_* reads its log
NODE_NAMES = {"hil_plant": "wow_orin_hil"}  # the node's name where it is not the executable's
# Where each executable's parameter table is documented: (file, its section's heading).
PARAMETER_DOCS = {"hil_plant": ("src/wow_orin_hil/README.md", "## hil_plant parameters")}
ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "mujoco", "rclpy")


class ParamClient:
    """A client in the node's domain: set/get parameters, call Trigger services, record diagnostics."""

    def __init__(self, domain: int, node_name: str) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("param_test_client", context=self.ctx)
        self.params = AsyncParameterClient(self.node, node_name)
        self.diag: list[dict[str, str]] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def _on_diag(self, m: DiagnosticArray) -> None:
        for st in m.status:
            self.diag.append({"name": st.name, "message": st.message, **{kv.key: kv.value for kv in st.values}})

    def _result(self, fut, what: str, timeout: float = 20.0):
        t0 = time.monotonic()
        while not fut.done():
            assert time.monotonic() - t0 < timeout, f"timed out: {what}"
            time.sleep(0.01)
        return fut.result()

    def ready(self, timeout: float = 60.0) -> None:
        assert self.params.wait_for_services(timeout_sec=timeout), "parameter services never came up"

    def set(self, name: str, value) -> tuple[bool, str]:
        r = self._result(self.params.set_parameters([Parameter(name, value=value)]), f"set {name}")
        return r.results[0].successful, r.results[0].reason

    def get(self, name: str):
        r = self._result(self.params.get_parameters([name]), f"get {name}")
        v = parameter_value_to_python(r.values[0])
        return list(v) if type(v).__name__ == "array" else v

    def trigger(self, service: str) -> Trigger.Response:
        cli = self.node.create_client(Trigger, service)
        assert cli.wait_for_service(timeout_sec=20.0), service
        return self._result(cli.call_async(Trigger.Request()), service)

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=10.0)
        self.thread.join(timeout=10.0)  # spin has returned: the context may go (a loaded machine)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _args(params: dict) -> list[str]:
    return [f"{k}:={json.dumps(v) if isinstance(v, bool | list) else v}" for k, v in params.items()]


class Nodes:
    """One node running at a time, each in its own domain, started when a test first asks
    for it (the tests come grouped by node, so each node starts once)."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.exe = ""
        self.output = ""  # the last stopped node's output
        self.proc: subprocess.Popen | None = None
        self.client: ParamClient | None = None
        self.emu: Vn100Emulator | None = None  # imu_node's device, on a pty

    def get(self, exe: str) -> ParamClient:
        if exe != self.exe:
            self.close()
            env = {**os.environ, **ros_variables(f"{__name__}::{exe}", first_domain=101)}
            bundle = str(make_bundle(self.tmp / "b")) if exe == "policy_node" else ""
            if exe == "imu_node":
                self.emu = Vn100Emulator(rate_hz=50.0).start()
            extra = {"policy_node": {"bundle": bundle, "bundel": bundle, "sensor_timout": 0.2},  # two misspelt
                     "hw_node": {"emulate": True}, "sim_node": {"real_time_factor": 0.5},
                     "imu_node": {"port": self.emu.path if self.emu else "", "rate_hz": 50.0},
                     "hil_plant": {"bus_config_out": str(self.tmp / "hil_bus.yaml"),
                                   "imu_link": str(self.tmp / "hil_imu")}}[exe]
            self.exe, self.proc = exe, start(installed_exe(TABLES[exe][0], exe), env, *_args(extra))
            self.client = ParamClient(int(env["ROS_DOMAIN_ID"]), f"/{NODE_NAMES.get(exe, exe)}")
            self.client.ready()
        assert self.client is not None
        return self.client

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.proc is not None:
            self.output = stop(self.proc)
            assert "Traceback" not in self.output, self.output[-3000:]
        if self.emu is not None:
            self.emu.stop()
        self.proc = self.client = self.emu = None
        self.exe = ""


@pytest.fixture(scope="module")
def nodes(tmp_path_factory) -> Iterator[Nodes]:
    n = Nodes(tmp_path_factory.mktemp("params"))
    try:
        yield n
    finally:
        n.close()


def _all_parameters() -> list[tuple[str, str]]:
    return [(exe, p.name) for exe, (_, table) in TABLES.items() for p in table]


def _changed(p):
    """The value sent: a flipped bool, else the default (a read-only one refuses any value)."""
    return (not p.default) if p.kind is bool else p.default


@pytest.mark.parametrize(("exe", "name"), _all_parameters(), ids=[f"{e}.{n}" for e, n in _all_parameters()])
def test_runtime_change_is_applied_or_refused_as_read_only(nodes, exe, name) -> None:
    client = nodes.get(exe)
    p: Param = TABLES[exe][1][name]
    before = client.get(name)
    value = _changed(p)
    ok, reason = client.set(name, value)
    if not p.dynamic:
        assert not ok, f"{exe} accepted a change of the read-only {name}"
        assert "read-only" in reason and name in reason and "restart" in reason, reason
        assert client.get(name) == before
        if (exe, name) == ("hw_node", "temperature_limit_c"):  # the case: it answered successful
            ok, reason = client.set(name, 40.0)
            assert not ok and "motors may be powered" in reason and client.get(name) == 85.0, reason
        return
    assert ok, reason
    assert client.get(name) == value
    if p.kind in (int, float) and p.hi is not None:  # out of bounds: refused, value kept
        ok, reason = client.set(name, float(p.hi) * 10 + 1)
        assert not ok and name in reason and "must be in" in reason, reason
        assert client.get(name) == value
    _applied(exe, name, client)


def test_undeclared_override_is_one_warning_naming_it(nodes) -> None:
    """`-p bundel:=...` beside the real bundle: one warning naming it (and the likely name);
    the node ran on (it answered the parameter tests)."""
    nodes.get("policy_node")
    nodes.close()
    lines = [ln for ln in nodes.output.splitlines() if "does not declare" in ln]
    assert len(lines) == 1 and "[WARN]" in lines[0], nodes.output[-3000:]
    assert "'bundel' (did you mean 'bundle'?)" in lines[0] and "'sensor_timout'" in lines[0], lines[0]


def _applied(exe: str, name: str, client: ParamClient) -> None:
    """The behaviour behind each dynamic parameter, after its change."""
    if exe == "sim_node" and name in ("push_force", "push_duration"):
        assert client.set("push_force", [0.0, 30.0, 0.0])[0] and client.set("push_duration", 0.2)[0]
        msg = client.trigger("/sim_node/push").message
        assert "[0.0, 30.0, 0.0] N for 0.2 s" in msg, msg
        ok, reason = client.set("push_force", [1.0, 2.0])
        assert not ok and "push_force" in reason
    elif exe == "policy_node":
        want = {"max_tilt": "max_tilt", "cmd_vel_timeout": "cmd_vel_timeout"}[name]
        assert client.set(name, 0.25)[0]
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:  # the node reports the value it now uses
            if any(d.get(want) == "0.25" for d in client.diag[-5:]):
                return
            time.sleep(0.05)
        raise AssertionError(f"diagnostics never reported {want} = 0.25: {client.diag[-1:]}")
    else:
        raise AssertionError(f"no behaviour check for the dynamic {exe}.{name}")


def test_bag_tools_name_an_undeclared_override(ros_env, tmp_path) -> None:
    """The bag nodes declare no parameters: an override is one warning, not silence."""
    rec = subprocess.run([str(ROOT / "install" / "bin" / "wow-orin-bag"), "record", "/nothing", "-o",
                          str(tmp_path / "b"), "--max-duration", "0.5", "--ros-args", "-p", "rate:=2"],
                         env=ros_env, capture_output=True, text=True, timeout=60)
    assert rec.returncode == 0, rec.stderr
    lines = [ln for ln in (rec.stdout + rec.stderr).splitlines() if "does not declare" in ln]
    assert len(lines) == 1 and "'rate'" in lines[0], rec.stdout + rec.stderr


@pytest.mark.parametrize(("exe", "override", "named"), [
    ("hw_node", "temperature_limt_c:=40", "'temperature_limt_c' (did you mean 'temperature_limit_c'?)"),
    ("imu_node", "mounting_rp:=[0.0, 0.0, 0.0]", "'mounting_rp' (did you mean 'mounting_rpy'?)")])
def test_hardware_nodes_refuse_an_undeclared_override(ros_env, exe, override, named) -> None:
    """A misspelt limit (or IMU frame) on a hardware node must not run with the default:
    exit 2, one line, before any port opens."""
    bus = ["-p", "emulate:=true"] if exe == "hw_node" else []
    r = subprocess.run([installed_exe("wow_orin_hw", exe), "--ros-args", *bus, "-p", override], env=ros_env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{exe}: error:"), r.stderr
    assert named in lines[0], lines[0]
    assert "[INFO]" not in r.stdout + r.stderr  # no bus or port opened


@pytest.mark.parametrize("exe", list(TABLES))
def test_arguments_before_ros_args_are_refused_with_the_fix(ros_env, exe) -> None:
    """`sim_node -p bundle:=DIR` (no --ros-args) printed rcl's deprecation line and ran the
    default design: now exit 2, one line showing the command that works."""
    r = subprocess.run([installed_exe(TABLES[exe][0], exe), "-p", "bundle:=/tmp/nowhere"], env=ros_env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"{exe}: error:") and f"{exe} --ros-args -p bundle:=/tmp/nowhere" in lines[0]


@pytest.mark.parametrize("exe", list(TABLES))
def test_help_lists_every_parameter_from_the_declaration(exe) -> None:
    pkg, table = TABLES[exe]
    r = subprocess.run([installed_exe(pkg, exe), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    for p in table:
        kind = "float[]" if p.kind is list else p.kind.__name__
        line = next((ln for ln in r.stdout.splitlines() if ln.startswith(f"  {p.name} (")), "")
        assert line.startswith(f"  {p.name} ({kind}, default "), (p.name, r.stdout)
        if p.lo is not None or p.hi is not None or p.choices:
            assert p.limits() in line, (p.name, line)
        assert p.desc in r.stdout, p.name


@pytest.mark.parametrize("exe", list(TABLES))
def test_help_loads_neither_torch_nor_mujoco_nor_rclpy(exe) -> None:
    """Why policy_node --help took 3.2 s: torch loaded first. The entry point answers from
    the declaration module alone (timings: benchmarks/node_help.py)."""
    pkg = TABLES[exe][0]
    code = (f"import sys; sys.argv = [{exe!r}, '--help']; from {pkg}.entry import {exe} as main; "
            f"code = main(); print(sorted(m for m in {HEAVY!r} if m in sys.modules)); sys.exit(code)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout[-300:]


def test_defaults_in_bounds() -> None:
    """Each table's defaults pass its own checks (a default outside its bounds would make
    the node refuse its own start)."""
    for _, table in TABLES.values():
        for p in table:
            if p.kind is not str or p.choices:
                assert p.check(p.default) == (list(p.default) if p.kind is list else p.default), p.name
            assert not (isinstance(p.default, float) and not math.isfinite(p.default)), p.name


@pytest.mark.parametrize("exe", list(TABLES))
def test_docs_list_every_declared_parameter(exe) -> None:
    """The documented table of each node (docs/interfaces.md, or its package README) names
    every parameter the node declares."""
    doc, heading = PARAMETER_DOCS.get(exe, ("docs/interfaces.md", f"### {exe} parameters"))
    text = (ROOT / doc).read_text()
    section = text.split(heading, 1)[1].split("\n## ", 1)[0].split("\n### ", 1)[0]
    missing = [p.name for p in TABLES[exe][1] if f"`{p.name}`" not in section]
    assert not missing, f"{doc}, {exe}: {missing}"
