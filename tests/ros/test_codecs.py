"""The wire contract: codecs round-trip, decoders reject bad messages, warnings are throttled, QoS is as
promised, topic names are valid."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Float64MultiArray, String

from formpursuit_msgs_py import qos, topics
from formpursuit_msgs_py.clock import decode_clock, encode_clock, seconds_to_time, time_to_seconds
from formpursuit_msgs_py.commands import UnicycleCommand, command_stamp, decode_command, encode_command
from formpursuit_msgs_py.contacts import CONTACT_SCHEMA, ContactReport, decode_contact, encode_contact
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason, SafeDecoder, ThrottledWarner
from formpursuit_msgs_py.poses import decode_pose, encode_pose, yaw_from_quaternion
from formpursuit_msgs_py.shape_rates import SHAPE_RATE_LAYOUT_LABEL, decode_shape_rates, encode_shape_rates
from formpursuit_msgs_py.shapes import (
    SHAPE_LAYOUT_LABEL,
    SHAPE_LAYOUT_VERSION,
    SHAPE_MESSAGE_LENGTH,
    ShapeEstimateFilter,
    ShapeIndex,
    decode_shape_estimate,
    encode_shape_estimate,
)
from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, decode_status, encode_status

POSITION = np.array([1.25, -3.5])
THETA = np.array([0.5, -1.0, 0.75, 1.2, -2.0])


class FakeClock:
    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class ListLogger:
    def __init__(self) -> None:
        self.messages: list[str] = []

    def warning(self, message: str, /) -> None:
        self.messages.append(message)


def shape_msg(**overrides: float) -> Float64MultiArray:
    msg = encode_shape_estimate(4, 12.5, POSITION, THETA)
    data = list(msg.data)
    for name, value in overrides.items():
        data[ShapeIndex[name.upper()]] = value
    msg.data = data
    return msg


# ---------------------------------------------------------------------------------------------------- shape
def test_shape_estimate_round_trip() -> None:
    msg = encode_shape_estimate(4, 12.5, POSITION, THETA)
    est = decode_shape_estimate(msg, known_ids={1, 4})
    assert est.sender_id == 4 and isinstance(est.sender_id, int)
    assert est.stamp == 12.5
    assert np.array_equal(est.position, POSITION) and est.position.shape == (2,)
    assert np.array_equal(est.theta, THETA) and est.theta.shape == (5,)
    assert not est.position.flags.writeable and not est.theta.flags.writeable


def test_shape_estimate_layout_is_documented_order_and_labelled() -> None:
    msg = encode_shape_estimate(4, 12.5, POSITION, THETA)
    assert list(msg.data) == [1.0, 4.0, 12.5, *POSITION.tolist(), *THETA.tolist()]
    assert len(msg.data) == SHAPE_MESSAGE_LENGTH == 10
    assert SHAPE_LAYOUT_VERSION == 1
    assert SHAPE_LAYOUT_LABEL == "formpursuit_shape_v1"
    (dim,) = msg.layout.dim
    assert (dim.label, dim.size, dim.stride) == ("formpursuit_shape_v1", 10, 10)
    assert msg.layout.data_offset == 0
    assert [i.name for i in ShapeIndex] == [
        "VERSION",
        "SENDER_ID",
        "STAMP",
        "POS_X",
        "POS_Y",
        "P_CX",
        "P_CY",
        "PHI",
        "ZETA",
        "BETA",
    ]


def test_shape_estimate_accepts_empty_layout() -> None:
    msg = Float64MultiArray(data=list(encode_shape_estimate(0, 0.0, POSITION, THETA).data))
    assert decode_shape_estimate(msg).sender_id == 0


def test_encoder_copies_its_inputs() -> None:
    position = POSITION.copy()
    msg = encode_shape_estimate(1, 1.0, position, THETA)
    position[0] = 99.0
    assert decode_shape_estimate(msg).position[0] == POSITION[0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"position": [1.0, 2.0, 3.0]}, "position"),
        ({"theta": [1.0] * 4}, "theta"),
        ({"theta": [1.0, 2.0, math.nan, 0.0, 0.0]}, "theta"),
        ({"stamp": math.inf}, "stamp"),
        ({"stamp": -1.0}, "stamp"),
        ({"sender_id": -1}, "sender_id"),
        ({"sender_id": 1.5}, "integer"),
        ({"sender_id": True}, "integer"),
    ],
)
def test_encoder_refuses_bad_input(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"sender_id": 1, "stamp": 1.0, "position": POSITION, "theta": THETA}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        encode_shape_estimate(**args)  # type: ignore[arg-type]


def _reason(msg: Float64MultiArray, known_ids: set[int] | None = None) -> DecodeReason:
    with pytest.raises(DecodeError) as info:
        decode_shape_estimate(msg, known_ids)
    assert isinstance(info.value, ValueError)
    assert info.value.detail and str(info.value).startswith(info.value.reason.value)
    return info.value.reason


@pytest.mark.parametrize("length", [0, 9, 11, 20])
def test_decoder_rejects_wrong_length(length: int) -> None:
    msg = Float64MultiArray(data=[1.0] * length)
    assert _reason(msg) is DecodeReason.LENGTH


@pytest.mark.parametrize("version", [0.0, 2.0, 1.5, -1.0, math.nan])
def test_decoder_rejects_wrong_version(version: float) -> None:
    assert _reason(shape_msg(version=version)) is DecodeReason.VERSION


def test_decoder_rejects_wrong_layout_label() -> None:
    msg = shape_msg()
    msg.layout.dim[0].label = "formpursuit_shape_v2"
    assert _reason(msg) is DecodeReason.LAYOUT
    msg = shape_msg()
    msg.layout.data_offset = 1
    assert _reason(msg) is DecodeReason.LAYOUT


@pytest.mark.parametrize("field", [i.name.lower() for i in ShapeIndex if i is not ShapeIndex.VERSION])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_decoder_rejects_non_finite(field: str, value: float) -> None:
    assert _reason(shape_msg(**{field: value})) is DecodeReason.NON_FINITE


@pytest.mark.parametrize("sender", [1.5, -1.0, 0.001, 2.0**31, 1e300])
def test_decoder_rejects_non_integer_sender(sender: float) -> None:
    assert _reason(shape_msg(sender_id=sender)) is DecodeReason.SENDER_NOT_INTEGER


def test_decoder_rejects_unknown_sender() -> None:
    assert _reason(shape_msg(sender_id=7.0), known_ids={1, 2, 4}) is DecodeReason.SENDER_UNKNOWN
    assert _reason(shape_msg(), known_ids=set()) is DecodeReason.SENDER_UNKNOWN
    assert decode_shape_estimate(shape_msg(sender_id=7.0), known_ids=None).sender_id == 7


def test_decoder_rejects_negative_stamp() -> None:
    assert _reason(shape_msg(stamp=-0.5)) is DecodeReason.STAMP


# ---------------------------------------------------------------------------------------------------- filter
def test_filter_returns_none_and_warns_once_per_period_per_reason() -> None:
    clock, logger = FakeClock(), ListLogger()
    decode = ShapeEstimateFilter(logger, known_ids={4}, throttle_period_s=5.0, clock=clock)

    assert decode(shape_msg()) is not None
    for _ in range(3):
        assert decode(shape_msg(version=2.0)) is None
    assert decode(shape_msg(sender_id=9.0)) is None  # another reason: its own throttle
    assert len(logger.messages) == 2
    assert "version" in logger.messages[0] and "sender_unknown" in logger.messages[1]

    clock.t += 4.9
    assert decode(shape_msg(version=2.0)) is None
    assert len(logger.messages) == 2  # still within the period

    clock.t += 0.1  # exactly one period after the first warning
    assert decode(shape_msg(version=2.0)) is None
    assert len(logger.messages) == 3
    assert "3 more like this" in logger.messages[2]

    clock.t += 1.0
    assert decode(shape_msg(sender_id=9.0)) is None  # 6 s after its first warning
    assert len(logger.messages) == 4 and "sender_unknown" in logger.messages[3]
    assert "more like this" not in logger.messages[3]

    assert decode.accepted == 1
    assert decode.rejected == {DecodeReason.VERSION: 5, DecodeReason.SENDER_UNKNOWN: 2}


def test_throttled_warner_is_per_key_and_period_zero_never_suppresses() -> None:
    clock, logger = FakeClock(0.0), ListLogger()
    warner = ThrottledWarner(logger, period_s=2.0, clock=clock)
    assert warner.warn("a", "first a") and warner.warn("b", "first b")
    assert not warner.warn("a", "second a")
    clock.t = 2.0
    assert warner.warn("a", "third a")
    assert logger.messages == ["first a", "first b", "third a (1 more like this in the last 2.0 s)"]
    always = ThrottledWarner(logger, period_s=0.0, clock=clock)
    assert always.warn("x", "1") and always.warn("x", "2")
    with pytest.raises(ValueError):
        ThrottledWarner(logger, period_s=-1.0)


def test_safe_decoder_lets_bugs_propagate() -> None:
    def broken(msg: object) -> int:
        raise KeyError("bug")

    decode = SafeDecoder(broken, ListLogger())
    with pytest.raises(KeyError):
        decode(object())


# ---------------------------------------------------------------------------------------------------- pose
@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.2, math.pi / 2, 3.0, -3.0, math.pi - 1e-9])
def test_pose_round_trip(yaw: float) -> None:
    msg = encode_pose(1234.5, 1.5, -2.25, yaw)
    assert isinstance(msg, PoseStamped) and msg.header.frame_id == "world"
    pose = decode_pose(msg, expected_frame_id="world")
    assert pose.stamp == pytest.approx(1234.5, abs=1e-9)
    assert (pose.x, pose.y) == (1.5, -2.25)
    assert pose.yaw == pytest.approx(yaw, abs=1e-12)


def test_pose_yaw_wraps_and_ignores_quaternion_scale_and_frame_is_parameter() -> None:
    msg = encode_pose(0.0, 0.0, 0.0, 2 * math.pi + 0.5, frame_id="mocap", z=0.3)
    assert msg.header.frame_id == "mocap" and msg.pose.position.z == 0.3
    assert decode_pose(msg).yaw == pytest.approx(0.5)
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = 0.0, 0.0, 3 * q.z, 3 * q.w  # not normalised
    assert decode_pose(msg).yaw == pytest.approx(0.5)


def test_pose_yaw_of_tilted_body_is_its_heading() -> None:
    # Heading 0.7 rad, then a small roll of 0.1 rad about the body x axis: q = q_z(0.7) * q_x(0.1).
    cz, sz, cx, sx = math.cos(0.35), math.sin(0.35), math.cos(0.05), math.sin(0.05)
    x, y, z, w = cz * sx, sz * sx, sz * cx, cz * cx
    assert yaw_from_quaternion(x, y, z, w) == pytest.approx(0.7)


def test_pose_decoder_rejects() -> None:
    msg = encode_pose(1.0, 0.0, 0.0, 0.0)
    with pytest.raises(DecodeError) as info:
        decode_pose(msg, expected_frame_id="map")
    assert info.value.reason is DecodeReason.FRAME
    for attr in ("x", "y", "z"):
        bad = encode_pose(1.0, 0.0, 0.0, 0.0)
        setattr(bad.pose.position, attr, math.nan)
        with pytest.raises(DecodeError) as info:
            decode_pose(bad)
        assert info.value.reason is DecodeReason.NON_FINITE
    bad = encode_pose(1.0, 0.0, 0.0, 0.0)
    bad.pose.orientation.w = math.inf
    with pytest.raises(DecodeError) as info:
        decode_pose(bad)
    assert info.value.reason is DecodeReason.NON_FINITE
    bad.pose.orientation.w = 0.0
    with pytest.raises(DecodeError) as info:
        decode_pose(bad)
    assert info.value.reason is DecodeReason.QUATERNION


def test_pose_encoder_refuses_non_finite() -> None:
    with pytest.raises(ValueError):
        encode_pose(1.0, math.nan, 0.0, 0.0)
    with pytest.raises(ValueError):
        encode_pose(1.0, 0.0, 0.0, math.inf)


# ---------------------------------------------------------------------------------------------------- command
def test_command_round_trip_stamped_and_plain() -> None:
    stamped = encode_command(0.1, -1.2, stamp=3.25, frame_id="base_link")
    assert isinstance(stamped, TwistStamped)
    assert stamped.header.frame_id == "base_link"
    assert command_stamp(stamped) == 3.25
    assert decode_command(stamped) == (0.1, -1.2)
    plain = encode_command(0.22, 2.84, stamped=False)
    assert isinstance(plain, Twist)
    assert decode_command(plain) == UnicycleCommand(v=0.22, omega=2.84)
    assert command_stamp(plain) is None
    t = plain
    assert (t.linear.y, t.linear.z, t.angular.x, t.angular.y) == (0.0, 0.0, 0.0, 0.0)


def test_command_codec_refuses_non_finite() -> None:
    with pytest.raises(ValueError):
        encode_command(math.nan, 0.0)
    bad = Twist()
    bad.angular.z = math.inf
    with pytest.raises(DecodeError) as info:
        decode_command(bad)
    assert info.value.reason is DecodeReason.NON_FINITE


# ---------------------------------------------------------------------------------------------------- stamps
@pytest.mark.parametrize("t", [0.0, 1e-9, 0.5, 1.9999999999, 12.345678901, 1.7e9])
def test_stamp_round_trip(t: float) -> None:
    msg = seconds_to_time(t)
    assert isinstance(msg, Time) and 0 <= msg.nanosec < 1_000_000_000
    assert time_to_seconds(msg) == pytest.approx(t, abs=1e-9, rel=1e-15)
    assert decode_clock(encode_clock(t)) == pytest.approx(t, abs=1e-9, rel=1e-15)


def test_stamp_carries_rounding_into_seconds_and_refuses_bad_values() -> None:
    assert seconds_to_time(1.9999999999) == Time(sec=2, nanosec=0)
    assert time_to_seconds(Time(sec=3, nanosec=250_000_000)) == 3.25
    for bad in (-1.0, math.nan, math.inf, 2.0**31):
        with pytest.raises(ValueError):
            seconds_to_time(bad)


# ---------------------------------------------------------------------------------------------------- rates
def test_shape_rates_round_trip_and_rejections() -> None:
    rates = np.array([0.1, -0.2, 0.05, 0.0, -0.3])
    msg = encode_shape_rates(rates)
    assert msg.layout.dim[0].label == SHAPE_RATE_LAYOUT_LABEL == "formpursuit_shape_rate_v1"
    assert np.array_equal(decode_shape_rates(msg), rates)
    cases = [([0.0] * 4, DecodeReason.LENGTH), ([0.0, 0.0, math.nan, 0.0, 0.0], DecodeReason.NON_FINITE)]
    for data, reason in cases:
        with pytest.raises(DecodeError) as info:
            decode_shape_rates(Float64MultiArray(data=data))
        assert info.value.reason is reason
    msg.layout.dim[0].label = SHAPE_LAYOUT_LABEL
    with pytest.raises(DecodeError) as info:
        decode_shape_rates(msg)
    assert info.value.reason is DecodeReason.LAYOUT
    with pytest.raises(ValueError):
        encode_shape_rates([0.0] * 6)


# ---------------------------------------------------------------------------------------------------- status
@pytest.mark.parametrize(
    "status",
    [
        EpisodeStatus(EpisodeState.RUNNING, 0.0),
        EpisodeStatus(EpisodeState.CAPTURED, 10.25, episode=3, capturer_id=2, detail="defender 2"),
        EpisodeStatus(EpisodeState.TIMEOUT, 120.0, episode=1),
    ],
)
def test_status_round_trip(status: EpisodeStatus) -> None:
    msg = encode_status(status)
    assert isinstance(msg, String)
    assert decode_status(msg) == status
    assert decode_status(msg).finished is (status.state is not EpisodeState.RUNNING)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("not json", DecodeReason.JSON),
        ("[1, 2]", DecodeReason.JSON),
        ('{"schema": "formpursuit_status_v1", "stamp": NaN}', DecodeReason.JSON),
        ('{"schema": "other", "state": "running"}', DecodeReason.SCHEMA),
        ('{"schema": "formpursuit_status_v1", "state": "running"}', DecodeReason.SCHEMA),
    ],
)
def test_status_decoder_rejects(text: str, reason: DecodeReason) -> None:
    with pytest.raises(DecodeError) as info:
        decode_status(String(data=text))
    assert info.value.reason is reason


def test_every_referee_state_round_trips() -> None:
    """Every state the core's referee decides converts to a status message and back."""
    for state in EpisodeState:
        decoded = decode_status(encode_status(EpisodeStatus(state, 1.0)))
        assert decoded.state is state


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("state", "won"),
        ("stamp", "1.0"),
        ("stamp", -1.0),
        ("episode", 1.5),
        ("capturer_id", True),
        ("extra", 1),
    ],
)
def test_status_decoder_rejects_bad_fields(key: str, value: object) -> None:
    import json

    payload = json.loads(encode_status(EpisodeStatus(EpisodeState.BREACHED, 5.0)).data)
    payload[key] = value
    with pytest.raises(DecodeError) as info:
        decode_status(String(data=json.dumps(payload)))
    assert info.value.reason is DecodeReason.SCHEMA


