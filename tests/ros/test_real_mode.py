"""``formpursuit-launch --real``: no simulator; fake vrpn_mocap poses in, TurtleBot3 ``cmd_vel`` out.

The referee node judges the (fixed) mocap poses: a timeout, or a capture when the attacker stands within
``r_cap`` of a defender; ``--no-referee`` runs the robots until ``--timeout``.

A fake motion-capture process (``ros_peers.py mocap``) publishes fixed poses of ``d0``, ``d1`` and ``a`` on
``/vrpn_mocap/<robot>/pose`` (best effort, frame ``world``) and records every ``/<robot>/cmd_vel``; the
launcher with a real roster (lab scale, ``config/rosters/lab_real.yaml``) runs beside it in one loopback
network namespace. Commands must arrive from both defenders and the attacker within the lab limits, and each
robot's last command (after the launcher stops) must be zero. The checks are about order and outcome, never
about how late a loaded machine is: the referee announces the start only after every robot is ready, calls
the timeout no earlier than the episode's length, and the robots hold still after the end (how late the 30
Hz judge calls it is measured by ``bench/bench_ros.py --suites referee``).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
PEERS = Path(__file__).with_name("ros_peers.py")


LAB_LIMITS = {"d0": (0.1, 1.2), "d1": (0.1, 1.2), "a": (0.15, 2.4)}
"""Top speeds of config/lab.yaml, turn rates of config/rosters/lab_real.yaml."""
REAL_ROSTER = str(REPO / "config" / "rosters" / "lab_real.yaml")


def _real_run(tmp_path: Path, robots: str, *extra: str, timeout_s: float = 9.0,
              late: str = "", roster: str = REAL_ROSTER) -> tuple[int, str, list]:
    """Fake mocap (fixed poses) + ``formpursuit-launch --real`` with 2 defenders in one loopback namespace;
    returns the launcher's exit status, its log and every recorded command ``[t, robot, v, omega]``."""
    out = tmp_path / "mocap.json"
    mocap = ProcessSpec("mocap", [sys.executable, str(PEERS), "mocap", "--robots", robots, "--late", late,
                                  "--listen", "d0,d1,a", "--out", str(out), "--seconds", str(timeout_s + 12)],
                        wait=True, stderr=str(tmp_path / "mocap.err"))
    from formpursuit.security.keys import init_keys

    keys = tmp_path / "keys"
    if not keys.is_dir():
        init_keys(keys, ["d0", "d1", "a", "ref"])  # --real authenticates the team's messages
    launch = ProcessSpec("launch", [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
                                    "--roster", roster, "--keys", str(keys), "--defenders", "2",
                                    "--timeout", str(timeout_s), "--grace", "2", *extra],
                         wait=True, stdout=str(tmp_path / "launch.log"), stderr=str(tmp_path / "launch.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([mocap, launch], timeout_s=timeout_s + 35, grace_s=2.0, env=env,
                             work_dir=tmp_path)
    log = (tmp_path / "launch.log").read_text()
    assert not res.group.timed_out, (res, log[-3000:])
    assert res.group.returncodes["mocap"] == 0, (tmp_path / "mocap.err").read_text()[-2000:]
    assert "[sim]" not in log and "[d0]" in log and "[d1]" in log and "[a]" in log
    return res.group.returncodes["launch"], log, json.loads(out.read_text())["cmds"]


def _check_commands(cmds: list, log: str) -> None:
    for robot, (v_max, w_max) in LAB_LIMITS.items():
        mine = [c for c in cmds if c[1] == robot]
        assert len(mine) > 30, (robot, len(mine), log[-2000:])
        assert all(abs(c[2]) <= v_max + 1e-9 and abs(c[3]) <= w_max + 1e-9 for c in mine), robot
        assert any(abs(c[2]) + abs(c[3]) > 0.01 for c in mine), (robot, mine[-5:])  # it was driven
        assert mine[-1][2] == 0.0 and mine[-1][3] == 0.0, (robot, mine[-3:])  # final zero on stop


def _ref_lines(log: str) -> list[str]:
    return [ln for ln in log.splitlines() if ln.startswith("[ref]")]


@pytest.mark.slow
def test_real_mode_referee_starts_the_robots_and_calls_the_timeout(tmp_path: Path) -> None:
    timeout_s = 9.0
    robots = "d0=-0.6,-1.2,0.0;d1=0.6,-1.2,3.0;a=0.0,2.0,-1.57"
    rc, log, cmds = _real_run(tmp_path, robots, timeout_s=timeout_s)
    ref = _ref_lines(log)
    order = [next((k for k, ln in enumerate(ref) if text in ln), None)
             for text in ("every robot is ready (fresh pose, node up)", "episode running", "episode timeout")]
    assert None not in order and order == sorted(order), ref  # ready, then running, then the timeout
    ends = re.findall(r"episode timeout at t = ([0-9.]+) s", log)
    assert len(ends) == 1 and float(ends[0]) >= timeout_s, log[-3000:]  # never before the episode's length
    for robot in ("d0", "d1", "a"):  # every robot saw the start and the end, in that order
        mine = [ln for ln in log.splitlines() if ln.startswith(f"[{robot}]")]
        seen = [next((k for k, ln in enumerate(mine) if text in ln), None)
                for text in ("episode running", "episode ended: timeout", "final zero command")]
        assert None not in seen and seen == sorted(seen), (robot, mine[-10:])
    assert "formpursuit-launch: timeout" in log and "real run" in log
    assert rc == 1, log[-3000:]  # not captured
    _check_commands(cmds, log)
    print(f"--real (referee): timeout called at t = {float(ends[0]):.2f} s of {timeout_s:g} s; {len(cmds)} "
          f"commands from d0, d1, a; max |v| d0 {max(abs(c[2]) for c in cmds if c[1] == 'd0'):.3f} m/s")


def test_real_mode_referee_decides_a_capture_and_the_exit_status(tmp_path: Path) -> None:
    # the attacker stands 0.15 m from d1 (r_cap 0.2 m at lab scale): captured as soon as the episode starts.
    # d1 is tracked as the mocap body tb3_1 (the roster says so): every node must read d1's pose there
    slow_start = tmp_path / "slow_start.yaml"  # time for the fake mocap to hear every cmd_vel before the end
    slow_start.write_text("/**/referee:\n  ros__parameters:\n    start_delay: 3.0\n")
    roster = tmp_path / "roster.yaml"
    roster.write_text(f"config: {REPO / 'config' / 'lab.yaml'}\n"
                      f"params_files: [{REPO / 'config' / 'ros_lab.yaml'}]\n"
                      "defaults:\n  all: {backend: real, base: burger}\n  defender: {omega_max: 1.2}\n"
                      "  attacker: {omega_max: 2.4}\nrobots:\n  d0: {role: defender, radius: 0.12}\n"
                      "  d1: {role: defender, body: tb3_1}\n  a: {role: attacker}\n")
    result_file = tmp_path / "result.json"
    rc, log, cmds = _real_run(tmp_path, "d0=-0.6,-1.2,0.0;tb3_1=0.6,-1.2,3.0;a=0.6,-1.05,-1.57",
                              "--params-file", str(slow_start), "--result-file", str(result_file),
                              roster=str(roster))
    assert "episode captured at t = " in log and "d1 within 0.150 m" in log, log[-3000:]
    assert "formpursuit-launch: captured" in log and "capturer 1" in log
    assert rc == 0, log[-3000:]
    # the summary's bodies, judged from the mocap poses: d0 with the roster's own radius, the others the
    # configuration's Burgers; the attacker inside d1's body is the capture, not a contact
    result = json.loads(result_file.read_text())
    assert result["contacts"] == {"defender_defender": 0, "wall": 0, "attacker": 0, "from": "poses"}
    sep = result["separation"]
    assert sep["radii"] == {"d0": 0.12, "d1": 0.105, "a": 0.105}
    assert sep["min_gap_pair"] == ["d1", "a"] and sep["defenders_min_centre_pair"] == ["d0", "d1"]
    # fixed poses: the figures are the fake mocap's coordinates up to float64 rounding
    assert sep["min_centre_m"] == pytest.approx(0.15, abs=1e-9)
    assert sep["min_gap_m"] == pytest.approx(0.15 - 0.21, abs=1e-9)
    assert sep["defenders_min_gap_m"] == pytest.approx(1.2 - 0.225, abs=1e-9)
    assert sep["min_wall_gap_m"] == pytest.approx(2.5 - 1.2 - 0.12, abs=1e-9)  # d0, 1.2 m from the -y wall
    for robot in LAB_LIMITS:
        mine = [c for c in cmds if c[1] == robot]
        assert mine and mine[-1][2] == 0.0 and mine[-1][3] == 0.0, (robot, mine[-3:])


@pytest.mark.slow
def test_real_mode_without_referee_drives_bases_until_the_timeout(tmp_path: Path) -> None:
    rc, log, cmds = _real_run(tmp_path, "d0=-0.6,-1.2,0.0;d1=0.6,-1.2,3.0;a=0.0,2.0,-1.57", "--no-referee")
    assert rc == 0, log[-3000:]
    assert "[ref]" not in log and "real run of 2 defenders stopped" in log
    _check_commands(cmds, log)


@pytest.mark.slow
def test_real_mode_referee_holds_the_start_while_a_robot_is_unhealthy(tmp_path: Path) -> None:
    # the attacker's mocap body appears 3 s after its node reported "no pose" (ERROR) on /diagnostics (the
    # fake mocap hears that report too: counted from it, not from the clock, so a machine that brings the
    # nodes up late still shows it); the defenders miss it; the referee holds the start and says why, then
    # starts once every report is healthy (the attacker stands 0.15 m from d1: captured as soon as it runs)
    slow_start = tmp_path / "slow_start.yaml"
    slow_start.write_text("/**/referee:\n  ros__parameters:\n    start_delay: 3.0\n")
    rc, log, cmds = _real_run(tmp_path, "d0=-0.6,-1.2,0.0;d1=0.6,-1.2,3.0;a=0.6,-1.05,-1.57",
                              "--params-file", str(slow_start), late="a=3", timeout_s=9.0)
    ref = _ref_lines(log)
    holds = [k for k, ln in enumerate(ref) if "holding the start" in ln]
    ready = next((k for k, ln in enumerate(ref) if "every robot is ready" in ln), None)
    running = next((k for k, ln in enumerate(ref) if "episode running" in ln), None)
    assert holds and ready is not None and running is not None, ref
    assert max(holds) < ready < running, ref
    # (on a loaded machine the defenders' nodes may still be coming up then, and are named first)
    assert any("not ready: " in ref[k] and "a (no fresh pose)" in ref[k] for k in holds), ref
    # the health reports hold the start too: the attacker's node reports that it has no pose. The referee
    # says each new reason at once (a repeated one every 2 s), so the hold lines show the attacker's report
    # whatever order the three processes' reports arrive in; which other reports a line names (the
    # defenders' first reports, whether they hear each other yet) depends on that order, so not checked
    holding = " ".join(ref[k] for k in holds)
    assert "unhealthy: " in holding and "a: no pose of a yet" in holding, ref
    assert "health reports" in ref[ready]
    assert rc == 0 and "formpursuit-launch: captured" in log, log[-3000:]
    t_first_att = min(c[0] for c in cmds if c[1] == "a")
    moving = [c for c in cmds if c[1] in ("d0", "d1") and abs(c[2]) + abs(c[3]) > 0.0]
    assert all(c[0] > t_first_att for c in moving)  # nothing moved before the attacker was seen
