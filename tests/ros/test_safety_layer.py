"""The safety layer over real rclpy (``formpursuit_nodes.robot.safety_node``, ``formpursuit-estop``).

``safety_peers.py scenario`` runs, in one loopback network namespace, a safety node per robot, a stand-in
commander publishing ``(0.08 m/s, 0.5 rad/s)`` on ``/<robot>/cmd_vel_team`` at 15 Hz, and a recorder of every
``/<robot>/cmd_vel`` the safety nodes send; at set times it SIGKILLs the commander, runs ``formpursuit-estop``
or starts a late safety node.  The checks use the header stamps the safety nodes put on their commands (their
ROS clock, the system clock here, the one ``formpursuit-estop`` stamps its messages with too), not sleeps.
They check what the logic guarantees whatever the load: nothing moves before a commander's timeout has
passed or after an e-stop, zeros follow at the node's own rate, motion resumes only after a release. How
*soon* the zero comes (a timer that a loaded machine fires late) is a wall-clock figure, measured by
``bench/bench_ros.py --suites safety``, not asserted here.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

pytestmark = pytest.mark.ros

PEERS = Path(__file__).with_name("safety_peers.py")
CMD_TIMEOUT_S = 0.5
RATE_HZ = 20.0


def _scenario(tmp_path: Path, robots: str, events: list[str], seconds: float,
              until_moving: str = "") -> dict[str, Any]:
    out = tmp_path / "scenario.json"
    spec = ProcessSpec("scenario", [sys.executable, str(PEERS), "scenario", "--robots", robots,
                                    "--cmd-timeout", str(CMD_TIMEOUT_S), "--rate", str(RATE_HZ),
                                    "--seconds", str(seconds), "--until-moving", until_moving,
                                    "--out", str(out), "--events", *events],
                       wait=True, stdout=str(tmp_path / "scenario.log"),
                       stderr=str(tmp_path / "scenario.err"))
    res = run_isolated_group([spec], timeout_s=seconds + 60 + 8 * len(events), grace_s=3.0,
                             env=loopback_env(log_dir=tmp_path / "ros_log"), work_dir=tmp_path)
    log = (tmp_path / "scenario.log").read_text() + (tmp_path / "scenario.err").read_text()
    assert not res.group.timed_out and out.is_file(), log[-4000:]
    data = json.loads(out.read_text())
    data["log"] = log
    return data


def _mine(data: dict[str, Any], robot: str) -> list[tuple[float, float, float]]:
    """``(stamp, v, omega)`` of every command ``robot``'s base received, in arrival order."""
    return [(r[2], r[3], r[4]) for r in data["record"] if r[1] == robot]


def _event_time(data: dict[str, Any], prefix: str) -> float:
    return next(e[0] for e in data["events"] if e[1].startswith(prefix))


def test_sigkill_of_the_commander_gives_zero_after_its_timeout_for_good(tmp_path: Path) -> None:
    data = _scenario(tmp_path, "d0", ["2.0:kill"], seconds=4.0)
    cmds = _mine(data, "d0")
    t_kill = _event_time(data, "kill")
    moving = [c for c in cmds if c[1] != 0.0]
    assert len(moving) > 20, data["log"][-3000:]  # the commander drove the base through the safety layer
    assert all(abs(c[1] - 0.08) < 1e-12 and abs(c[2] - 0.5) < 1e-12 for c in moving)  # forwarded as sent
    last_moving = moving[-1][0]
    after = [c for c in cmds if c[0] > last_moving]
    assert after and all(c[1] == 0.0 and c[2] == 0.0 for c in after)  # once zero, zero for good
    assert after[0][0] > t_kill  # the zeros began only once the commander was dead
    gap = after[0][0] - last_moving
    assert gap > CMD_TIMEOUT_S, gap  # the last command held for its whole timeout, and no longer moved it
    # and it keeps saying zero at its own rate (a base that missed one zero gets the next)
    stamps = [c[0] for c in after]
    assert len(stamps) >= 0.8 * RATE_HZ * (stamps[-1] - stamps[0]), (len(stamps), stamps[-1] - stamps[0])
    assert data["returncodes"]["commander"] == -9
    print(f"SIGKILL of the commander: zero {gap:.3f} s after its last command (cmd_timeout "
          f"{CMD_TIMEOUT_S} s, period {1 / RATE_HZ:.3f} s), then {len(after)} zeros")


