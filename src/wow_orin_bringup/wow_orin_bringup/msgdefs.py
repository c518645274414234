"""ros2msg schema text for MCAP, built from the installed .msg files.

rosbag2 stores a message's own .msg text followed by every type it depends on, each behind
an 80-character ``=`` separator and a ``MSG: pkg/Type`` line, so that a reader (Foxglove,
mcap-ros2-support, rosbags) can decode the CDR without having the ROS packages installed.
"""

from __future__ import annotations

import os
import re
import sys
from functools import lru_cache
from pathlib import Path

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
    # ROS 1 style aliases still accepted by rosidl.
    "time", "duration",
})


class MsgDefError(LookupError):
    """A message definition could not be found or parsed."""


def split_type(type_name: str) -> tuple[str, str]:
    """`sensor_msgs/msg/JointState` or `sensor_msgs/JointState` -> ("sensor_msgs", "JointState")."""
    parts = type_name.strip("/").split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MsgDefError(f"not a ROS 2 message type name: {type_name!r}")


def _share_dirs() -> list[Path]:
    """Install prefixes' share/ folders: the colcon workspace and the venv holding the wheels."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    seen: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in seen:
            seen.append(share)
    return seen


@lru_cache(maxsize=256)
def find_msg_file(package: str, name: str) -> Path:
    """Path of `<share>/<package>/msg/<name>.msg` in the first prefix that has it."""
    for share in _share_dirs():
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise MsgDefError(f"no definition for {package}/msg/{name} (looked for {name}.msg in "
                      f"{', '.join(str(s / package / 'msg') for s in _share_dirs())})")


def field_types(text: str, package: str) -> list[str]:
    """Complex (non-primitive) field types of a .msg text, as `pkg/Type`, in order."""
    out: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        if "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # constant: TYPE NAME=VALUE
        base = re.sub(r"\[.*?\]$", "", tokens[0])
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        if "/" in base:
            pkg, typ = split_type(base)
        else:
            pkg, typ = package, base
        out.append(f"{pkg}/{typ}")
    return out


@lru_cache(maxsize=128)
def message_definition(type_name: str) -> str:
    """Full ros2msg schema of `type_name` with all dependencies, in rosbag2's layout."""
    package, name = split_type(type_name)
    root = find_msg_file(package, name).read_text()
    deps: dict[str, str] = {}

    def visit(text: str, pkg: str) -> None:
        for dep in field_types(text, pkg):
            if dep in deps:
                continue
            dpkg, dname = split_type(dep)
            deps[dep] = find_msg_file(dpkg, dname).read_text()
            visit(deps[dep], dpkg)

    visit(root, package)
    parts = [root.rstrip("\n") + "\n"]
    for dep, text in deps.items():
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}\n")
    return "".join(parts)


def import_message_class(type_name: str) -> type:
    """Python class of a message type by name (no rosidl_runtime_py on PyPI)."""
    import importlib

    package, name = split_type(type_name)
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise MsgDefError(f"message type {package}/msg/{name} is not installed") from exc
