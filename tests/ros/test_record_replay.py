"""Recording (``formpursuit-launch --record``), replay (``formpursuit_nodes.station.replay``) and plot-run.

One short launcher run (3 defenders, schedule policy, 4 s episode) is recorded once per module; the tests
then read the MCAP file with mcap's reader, decode it both with rclpy and with mcap-ros2-support's own
decoder (which parses the embedded ``ros2msg`` definitions), replay its mocap poses to a subscriber inside one
loopback network namespace, and plot it.  The replay is checked by what arrives (every pose the recorded
one, in order, with the recorded spacing of stamps); how closely its wall-clock pacing follows the
recording is measured by ``bench/bench_ros.py --suites replay``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("mcap_ros2")

from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

pytestmark = pytest.mark.ros

N = 3
PEERS = Path(__file__).with_name("ros_peers.py")
EXPECTED_TYPES = {
    "/formpursuit/episode_status": "std_msgs/msg/String",
    **{f"/vrpn_mocap/{r}/pose": "geometry_msgs/msg/PoseStamped" for r in ("d0", "d1", "d2", "a")},
    **{f"/{r}/cmd_vel": "geometry_msgs/msg/TwistStamped" for r in ("d0", "d1", "d2", "a")},
    **{f"/d{i}/shape_estimate": "std_msgs/msg/Float64MultiArray" for i in range(N)},
}


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("record")
    path = folder / "run.mcap"
    argv = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
            "--defenders", str(N), "--policy", "schedule",
            "--seed", "0", "--timeout", "4", "--record", str(path),
            "--result-file", str(folder / "result.json"), "--grace", "2"]
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    with open(folder / "launch.log", "w") as log:
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    text = (folder / "launch.log").read_text()
    assert proc.returncode in (0, 1), text[-3000:]  # captured or not: both are complete runs
    assert path.is_file(), text[-3000:]
    return path


def test_msg_definitions_are_complete_and_parse() -> None:
    from mcap_ros2._dynamic import generate_dynamic

    from formpursuit_msgs_py.msgdefs import DEFINITION_SEPARATOR, message_definition

    pose = message_definition("geometry_msgs/msg/PoseStamped")
    headers = [line for line in pose.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Pose",
                       "MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion"]
    assert pose.count(DEFINITION_SEPARATOR + "\nMSG: ") == len(headers)
    for name in ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped", "geometry_msgs/msg/Twist",
                 "std_msgs/msg/Float64MultiArray", "std_msgs/msg/String", "rosgraph_msgs/msg/Clock"):
        decoders = generate_dynamic(name, message_definition(name))  # raises on an incomplete definition
        assert name in decoders or name.replace("/msg/", "/") in decoders


def test_recording_holds_every_topic_and_decodes(recording: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import deserialize_message

    from formpursuit_msgs_py.commands import decode_command
    from formpursuit_msgs_py.msgdefs import message_class
    from formpursuit_msgs_py.poses import decode_pose
    from formpursuit_msgs_py.shapes import decode_shape_any
    from formpursuit_msgs_py.status import decode_status

    with open(recording, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        for topic, type_name in EXPECTED_TYPES.items():
            assert topic in channels, (topic, sorted(channels))
            ch = channels[topic]
            schema = summary.schemas[ch.schema_id]
            assert (schema.name, schema.encoding, ch.message_encoding) == (type_name, "ros2msg", "cdr")
            assert "offered_qos_profiles" in ch.metadata
            assert counts.get(ch.id, 0) > 0, topic
        assert channels["/vrpn_mocap/d0/pose"].metadata["offered_qos_profiles"].count("best_effort") == 1
        states, senders, frames, checked = [], set(), set(), 0
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            msg = deserialize_message(message.data, message_class(schema.name))
            if channel.topic.endswith("/pose"):
                p = decode_pose(msg)
                frames.add(msg.header.frame_id)
                assert (decoded.pose.position.x, decoded.pose.position.y) == (p.x, p.y)
                assert abs(p.x) < 20 and abs(p.y) < 20
            elif channel.topic.endswith("/cmd_vel"):
                c = decode_command(msg)
                assert decoded.twist.linear.x == c.v and np.isfinite(c.omega)
            elif channel.topic.endswith("/shape_estimate"):
                e = decode_shape_any(msg).estimate
                senders.add(e.sender_id)
                assert channel.topic == f"/d{e.sender_id}/shape_estimate"
                assert list(decoded.data) == list(msg.data)
            elif channel.topic == "/formpursuit/episode_status":
                states.append(decode_status(msg).state.value)
                assert decoded.data == msg.data
            checked += 1
    assert checked == sum(counts.values())
    assert frames == {"world"} and senders == set(range(N))
    assert states[0] == "running" and states[-1] in ("captured", "breached", "timeout"), states
    from formpursuit_nodes.station.recording import read_run_info

    info = read_run_info(recording)
    assert info["defenders"] == N and info["policy"] == "schedule" and info["scenario"] == "paper"


@pytest.mark.slow
def test_replay_republishes_poses_in_order_with_their_stamp_spacing(recording: Path, tmp_path: Path) -> None:
    from formpursuit_nodes.station.recording import iter_recording

    topic = "/vrpn_mocap/d0/pose"
    recorded = [m for m in iter_recording(recording, [topic])]
    rec = [(m.log_time_ns * 1e-9, m.decode()) for m in recorded]
    rec_xy = [(msg.pose.position.x, msg.pose.position.y) for _, msg in rec]
    out = tmp_path / "listen.json"
    listener = ProcessSpec("listen", [sys.executable, str(PEERS), "listen", "--topics", topic,
                                      "--kind", "pose", "--out", str(out), "--count", str(len(rec)),
                                      "--max-seconds", "28"],
                           wait=True, stderr=str(tmp_path / "listen.err"))
    replay = ProcessSpec("replay", [sys.executable, "-m", "formpursuit_nodes.station.replay", str(recording),
                                    "--topics", "mocap", "--wait", "10"],
                         wait=True, start_delay_s=0.5, stdout=str(tmp_path / "replay.out"),
                         stderr=str(tmp_path / "replay.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([listener, replay], timeout_s=35.0, grace_s=2.0, env=env, work_dir=tmp_path)
    logs = (tmp_path / "replay.err").read_text() + (tmp_path / "listen.err").read_text()
    assert res.returncode == 0 and not res.group.timed_out, (res, logs)
    assert "published" in (tmp_path / "replay.out").read_text()
    got = json.loads(out.read_text())["messages"]
    assert len(got) >= 0.8 * len(rec), (len(got), len(rec), logs)
    # Match arrivals to recorded poses by stamp: replay shifts every stamp by one constant offset.
    rec_s = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in rec])
    got_s = np.array([g[2] for g in got])
    def matches(j: int) -> int:
        shifted = got_s - got_s[0] + rec_s[j]
        return int(np.isclose(shifted, rec_s[:, None], atol=1e-6, rtol=0).any(axis=0).sum())

    best = max(range(len(rec)), key=matches)
    idx = [int(np.argmin(np.abs(rec_s - (t - got_s[0] + rec_s[best])))) for t in got_s]
    assert np.allclose(rec_s[idx] - rec_s[best], got_s - got_s[0], atol=1e-6)  # spacing of stamps kept
    assert [rec_xy[i] for i in idx] == [(g[3], g[4]) for g in got]  # every pose is the recorded one ...
    assert all(b > a for a, b in itertools.pairwise(idx)), idx  # ... and they arrive in order
    assert all(b >= a for a, b in itertools.pairwise(g[0] for g in got))  # (received one after another)
    t_recv = np.array([g[0] for g in got]) - got[0][0]
    t_rec = np.array([rec[i][0] for i in idx]) - rec[idx[0]][0]
    print(f"replay: {len(got)} of {len(rec)} poses; largest lag behind the recorded timing "
          f"{np.max(np.abs(t_recv - t_rec)):.3f} s")


def test_plot_run_writes_pngs(recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from formpursuit_nodes.station.plot_run import main as plot_main
    from formpursuit_nodes.station.plot_run import trajectories_from_recording

    traj = trajectories_from_recording(recording)
    assert traj.defender_pos.shape[2] == N and traj.theta.shape[-1] == 5
    assert np.all(np.isfinite(traj.theta)) and traj.t[-1] > 3.0
    assert plot_main([str(recording), "--out", str(tmp_path / "plots")]) == 0
    printed = capsys.readouterr().out
    # the paper's points in an open field: no contact stream, no wall; the separations are still figures
    assert "contacts (poses): defender-defender 0, wall 0, attacker (not the capture) 0" in printed, printed
    assert "smallest centre distance" in printed and "wall gap" not in printed
    pngs = sorted((tmp_path / "plots").glob("*.png"))
    assert [p.name for p in pngs] == ["run_episode0000_shape.png", "run_episode0000_trajectories.png"]
    for p in pngs:
        data = p.read_bytes()
        assert len(data) > 10_000 and data[:8] == b"\x89PNG\r\n\x1a\n"


def test_recording_holds_health_reports_and_the_live_view(recording: Path) -> None:
    """``/diagnostics`` carries every robot's and every simulated base's report, the episode started only
    after each robot had reported healthy, and ``/formpursuit/markers`` draws each defender's own estimate:
    its slots on its arc, its own slot, the protected disk and the radii of the run's world."""
    from formpursuit.monitor.health import Level
    from formpursuit.settings.config import load_config
    from formpursuit.world.formation import formation
    from formpursuit_msgs_py.diagnostics import decode_health
    from formpursuit_msgs_py.shapes import decode_shape_any
    from formpursuit_msgs_py.status import decode_status
    from formpursuit_nodes.station.recording import iter_recording

    world = load_config(None, scenario="paper").world
    robots = [f"d{i}" for i in range(N)] + ["a"]
    first_healthy: dict[str, float] = {}
    heard_all: set[str] = set()
    bases: set[str] = set()
    t_running = t_end = None
    running_stamp = float("inf")
    markers = []
    estimates: dict[int, list] = {}
    last_line: dict[str, int] = {}  # each defender's ticks on the last line, as last reported
    kinds = {}
    for m in iter_recording(recording):
        kinds[m.topic] = m.kind
        if m.topic == "/formpursuit/episode_status":
            state = decode_status(m.decode()).state.value
            if state == "running" and t_running is None:
                t_running = m.log_time_ns
                running_stamp = decode_status(m.decode()).stamp
            elif state != "running" and t_end is None:
                t_end = m.log_time_ns
        elif m.topic == "/diagnostics":
            msg = m.decode()
            sent = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            for r in decode_health(msg):
                role = r.value("role")
                assert r.hardware_id in robots and role in ("defender", "attacker", "base"), r
                assert r.message and (r.level is Level.OK) == (r.message == "OK"), r
                if role == "base":
                    bases.add(r.hardware_id)
                    continue
                assert r.name == f"formpursuit/{r.hardware_id}/{role}"
                if r.level < Level.ERROR:
                    first_healthy.setdefault(r.hardware_id, sent)
                    age = float(r.value("pose_age_s") or "nan")
                    assert 0.0 <= age <= 0.5, r  # a healthy report has a fresh pose
                if role == "defender":
                    mates = [x for x in robots[:-1] if x != r.hardware_id]
                    assert r.names("neighbours_expected") == mates
                    ticks = int(r.value("last_line_ticks") or "-1")  # the last line's own values
                    assert r.value("last_line") in ("0", "1") and ticks >= last_line.get(r.hardware_id, 0)
                    last_line[r.hardware_id] = ticks
                    if r.names("neighbours_heard") == mates:
                        heard_all.add(r.hardware_id)
        elif m.topic == "/formpursuit/markers":
            markers.append((m.log_time_ns, m.decode()))
        elif m.topic.endswith("/shape_estimate"):
            e = decode_shape_any(m.decode()).estimate
            estimates.setdefault(e.sender_id, []).append(e)
    assert kinds["/diagnostics"] == "diagnostics" and kinds["/formpursuit/markers"] == "markers"
    assert bases == set(robots)
    assert heard_all == set(robots[:-1])
    assert set(last_line) == set(robots[:-1])
    assert t_running is not None and set(first_healthy) == set(robots), first_healthy
    # The simulator waited for health: every robot's first healthy report was sent (by the stamp of its
    # sender, one clock on this machine) before the simulator stamped "running". The recorder's arrival
    # times cannot show this: its subscriptions are served in no defined order across topics.
    assert all(t < running_stamp for t in first_healthy.values()), (first_healthy, running_stamp)

    assert t_end is not None
    during = [msg for t, msg in markers if t_running < t < t_end]  # the simulator publishes every pose
    assert len(during) > 10
    last = {(mk.ns, mk.id): mk for mk in during[-1].markers}
    disk = last[("protected_disk", 0)]
    assert disk.header.frame_id == "world" and disk.scale.x == pytest.approx(2 * world.rho_p)
    for i in range(N):
        slots = np.array([[p.x, p.y] for p in last[(f"d{i}/slots", 0)].points])
        arc = np.array([[p.x, p.y] for p in last[(f"d{i}/arc", 0)].points])
        own = last[(f"d{i}/own_slot", 0)].pose.position
        assert slots.shape == (N, 2) and np.allclose([own.x, own.y], slots[i])
        assert np.allclose(arc[0], slots[0], atol=1e-9) and np.allclose(arc[-1], slots[-1], atol=1e-9)
        # the slots are those of an estimate the defender published; its circles sit at that estimate's
        # position
        drawn = [e for e in estimates[i] if np.allclose(formation(e.theta, N), slots, atol=1e-9)]
        assert drawn
        for ns, radius in (("capture", world.r_cap), ("comm", world.r_com)):  # flat disks at its position
            disk_i = last[(f"d{i}/{ns}", 0)]
            at = disk_i.pose.position
            assert disk_i.type == disk_i.CYLINDER and disk_i.scale.x == pytest.approx(2 * radius)
            assert any(np.allclose([at.x, at.y], e.position, atol=1e-9) for e in drawn)
    assert ("a", 0) in last
