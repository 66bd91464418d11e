"""The safety layer's state machine (formpursuit.robot.safety): freshness, clamp, e-stop latch, shutdown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.robot.safety import EstopAction, Reason, SafetyGate
from formpursuit.world.unicycle import UnicycleLimits

LIM = UnicycleLimits(0.1, 1.2)


def gate(**kw: object) -> SafetyGate:
    return SafetyGate(LIM, cmd_timeout=0.5, **kw)  # type: ignore[arg-type]


def test_fresh_commands_are_forwarded_and_clamped() -> None:
    g = gate()
    out = g.command(10.0, 0.05, -0.3, stamp=9.99)
    assert out is not None and (out.v, out.omega, out.reason) == (0.05, -0.3, Reason.FORWARDED)
    out = g.command(10.1, 2.0, -9.0, stamp=10.1)
    assert out is not None and (out.v, out.omega, out.reason) == (0.1, -1.2, Reason.CLAMPED)
    out = g.command(10.2, -3.0, 5.0)  # a plain Twist: arrival time only
    assert out is not None and (out.v, out.omega) == (-0.1, 1.2)
    assert g.tick(10.6) is None  # 0.4 s after the last forward: it still drives


def test_silence_gives_zero_every_period_after_the_timeout() -> None:
    g = gate()
    assert g.tick(0.0) is not None and g.tick(0.0).is_zero  # type: ignore[union-attr]  # never commanded
    g.command(1.0, 0.08, 0.0, stamp=1.0)
    period = 1.0 / 20
    ticks = [1.0 + k * period for k in range(1, 40)]
    outs = [g.tick(t) for t in ticks]
    first_zero = next(t for t, o in zip(ticks, outs, strict=True) if o is not None)
    assert 1.5 < first_zero <= 1.5 + period + 1e-12  # within cmd_timeout plus one period
    assert all(o is not None and o.is_zero and o.reason is Reason.NO_FRESH_COMMAND
               for t, o in zip(ticks, outs, strict=True) if t >= first_zero)
    assert all(o is None for t, o in zip(ticks, outs, strict=True) if t < first_zero)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_commands_give_zero_and_stop_the_previous_one(bad: float) -> None:
    g = gate()
    g.command(0.0, 0.1, 0.0, stamp=0.0)
    for v, w in ((bad, 0.0), (0.0, bad)):
        out = g.command(0.1, v, w, stamp=0.1)
        assert out is not None and out.is_zero and out.reason is Reason.NON_FINITE
        assert g.tick(0.12) is not None and g.tick(0.12).is_zero  # type: ignore[union-attr]


def test_stale_or_future_stamps_are_refused() -> None:
    g = gate()
    assert g.command(10.0, 0.1, 0.0, stamp=9.4) is None  # 0.6 s old; nothing drives: nothing to say
    assert g.tick(10.0) is not None  # still zero
    g.command(10.0, 0.1, 0.0, stamp=10.0)
    out = g.command(10.1, 0.1, 0.0, stamp=10.7)  # 0.6 s ahead: the clocks disagree
    assert out is not None and out.is_zero and out.reason is Reason.STALE_STAMP
    out = g.command(10.2, 0.1, 0.0, stamp=math.nan)  # a NaN stamp is never fresh
    assert out is not None and out.is_zero and out.reason is Reason.STALE_STAMP
    assert g.counts.get(Reason.FORWARDED) == 1
    no_check = gate(check_stamps=False)
    out = no_check.command(10.0, 0.1, 0.0, stamp=0.0)
    assert out is not None and out.reason is Reason.FORWARDED


def test_estop_latches_per_source_until_its_own_release() -> None:
    g = gate()
    g.command(0.0, 0.1, 0.5, stamp=0.0)
    out = g.estop(0.1, "/estop", EstopAction.STOP, "operator")
    assert out is not None and out.is_zero and g.stopped
    out = g.estop(0.2, "/d0/estop", "stop")
    for t in np.arange(0.2, 5.0, 0.05):  # whatever comes, zero
        c = g.command(float(t), 0.1, 0.5, stamp=float(t))
        k = g.tick(float(t))
        assert c is not None and c.is_zero and c.reason is Reason.ESTOP
        assert k is not None and k.is_zero
    assert g.estop(5.0, "/estop", EstopAction.RELEASE) is None
    assert g.stopped and set(g.holds) == {"/d0/estop"}  # the robot's own stop still holds
    assert g.command(5.1, 0.1, 0.0, stamp=5.1).is_zero  # type: ignore[union-attr]
    g.estop(5.2, "/d0/estop", EstopAction.RELEASE)
    assert not g.stopped
    assert g.tick(5.25) is not None  # no command since the release: zero, nothing replayed
    assert g.command(5.3, 0.1, 0.0, stamp=5.15) is None  # sent before the release: not replayed
    out = g.command(5.3, 0.1, 0.0, stamp=5.3)
    assert out is not None and (out.v, out.reason) == (0.1, Reason.FORWARDED)


def test_release_without_a_hold_changes_nothing_and_bad_actions_are_refused() -> None:
    g = gate()
    g.command(0.0, 0.1, 0.0, stamp=0.0)
    assert g.estop(0.1, "/estop", EstopAction.RELEASE) is None
    assert g.tick(0.2) is None  # the command still drives
    with pytest.raises(ValueError):
        g.estop(0.3, "/estop", "pause")


def test_nothing_is_forwarded_during_the_start_hold() -> None:
    g = SafetyGate(LIM, cmd_timeout=0.5, start_hold_until=11.0)
    for t in (10.0, 10.5, 10.99):
        out = g.command(t, 0.1, 0.0, stamp=t)
        assert out is not None and out.is_zero and out.reason is Reason.STARTING
        assert g.tick(t) is not None
    out = g.command(11.0, 0.1, 0.0, stamp=11.0)
    assert out is not None and out.reason is Reason.FORWARDED


def test_a_joining_gate_takes_the_newest_of_the_held_history_per_source() -> None:
    # a late gate receives every sender's last message at once, in any order: a stop that another sender
    # released later must not stick because it happened to arrive last
    g = SafetyGate(LIM, cmd_timeout=0.5, start_hold_until=11.0)
    assert g.estop(10.1, "/estop", EstopAction.RELEASE, stamp=4.0) is None
    assert g.estop(10.1, "/estop", EstopAction.STOP, stamp=1.5) is None  # older: already released
    assert not g.stopped
    assert g.estop(10.2, "/d2/estop", EstopAction.STOP, stamp=1.0) is not None  # another source: its own
    assert g.holds == {"/d2/estop": "e-stop"}
    # in the other order the newest (the stop) is the state
    h = SafetyGate(LIM, cmd_timeout=0.5, start_hold_until=11.0)
    h.estop(10.1, "/estop", EstopAction.RELEASE, stamp=1.0)
    h.estop(10.1, "/estop", EstopAction.STOP, stamp=2.0)
    assert h.stopped


def test_after_the_start_a_live_stop_counts_whatever_its_stamp() -> None:
    g = SafetyGate(LIM, cmd_timeout=0.5, start_hold_until=11.0)
    g.estop(10.1, "/estop", EstopAction.RELEASE, stamp=50.0)
    out = g.estop(12.0, "/estop", EstopAction.STOP, stamp=1.0)  # a sender whose clock is far behind
    assert out is not None and out.is_zero and g.stopped


def test_shutdown_is_final() -> None:
    g = gate()
    g.command(0.0, 0.1, 0.0, stamp=0.0)
    assert g.shutdown().is_zero
    g.estop(0.1, "/estop", EstopAction.RELEASE)
    for t in (0.1, 0.2, 3.0):
        assert g.command(t, 0.1, 0.0, stamp=t).is_zero  # type: ignore[union-attr]
        assert g.tick(t).reason is Reason.SHUTDOWN  # type: ignore[union-attr]


def test_random_inputs_never_exceed_the_limits() -> None:
    rng = np.random.default_rng(3)
    g = gate()
    t = 0.0
    for _ in range(2000):
        t += float(rng.exponential(0.1))
        kind = rng.integers(0, 10)
        if kind == 0:
            g.estop(t, str(rng.choice(["/estop", "/d0/estop"])), str(rng.choice(["stop", "release"])))
            continue
        v, w = (float(x) for x in rng.normal(0.0, 1.0, 2))
        if kind == 1:
            v = float(rng.choice([math.nan, math.inf]))
        stamp = t - float(rng.uniform(-0.7, 0.7)) if kind < 6 else None
        for out in (g.command(t, v, w, stamp), g.tick(t)):
            if out is not None:
                assert math.isfinite(out.v) and math.isfinite(out.omega)
                assert abs(out.v) <= LIM.v_max and abs(out.omega) <= LIM.omega_max
                if g.stopped:
                    assert out.is_zero


def test_bad_settings_are_refused() -> None:
    for timeout in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="cmd_timeout"):
            SafetyGate(LIM, cmd_timeout=timeout)
    with pytest.raises(ValueError, match="limits"):
        SafetyGate(UnicycleLimits(math.inf, 1.0))
