"""What a robot's programs load: the wire codecs and the safety layer import only the core modules they
need, nothing of the simulator, the policies, the networks or the compiled kernels (a robot's computer
decodes messages at mocap rate next to its base driver, and the safety layer is its last gate)."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

HEAVY = ("torch", "numba", "matplotlib", "formpursuit.sim", "formpursuit.policies", "formpursuit.learn",
         "formpursuit.evaluation", "formpursuit.attackers")


def _loaded(module: str) -> tuple[list[str], list[str]]:
    """The core modules (``formpursuit`` and below) and the heavy ones a fresh process has after importing
    ``module``."""
    code = (f"import sys, {module}; "
            "print(sorted(m for m in sys.modules if m == 'formpursuit' or m.startswith('formpursuit.'))); "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    core, heavy = (ast.literal_eval(line) for line in out.stdout.splitlines())
    return core, heavy


CODECS = ("decoding", "clock", "poses", "commands", "shapes", "shape_rates", "status", "estop",
          "json_payloads", "qos", "topics")
"""Every stream's codec module of the wire contract (``diagnostics`` aside: it reads the core's health
report types, and only nodes that report or judge health import it)."""


def test_the_codecs_load_only_the_episode_words_and_the_signatures() -> None:
    core, heavy = _loaded(", ".join(f"formpursuit_msgs_py.{m}" for m in CODECS))
    assert core == ["formpursuit", "formpursuit.episode", "formpursuit.security", "formpursuit.security.auth",
                    "formpursuit.security.keys"], core  # it was 24 modules, the simulator among them
    assert heavy == [], heavy


def test_the_pose_and_command_codecs_load_nothing_of_the_core() -> None:
    """The streams at mocap and command rate (and their stamps, names and QoS) need no core module at all;
    the package itself imports none of its stream modules."""
    core, heavy = _loaded("formpursuit_msgs_py, formpursuit_msgs_py.poses, formpursuit_msgs_py.commands, "
                          "formpursuit_msgs_py.clock, formpursuit_msgs_py.qos, formpursuit_msgs_py.topics")
    assert core == [], core  # 5 while every codec sat in one module
    assert heavy == [], heavy


def test_the_safety_node_loads_its_gate_the_signatures_the_unicycle_limits_and_the_filter() -> None:
    core, heavy = _loaded("formpursuit_nodes.robot.safety_node")
    # 13 (it was 29, with the simulator and policies): the gate, the signatures, the unicycle limits and the
    # collision filter (robot.bodyguard over world.bodies, which names the configuration only as a type)
    assert core == ["formpursuit", "formpursuit.episode", "formpursuit.robot", "formpursuit.robot.bodyguard",
                    "formpursuit.robot.safety", "formpursuit.security", "formpursuit.security.auth",
                    "formpursuit.security.keys", "formpursuit.world", "formpursuit.world.bodies",
                    "formpursuit.world.compiled", "formpursuit.world.dynamics",
                    "formpursuit.world.unicycle"], core
    assert heavy == [], heavy
