"""The team as a ROS 2 system: consensus, the ``r_com`` filter, command counts, bad messages, clean stop.

Two multi-process runs, each in one network namespace of its own on loopback:

1. the launcher (``--no-netns`` inside the test's namespace, ``--domain-id`` of the group, ``--record``) with
   6 defenders, the attacker and the simulator, beside a jammer that floods every defender's shape topic with
   malformed, non-finite and unknown-sender estimates.  From the recording: the team still captures; every
   defender kept commanding through the episode, never more often than its 15 Hz schedule allows (counted
   on the commands' own stamps) and at least 5 times per simulated second (a bound a loaded 2-core machine
   meets; the achieved rate is measured by ``bench/bench_ros.py``); the estimates agree more and more (the
   disagreement over time is printed); every ``cmd_vel`` ends on zero; the defenders logged the dropped
   messages; no process is left.
2. two defender nodes (zero policy rate: only negotiation moves their estimates) and a fake third defender
   that broadcasts a far-away estimate, first from beyond ``r_com`` of both (no influence), then from
   within it (a strong pull: the control that shows the filter is what kept it out).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from formpursuit.settings.config import Config
from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
PEERS = Path(__file__).with_name("ros_peers.py")
N = 6


def _pids_with(marker: str) -> list[int]:
    """PIDs of this user's processes whose command line or environment mentions ``marker`` (a unique temp
    path: every process of the run inherits ``ROS_LOG_DIR`` below it)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                proc = Path("/proc", entry)
                text = (proc / "cmdline").read_bytes() + (proc / "environ").read_bytes()
            except OSError:  # gone, or not ours to read
                continue
            if marker.encode() in text:
                found.append(int(entry))
    return found


def _disagreement(thetas: np.ndarray) -> float:
    """Largest distance of any defender's (p_cx, p_cy) from the team's mean [m]."""
    pc = thetas[:, :2]
    return float(np.linalg.norm(pc - pc.mean(axis=0), axis=-1).max())


def test_team_captures_through_bad_messages_agrees_and_stops_clean(tmp_path: Path, cfg: Config) -> None:
    from formpursuit_msgs_py.commands import command_stamp, decode_command
    from formpursuit_msgs_py.shapes import decode_shape_any
    from formpursuit_msgs_py.status import EpisodeState, decode_status
    from formpursuit_msgs_py.topics import EPISODE_STATUS_TOPIC
    from formpursuit_nodes.station.recording import iter_recording

    env = loopback_env(log_dir=tmp_path / "ros_log")
    rec, result = tmp_path / "run.mcap", tmp_path / "result.json"
    launch = ProcessSpec("launch", [sys.executable, "-m", "formpursuit_nodes.launch.launcher", "--no-netns",
                                    "--domain-id", env["ROS_DOMAIN_ID"], "--defenders", str(N),
                                    "--policy", "schedule", "--seed", "0", "--timeout", "30",
                                    "--record", str(rec), "--result-file", str(result), "--grace", "2"],
                         wait=True, stdout=str(tmp_path / "launch.log"), stderr=str(tmp_path / "launch.err"))
    topics = ",".join(f"/d{i}/shape_estimate" for i in range(N))
    jam = ProcessSpec("jam", [sys.executable, str(PEERS), "jam", "--topics", topics, "--seconds", "40",
                              "--out", str(tmp_path / "jam.json")], stderr=str(tmp_path / "jam.err"))
    res = run_isolated_group([launch, jam], timeout_s=100.0, grace_s=2.0, env=env, work_dir=tmp_path)
    log = (tmp_path / "launch.log").read_text()
    assert not res.group.timed_out and res.group.returncodes["launch"] == 0, log[-3000:]
    outcome = json.loads(result.read_text())
    assert outcome["state"] == "captured"
    sim_s = float(outcome["time_s"])  # the episode's length in simulated time
    assert sim_s > 1.0
    sent = json.loads((tmp_path / "jam.json").read_text())["sent"]
    assert min(sent.values()) > 10, sent  # every kind of bad message went out, many times
    for reason in ("length", "version", "finite", "sender"):  # the defenders said why they dropped them
        dropped = [ln for ln in log.splitlines() if ln.startswith("[d") and "dropped" in ln]
        assert any(reason in ln for ln in dropped), (reason, dropped[:10])
    assert not _pids_with(str(tmp_path)), "processes of the run are still alive"

    msgs = list(iter_recording(rec))
    status = [(m.log_time_ns, decode_status(m.decode())) for m in msgs if m.topic == EPISODE_STATUS_TOPIC]
    t_run, s_run = next((t, st.stamp) for t, st in status if st.state is EpisodeState.RUNNING)
    t_end, s_end = next((t, st.stamp) for t, st in status if st.state is EpisodeState.CAPTURED)
    assert t_run < t_end and s_run < s_end
    # Stamps (the status's and each command's) are the nodes' ROS clocks, here one system clock: a command
    # stamped in [s_run, s_end] was sent while the episode ran.  Each defender ticks on a 15 Hz grid with
    # one command per tick, so at most 15 per second of stamps (+2 at the window's edges), whatever the
    # load; and it must keep commanding, at least 5 per simulated second.
    counts: dict[str, int] = {}
    for robot in [*(f"d{i}" for i in range(N)), "a"]:
        raw = [(m.log_time_ns, m.decode()) for m in msgs if m.topic == f"/{robot}/cmd_vel"]
        cmds = [(t, command_stamp(msg), decode_command(msg)) for t, msg in raw]
        assert cmds, robot
        assert cmds[-1][2].v == 0.0 and cmds[-1][2].omega == 0.0, (robot, cmds[-1])  # the final zero
        assert cmds[0][0] < t_run, (robot, "the recording misses the start")  # the recorder said ready
        stamps = [st for _, st, _ in cmds if st is not None and s_run <= st <= s_end]
        counts[robot] = len(stamps)
        if robot != "a":
            assert len(stamps) <= 15.0 * (s_end - s_run) + 2, (robot, len(stamps), s_end - s_run)
            assert len(stamps) >= 5.0 * sim_s, (robot, len(stamps), sim_s)
            assert any(abs(c.v) + abs(c.omega) > 0.0 for _, st, c in cmds
                       if st is not None and s_run <= st <= s_end), robot  # it drove during the episode
    # consensus: the defenders' (own) estimates, as broadcast (the jammer's were never decodable as theirs),
    # in the order recorded and timed by their own stamps
    latest: dict[int, np.ndarray] = {}
    series: list[tuple[float, float]] = []
    for m in msgs:
        if m.topic.endswith("/shape_estimate") and t_run <= m.log_time_ns <= t_end:
            try:
                est = decode_shape_any(m.decode(), known_ids=range(N)).estimate
            except ValueError:
                continue  # a jammed message on the same topic
            latest[est.sender_id] = est.theta
            if len(latest) == N:
                spread = _disagreement(np.stack(list(latest.values())))
                series.append((est.stamp - s_run, spread))
    t, dis = np.array(series).T
    first, last = dis[t < 0.5].mean(), dis[t > t.max() - 1.0].mean()
    print(f"p_c disagreement over the episode ({sim_s:.1f} s simulated): first 0.5 s {first:.3f} m, "
          f"last 1 s {last:.3f} m, max {dis.max():.3f} m; commands per simulated second "
          + ", ".join(f"{k} {v / sim_s:.1f}" for k, v in counts.items()))
    assert last < 0.5 * first, (first, last)