# -------------------------------------------------------------------------------------------------- contacts
CONTACT = ContactReport("begin", 12.5, 3.25, "d0", "d1", "", "defender_defender", 0.0, 0.004, 0.0, 0.0, 1)


@pytest.mark.parametrize("report", [CONTACT, ContactReport("end", 14.0, 4.75, "a", "", "+x", "wall", 0.003,
                                                           0.002, 1e-5, 1.5, 90)])
def test_contact_round_trip(report: ContactReport) -> None:
    msg = encode_contact(report)
    assert json.loads(msg.data)["schema"] == CONTACT_SCHEMA
    assert decode_contact(msg) == report
    assert report.touching == (report.other or f"wall {report.wall}")


@pytest.mark.parametrize(("change", "reason"), [
    ({"schema": "formpursuit_contact_v0"}, DecodeReason.SCHEMA),
    ({"extra": 1}, DecodeReason.SCHEMA),
    ({"event": "touch"}, DecodeReason.SCHEMA),
    ({"kind": "floor"}, DecodeReason.SCHEMA),
    ({"wall": "+x"}, DecodeReason.SCHEMA),  # a robot and a wall at once
    ({"other": "", "wall": "+z", "kind": "wall"}, DecodeReason.SCHEMA),
    ({"depth_m": -0.1}, DecodeReason.SCHEMA),
    ({"steps": 0}, DecodeReason.SCHEMA),
    ({"steps": 1.5}, DecodeReason.SCHEMA),
    ({"robot": 7}, DecodeReason.SCHEMA),
    ({"gap_m": "0"}, DecodeReason.SCHEMA),
])
def test_contact_decoder_rejects_bad_fields(change: dict[str, object], reason: DecodeReason) -> None:
    payload = {**json.loads(encode_contact(CONTACT).data), **change}
    with pytest.raises(DecodeError) as info:
        decode_contact(String(data=json.dumps(payload)))
    assert info.value.reason is reason