@pytest.mark.slow
def test_estop_stops_every_base_until_released(tmp_path: Path) -> None:
    events = ["2.0:estop stop --expect 2", "3.0:estop release --expect 2"]
    data = _scenario(tmp_path, "d0,d1", events, seconds=2.0)
    stop_tool, release_tool = data["tools"]
    assert stop_tool["returncode"] == 0 and "2 subscriber(s)" in stop_tool["output"], stop_tool
    assert release_tool["returncode"] == 0, release_tool
    t_stop, t_release = _estop_stamps(data, "stop")[0], _estop_stamps(data, "release")[0]
    for robot in ("d0", "d1"):
        cmds = _mine(data, robot)
        before = [c for c in cmds if c[0] < t_stop]
        assert sum(c[1] != 0.0 for c in before) > 20, (robot, data["log"][-3000:])  # it moved before
        first_zero = next(c[0] for c in cmds if c[0] >= t_stop and c[1] == 0.0 and c[2] == 0.0)
        held = [c for c in cmds if first_zero <= c[0] < t_release]
        assert held and all(c[1] == 0.0 and c[2] == 0.0 for c in held), robot  # nothing moves until release
        assert len(held) >= 0.8 * RATE_HZ * (t_release - first_zero), (robot, len(held))
        after = [c for c in cmds if c[0] > t_release + 0.5]
        assert sum(c[1] != 0.0 for c in after) > 10, robot  # fresh commands drive it again after release
        reaction = first_zero - t_stop  # how soon: a wall-clock figure, printed here, measured by the bench
        print(f"{robot}: zero {reaction * 1000:.1f} ms after the e-stop was sent; {len(held)} zeros held")


def _estop_stamps(data: dict[str, Any], action: str) -> list[float]:
    """The e-stop messages' own stamps, as the tool printed them."""
    out = []
    for tool in data["tools"]:
        if tool["argv"] and tool["argv"][0] == action:
            out += [float(line.rsplit("stamp ", 1)[1]) for line in tool.get("output", "").splitlines()
                    if "stamp " in line]
    assert out, data["tools"]
    return out


@pytest.mark.slow
def test_a_robots_own_stop_outlasts_the_team_release_and_late_joiners_see_a_held_stop(tmp_path: Path) -> None:
    events = ["1.0:estop stop --robot d1", "1.5:estop stop --hold --expect 0 --discovery 0.5",
              "3.0:safety d2", "4.0:estop release --expect 3"]
    # the scenario ends once d0 and d2 were driven again after the release (bounded): d2 joined late
    data = _scenario(tmp_path, "d0,d1,d2", events, seconds=2.5, until_moving="d0,d2")
    t_own = _estop_stamps(data, "stop")[0]
    t_team = _event_time(data, "estop stop --hold")
    t_release = _estop_stamps(data, "release")[0]
    d0, d1, d2 = (_mine(data, r) for r in ("d0", "d1", "d2"))
    assert any(c[1] != 0.0 for c in d0 if t_own + 0.5 < c[0] < t_team)  # d0 still drives: d1's own stop
    # d1: held from its own stop to the end (how soon its zero came is the bench's figure, not a window here)
    first_zero = next(c[0] for c in d1 if c[0] >= t_own and c[1] == 0.0 and c[2] == 0.0)
    assert first_zero < t_team, (first_zero, t_team)  # its own stop held it, before the team stop was sent
    assert all(c[1] == 0.0 for c in d1 if c[0] >= first_zero)
    assert any(c[1] != 0.0 for c in d0 if c[0] > t_release + 0.5)  # the team release frees d0 ...
    assert not any(c[1] != 0.0 for c in d1 if c[0] > t_release)  # ... but not d1
    # d2's safety node started after the (held) team stop: it never let its base move until the release
    assert d2 and all(c[1] == 0.0 for c in d2 if c[0] < t_release)
    assert any(c[1] != 0.0 for c in d2 if c[0] > t_release + 0.5)
