"""``formpursuit-launch --real``: no simulator; fake vrpn_mocap poses in, TurtleBot3 ``cmd_vel`` out.

A fake motion-capture process (``ros_peers.py mocap``) publishes fixed poses of ``d0``, ``d1`` and ``a`` on
``/vrpn_mocap/<robot>/pose`` (best effort, frame ``world``) and records every ``/<robot>/cmd_vel``; the
launcher in ``--real`` mode (lab scale, ``config/ros_lab.yaml``) runs beside it in one loopback network
namespace.  Commands must arrive from both defenders and the attacker within the lab limits, and each robot's
last command (after the launcher stops) must be zero.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_msgs_py.loopback import ProcessSpec, loopback_env, run_isolated_group

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
PEERS = Path(__file__).with_name("ros_peers.py")


def test_real_mode_drives_bases_from_mocap_without_simulator(tmp_path: Path) -> None:
    out = tmp_path / "mocap.json"
    mocap = ProcessSpec("mocap", [sys.executable, str(PEERS), "mocap", "--robots",
                                  "d0=-0.6,-1.2,0.0;d1=0.6,-1.2,3.0;a=0.0,2.0,-1.57", "--listen", "d0,d1,a",
                                  "--out", str(out), "--seconds", "17"],
                        wait=True, stderr=str(tmp_path / "mocap.err"))
    launch = ProcessSpec("launch", [sys.executable, "-m", "formpursuit_nodes.launch", "--real",
                                    "--defenders", "2", "--config", str(REPO / "config" / "lab.yaml"),
                                    "--params-file", str(REPO / "config" / "ros_lab.yaml"),
                                    "--timeout", "9", "--grace", "2"],
                         wait=True, stdout=str(tmp_path / "launch.log"), stderr=str(tmp_path / "launch.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([mocap, launch], timeout_s=35.0, grace_s=2.0, env=env, work_dir=tmp_path)
    log = (tmp_path / "launch.log").read_text()
    assert res.returncode == 0 and not res.group.timed_out, (res, log[-3000:])
    assert res.group.returncodes["launch"] == 0, log[-3000:]
    assert "[sim]" not in log and "[d0]" in log and "[d1]" in log and "[a]" in log
    assert "real run of 2 defenders stopped" in log
    cmds = json.loads(out.read_text())["cmds"]
    limits = {"d0": (0.1, 1.2), "d1": (0.1, 1.2), "a": (0.15, 2.4)}  # config/ros_lab.yaml
    for robot, (v_max, w_max) in limits.items():
        mine = [c for c in cmds if c[1] == robot]
        assert len(mine) > 30, (robot, len(mine), log[-2000:])
        assert all(abs(c[2]) <= v_max + 1e-9 and abs(c[3]) <= w_max + 1e-9 for c in mine), robot
        assert any(abs(c[2]) + abs(c[3]) > 0.01 for c in mine), (robot, mine[-5:])  # it was driven
        assert mine[-1][2] == 0.0 and mine[-1][3] == 0.0, (robot, mine[-3:])  # final zero on stop
    print(f"--real: {len(cmds)} commands from d0, d1, a; "
          f"max |v| d0 {max(abs(c[2]) for c in cmds if c[1] == 'd0'):.3f} m/s")
