"""ROS 2 message definition text (``ros2msg``) for MCAP schemas, built from the installed ``.msg`` files.

An MCAP file that ROS 2 tools and Foxglove can decode embeds, per channel, the full definition of its type:
the type's own ``.msg`` text followed by every type it depends on (recursively, each once), each introduced
by a line of 80 ``=`` and a line ``MSG: pkg/Type``:

    <text of geometry_msgs/PoseStamped.msg>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/Header.msg>
    ...

The ``.msg`` files ship with the message packages under ``<prefix>/share/<pkg>/msg/`` (both in the ROS 2
wheels and in an apt installation); ``find_msg_file`` searches the ``AMENT_PREFIX_PATH`` entries, this
interpreter's prefix, and the prefix the package's Python module was installed under.
"""

from __future__ import annotations

import functools
import importlib
import os
import re
import sys
from pathlib import Path
from typing import Any, Final

__all__ = [
    "DEFINITION_SEPARATOR",
    "PRIMITIVE_TYPES",
    "find_msg_file",
    "message_class",
    "message_definition",
    "type_name",
]

DEFINITION_SEPARATOR: Final = "=" * 80
"""Line between two definitions in a dependency-expanded ``ros2msg`` text."""

PRIMITIVE_TYPES: Final = frozenset(
    {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
     "int64", "uint64", "string", "wstring"}
)

_FIELD = re.compile(r"^\s*([A-Za-z][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+\w+")


def type_name(msg_type: Any) -> str:
    """``pkg/msg/Type`` of a message class or instance (e.g. ``geometry_msgs/msg/PoseStamped``)."""
    cls = msg_type if isinstance(msg_type, type) else type(msg_type)
    pkg = cls.__module__.split(".")[0]
    return f"{pkg}/msg/{cls.__name__}"


def _split(name: str) -> tuple[str, str]:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``(pkg, Type)``."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {name!r} (expected pkg/Type or pkg/msg/Type)")


def message_class(name: str) -> Any:
    """The Python class of message type ``name`` (``pkg/msg/Type`` or ``pkg/Type``)."""
    pkg, typ = _split(name)
    module = importlib.import_module(f"{pkg}.msg")
    return getattr(module, typ)


def _prefixes(pkg: str) -> list[Path]:
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out.append(Path(sys.prefix))
    try:
        module = importlib.import_module(pkg)
    except ImportError:
        module = None
    if module is not None and getattr(module, "__file__", None):
        here = Path(module.__file__).resolve()  # type: ignore[arg-type]
        out.extend(here.parents)  # <prefix>/lib/pythonX.Y/site-packages/<pkg>/__init__.py
    return out


@functools.cache
def find_msg_file(pkg: str, typ: str) -> Path:
    """Path of ``share/<pkg>/msg/<typ>.msg`` under one of the install prefixes; ``FileNotFoundError``."""
    for prefix in _prefixes(pkg):
        path = prefix / "share" / pkg / "msg" / f"{typ}.msg"
        if path.is_file():
            return path
    raise FileNotFoundError(f"{pkg}/msg/{typ}.msg not found under any install prefix (share/{pkg}/msg)")


def _dependencies(pkg: str, text: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, as ``pkg/Type``, in order of appearance."""
    deps: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0]
        m = _FIELD.match(line)
        if m is None:
            continue
        base = m.group(1)  # a constant ("int32 X=1") has a primitive type and is skipped below
        if base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            dep_pkg, dep_typ = _split(base)
        elif base == "Header":
            dep_pkg, dep_typ = "std_msgs", "Header"
        else:
            dep_pkg, dep_typ = pkg, base
        dep = f"{dep_pkg}/{dep_typ}"
        if dep not in deps:
            deps.append(dep)
    return deps


@functools.cache
def message_definition(name: str) -> str:
    """Dependency-expanded ``ros2msg`` definition of ``name`` (``pkg/msg/Type``, ``pkg/Type`` or a class).

    Dependencies are listed depth-first in order of first appearance, each once.
    """
    if not isinstance(name, str):
        name = type_name(name)
    pkg, typ = _split(name)
    root = find_msg_file(pkg, typ).read_text()
    parts = [root.rstrip("\n") + "\n"]
    seen = {f"{pkg}/{typ}"}

    def visit(dep_pkg: str, text: str) -> None:
        for dep in _dependencies(dep_pkg, text):
            if dep in seen:
                continue
            seen.add(dep)
            d_pkg, d_typ = _split(dep)
            dep_text = find_msg_file(d_pkg, d_typ).read_text()
            parts.append(f"{DEFINITION_SEPARATOR}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}\n")
            visit(d_pkg, dep_text)

    visit(pkg, root)
    return "".join(parts)