@pytest.mark.parametrize("text", ["[1]", "not json", '{"schema": "formpursuit_contact_v1", "gap_m": NaN}'])
def test_contact_decoder_rejects_what_is_no_json_object(text: str) -> None:
    with pytest.raises(DecodeError) as info:
        decode_contact(String(data=text))
    assert info.value.reason is DecodeReason.JSON


# ---------------------------------------------------------------------------------------------------- QoS
def test_qos_constants_have_the_promised_policies() -> None:
    be, rel = ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE
    vol, tl = DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL
    expected = {
        "POSE_QOS": (be, vol, 5),
        "SHAPE_ESTIMATE_QOS": (be, vol, 5),
        "COMMAND_QOS": (rel, vol, 10),
        "SHAPE_RATE_COMMAND_QOS": (rel, vol, 10),
        "STATUS_QOS": (rel, tl, 1),
        "CLOCK_QOS": (rel, vol, 1),
        "CONTACTS_QOS": (rel, vol, 50),
    }
    for name, (reliability, durability, depth) in expected.items():
        profile = getattr(qos, name)
        assert profile.reliability == reliability, name
        assert profile.durability == durability, name
        assert profile.history == HistoryPolicy.KEEP_LAST, name
        assert profile.depth == depth, name


def test_pose_qos_equals_ros_sensor_data_profile() -> None:
    assert qos.POSE_QOS == qos_profile_sensor_data


