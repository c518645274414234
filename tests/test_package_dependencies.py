"""Every third-party module a package imports is declared in its package.xml (issue 18), so
`rosdep install --from-paths src` pulls what it can, and the rest is marked pip-only.

A rosdep key is an `<exec_depend>`; a dependency with no rosdep key is a comment
`<!-- pip: NAME -->` (installed from requirements.txt)."""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET

import pytest
from conftest import ROOT

# import name -> (rosdep key | None, pip requirement): one row per third-party module.
DEPENDENCIES: dict[str, tuple[str | None, str]] = {
    "numpy": ("python3-numpy", "numpy"),
    "yaml": ("python3-yaml", "PyYAML"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "tqdm": ("python3-tqdm", "tqdm"),
    "serial": ("python3-serial", "pyserial"),
    "can": ("python3-can", "python-can"),
    "zstandard": ("python3-zstandard", "zstandard"),
    "lz4": ("python3-lz4", "lz4"),
    "psutil": ("python3-psutil", "psutil"),
    "PIL": ("python3-pil", "pillow"),
    "mujoco": ("python3-mujoco-pip", "mujoco"),
    "torch": (None, "torch"),  # the pinned CPU build of requirements.txt, not a distribution's
    "rsl_rl": (None, "rsl-rl-lib"),
    "tensordict": (None, "tensordict"),
    "mcap": (None, "mcap"),
    "mcap_ros2": (None, "mcap-ros2-support"),
    "rosbags": (None, "rosbags"),
    "filterpy": (None, "filterpy"),
    "safetensors": (None, "safetensors"),
    "onnxruntime": (None, "onnxruntime"),
    "imageio_ffmpeg": (None, "imageio-ffmpeg"),
    "ray": (None, "ray"),
    "warp": (None, "warp-lang"),
    "mujoco_warp": (None, "mujoco-warp"),
}
ROS_PACKAGE = re.compile(
    r"^(rclpy|ament_index_python|rcl_interfaces|builtin_interfaces|std_srvs|launch|launch_ros|\w+_msgs)$")
PACKAGES = sorted(p.name for p in (ROOT / "src").iterdir() if (p / "package.xml").exists())


def imported_modules(pkg: str) -> set[str]:
    """Top-level modules the package's own code imports (tests excluded), minus the stdlib."""
    mods: set[str] = set()
    for f in (ROOT / "src" / pkg / pkg).rglob("*.py"):
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.Import):
                mods |= {a.name.split(".")[0] for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
                mods.add(n.module.split(".")[0])
    return mods - set(sys.stdlib_module_names) - {pkg}


def declared(pkg: str) -> tuple[set[str], set[str]]:
    """(exec_depend keys, pip-only names) of a package.xml."""
    text = (ROOT / "src" / pkg / "package.xml").read_text()
    root = ET.fromstring(text)
    keys = {e.text.strip() for tag in ("exec_depend", "depend") for e in root.iter(tag)}
    return keys, set(re.findall(r"<!--\s*pip:\s*([\w.-]+)\s*-->", text))


@pytest.mark.parametrize("pkg", PACKAGES)
def test_every_import_is_declared(pkg: str) -> None:
    keys, pip_only = declared(pkg)
    missing = []
    for mod in sorted(imported_modules(pkg)):
        if mod in PACKAGES or ROS_PACKAGE.match(mod):
            if mod not in keys:
                missing.append(f"<exec_depend>{mod}</exec_depend>")
        elif mod in DEPENDENCIES:
            key, pip = DEPENDENCIES[mod]
            if (key is None and pip not in pip_only) or (key is not None and key not in keys):
                missing.append(f"<exec_depend>{key}</exec_depend>" if key else f"<!-- pip: {pip} -->")
        else:
            missing.append(f"{mod} (not in this test's DEPENDENCIES table: add its rosdep key or pip name)")
    assert not missing, f"src/{pkg}/package.xml lacks: {', '.join(missing)}"


def test_pip_only_dependencies_are_in_requirements() -> None:
    pinned = {re.split(r"[=<>\[ ]", line)[0].lower() for line in (ROOT / "requirements.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#")}
    for pkg in PACKAGES:
        for pip in declared(pkg)[1]:
            assert pip.lower() in pinned, f"{pkg}: pip-only {pip} is not pinned in requirements.txt"
