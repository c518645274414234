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

from wow_orin_runtime.argtypes import short

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
    # ROS 1 style aliases still accepted by rosidl.
    "time", "duration",
})


class MsgDefError(LookupError):
    """A message definition could not be found or parsed."""


# ROS 2 interface names (rosidl): a package is lowercase snake_case, a message CamelCase.
PACKAGE_RE = re.compile(r"[a-z][a-z0-9_]{0,99}")
MESSAGE_RE = re.compile(r"[A-Z][A-Za-z0-9_]{0,99}")


def split_type(type_name: object) -> tuple[str, str]:
    """`sensor_msgs/msg/JointState` (or `sensor_msgs/JointState` inside a .msg file) ->
    ("sensor_msgs", "JointState"); anything else is refused, so that a name from a bag or the
    graph can neither walk the filesystem (`../`) nor name an arbitrary Python module."""
    parts = type_name.split("/") if isinstance(type_name, str) else []
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) != 2 or not PACKAGE_RE.fullmatch(parts[0]) or \
            not MESSAGE_RE.fullmatch(parts[1]):
        raise MsgDefError(f"not a ROS 2 message type name (pkg/msg/Name): {short(type_name)}")
    return parts[0], parts[1]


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
    raise MsgDefError(f"no definition for {package}/msg/{name}: no installed package has "
                      f"share/{package}/msg/{name}.msg (AMENT_PREFIX_PATH and {sys.prefix})")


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
    """Python class of a message type by name (no rosidl_runtime_py on PyPI).

    Only an installed ROS interface package is imported: the name must pass `split_type`,
    the package must install `share/<pkg>/msg/<Name>.msg`, must not be a standard-library
    module, and its Python package must have a `msg` subpackage, all checked before the
    import, because importing `<pkg>.msg` first runs `<pkg>/__init__.py` (`this/msg/X`
    would import the module `this`)."""
    import importlib
    import importlib.util

    package, name = split_type(type_name)
    full = f"{package}/msg/{name}"
    if package in sys.stdlib_module_names:
        raise MsgDefError(f"{full} is not a ROS message type: {package} is a Python module")
    find_msg_file(package, name)
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    if not any((Path(d) / "msg" / "__init__.py").is_file() for d in locations):
        raise MsgDefError(f"message type {full} is not installed (no Python package "
                          f"{package}.msg)")
    try:
        module = importlib.import_module(f"{package}.msg")
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise MsgDefError(f"message type {full} is not installed") from exc
    if not isinstance(cls, type) or not hasattr(cls, "get_fields_and_field_types"):
        raise MsgDefError(f"{full} is not a ROS message class")
    return cls
