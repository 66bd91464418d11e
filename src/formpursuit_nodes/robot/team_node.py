"""Every defender of a team in one process, as the paper's laptop ran them: one ``DefenderNode`` per robot,
all on one executor.

    python -m formpursuit_nodes.robot.team_node --node-args NODES.json [--executor events|single]

``NODES.json`` is a list with one entry per defender: that node's own ROS arguments (``["--ros-args",
"-r", "__node:=defender", "-r", "__ns:=/d0", "--params-file", "...", "-p", "id:=0", ...]``), the very
arguments the launcher would give the defender's own process (``formpursuit-launch --single-process``
writes the file).  Each node reads only its entry (``use_global_arguments=False``), so the nodes keep
their namespaces, topics and parameters; what they share is the process, the executor and the DDS
participant.  Ticks run one after another on that executor; a slow policy (``expert``) delays the others.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from formpursuit_nodes.kit.spin import run_nodes
from formpursuit_nodes.robot.defender_node import DefenderNode


def load_node_args(path: str | Path) -> list[list[str]]:
    """The per-node argument lists of ``path``; a clear error for anything else."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SystemExit(f"team_node: cannot read --node-args {path}: {exc}") from None
    if (not isinstance(data, list) or not data
            or not all(isinstance(a, list) and all(isinstance(x, str) for x in a) for a in data)):
        raise SystemExit(f"team_node: {path} must hold a non-empty list of lists of strings")
    return data


def main(args: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    ros_at = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    ap = argparse.ArgumentParser(prog="team_node", description=__doc__.split("\n\n")[0])
    ap.add_argument("--node-args", required=True, help="JSON list of each defender's ROS arguments")
    ap.add_argument("--executor", default="events", help="events (C++) or single (Python)")
    ns = ap.parse_args(argv[1:ros_at])
    per_node = load_node_args(ns.node_args)

    def make() -> list[DefenderNode]:
        return [DefenderNode(cli_args=a, use_global_arguments=False) for a in per_node]

    return run_nodes(make, [argv[0], "--executor", ns.executor, *argv[ros_at:]])


if __name__ == "__main__":
    raise SystemExit(main())