# ---------------------------------------------------------------------------------------------------- topics
def test_topic_names() -> None:
    assert topics.pose_topic("tb3_1") == "/vrpn_mocap/tb3_1/pose"
    assert topics.pose_topic("tb3_1", "/mocap/{robot}/pose") == "/mocap/tb3_1/pose"
    assert topics.command_topic("tb3_1") == "/tb3_1/cmd_vel"
    assert topics.shape_estimate_topic("tb3_1") == "/tb3_1/shape_estimate"
    assert topics.shape_rate_command_topic() == "/formpursuit/shape_rate_cmd"
    assert topics.shape_rate_command_topic("tb3_1") == "/tb3_1/shape_rate_cmd"
    assert topics.EPISODE_STATUS_TOPIC == "/formpursuit/episode_status"
    assert topics.CLOCK_TOPIC == "/clock"
    assert topics.CONTACTS_TOPIC == "/formpursuit/contacts"


@pytest.mark.parametrize("robot", ["", "1robot", "a/b", "a b", "a__b", "robot_", "ü"])
def test_topic_names_reject_bad_robot_names(robot: str) -> None:
    with pytest.raises(ValueError):
        topics.pose_topic(robot)


def test_topic_templates_must_be_absolute_and_have_a_robot_field() -> None:
    with pytest.raises(ValueError):
        topics.pose_topic("r1", "vrpn_mocap/{robot}/pose")
    with pytest.raises(ValueError):
        topics.command_topic("r1", "/cmd_vel")