def test_a_defender_beyond_r_com_does_not_pull_the_others(tmp_path: Path, cfg: Config) -> None:
    r_com = cfg.world.r_com  # 4 m
    poses = "d0=0.0,-1.0,0.0;d1=1.0,-1.0,0.0;a=0.0,9.0,-1.57"
    common = ["-p", "team_size:=3", "-p", "policy:=commander", "-p", "wait_for_start:=false",
              "-p", "stale_timeout:=0.5",
              "-p", "trim_f:=0"]  # the r_com rule of plain eq. 3 (trimming would drop the lone third value)
    specs = []
    for i, theta in ((0, "[0.0,0.0,1.57,1.5,0.0]"), (1, "[1.0,0.0,1.57,1.5,0.0]")):
        argv = [sys.executable, "-m", "formpursuit_nodes.robot.defender_node",
                "--ros-args", "-r", f"__ns:=/d{i}",
                "-r", "__node:=defender", "-p", f"id:={i}", *common, "-p", f"initial_theta:={theta}"]
        specs.append(ProcessSpec(f"d{i}", argv, stdout=str(tmp_path / f"d{i}.log"),
                                 stderr=str(tmp_path / f"d{i}.err")))
    far = (14.0, 14.0)  # beyond r_com, but on the field: a broadcast from outside it is dropped (trust.py)
    assert np.hypot(far[0], far[1] + 1.0) > 2 * r_com
    peer = ProcessSpec("far", [sys.executable, str(PEERS), "far", "--robots", poses, "--sender", "2",
                               "--theta", "14.0,14.0,1.57,1.5,0.0", "--far", f"{far[0]},{far[1]}",
                               "--near", "0.5,-0.5", "--far-seconds", "7", "--near-seconds", "3",
                               "--listen", "d0,d1", "--out", str(tmp_path / "far.json")],
                       wait=True, start_delay_s=0.5, stderr=str(tmp_path / "far.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([*specs, peer], timeout_s=40.0, grace_s=2.0, env=env, work_dir=tmp_path)
    assert not res.group.timed_out and res.group.returncodes["far"] == 0, (tmp_path / "far.err").read_text()
    est = json.loads((tmp_path / "far.json").read_text())["estimates"]
    far_phase = [e for e in est if e[1] == "far" and e[0] > 3.0]  # after the nodes are up
    near_phase = [e for e in est if e[1] == "near"]
    assert len(far_phase) > 20 and len(near_phase) > 20, (len(far_phase), len(near_phase))
    pc_far = np.array([e[3:5] for e in far_phase])
    # beyond r_com: the two only negotiate with each other (to their mean (0.5, 0)), never towards (14, 14)
    assert np.abs(pc_far - [0.5, 0.0]).max() < 0.6, pc_far[-3:]
    # within r_com of both: pulled hard towards the third estimate
    pc_near = np.array([e[3:5] for e in near_phase[-6:]])
    assert np.all(pc_near.sum(axis=-1) > 20.0), pc_near
