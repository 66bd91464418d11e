"""The e-stop message (``formpursuit_estop_v1``): round trip, and every malformed message is rejected."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("rclpy")

from std_msgs.msg import String

from formpursuit_msgs_py.decoding import DecodeError, DecodeReason
from formpursuit_msgs_py.estop import ESTOP_SCHEMA, EstopAction, EstopCommand, decode_estop, encode_estop
from formpursuit_msgs_py.qos import ESTOP_QOS, DurabilityPolicy, ReliabilityPolicy
from formpursuit_msgs_py.topics import estop_topic

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("cmd", [EstopCommand(EstopAction.STOP),
                                 EstopCommand(EstopAction.RELEASE, "d3", 12.5, "op", 7)])
def test_round_trip(cmd: EstopCommand) -> None:
    msg = encode_estop(cmd)
    assert json.loads(msg.data)["schema"] == ESTOP_SCHEMA == "formpursuit_estop_v1"
    assert decode_estop(msg) == cmd


GOOD = {"schema": ESTOP_SCHEMA, "action": "stop", "robot": "", "stamp": 1.0, "sender": "x", "seq": 0}


@pytest.mark.parametrize(("text", "reason"), [
    ("not json", DecodeReason.JSON),
    ("[1, 2]", DecodeReason.JSON),
    (json.dumps(GOOD).replace("1.0", "NaN"), DecodeReason.JSON),
    (json.dumps({**GOOD, "schema": "formpursuit_estop_v0"}), DecodeReason.SCHEMA),
    (json.dumps({**GOOD, "action": "pause"}), DecodeReason.SCHEMA),
    (json.dumps({**GOOD, "extra": 1}), DecodeReason.SCHEMA),
    (json.dumps({k: v for k, v in GOOD.items() if k != "seq"}), DecodeReason.SCHEMA),
    (json.dumps({**GOOD, "seq": -1}), DecodeReason.SCHEMA),
    (json.dumps({**GOOD, "seq": True}), DecodeReason.SCHEMA),
    (json.dumps({**GOOD, "stamp": "now"}), DecodeReason.SCHEMA),
    (json.dumps({**GOOD, "robot": 3}), DecodeReason.SCHEMA),
])
def test_malformed_messages_are_rejected(text: str, reason: DecodeReason) -> None:
    with pytest.raises(DecodeError) as info:
        decode_estop(String(data=text))
    assert info.value.reason is reason


def test_encoder_refuses_bad_values() -> None:
    for kw in ({"stamp": float("nan")}, {"stamp": -1.0}, {"seq": -2}, {"seq": 1.5}):
        with pytest.raises(ValueError):
            EstopCommand(EstopAction.STOP, **kw)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        EstopCommand("halt")  # type: ignore[arg-type]


def test_topics_and_qos() -> None:
    assert estop_topic() == "/estop" and estop_topic("d2") == "/d2/estop"
    assert ESTOP_QOS.durability is DurabilityPolicy.TRANSIENT_LOCAL
    assert ESTOP_QOS.reliability is ReliabilityPolicy.RELIABLE
