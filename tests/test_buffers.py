"""Ring replay buffer: wrap-around, sampling, checkpoints (numpy only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from formpursuit.learn.buffers import ACTOR_FIELDS, MODEL_FIELDS, ReplayBuffer, actor_buffer, model_buffer


def _batch(start: int, k: int) -> dict[str, np.ndarray]:
    """Samples whose every entry encodes the sample's id, so order and identity are checkable."""
    ids = np.arange(start, start + k, dtype=np.float64)
    return {
        "x": np.repeat(ids[:, None], 3, axis=1),
        "y": ids[:, None, None] * np.ones((k, 2, 2)),
    }


FIELDS = {"x": (3,), "y": (2, 2)}


def _ids(data: dict[str, np.ndarray]) -> list[int]:
    assert np.array_equal(data["x"][:, 0], data["y"][:, 0, 0])  # fields stay aligned
    return [int(v) for v in data["x"][:, 0]]


def test_fill_and_wrap_keeps_the_latest() -> None:
    buf = ReplayBuffer(5, FIELDS)
    assert len(buf) == 0 and not buf.full
    buf.add(**_batch(0, 3))
    assert len(buf) == 3 and _ids(buf.data()) == [0, 1, 2]
    buf.add(**_batch(3, 4))  # wraps: 7 added, capacity 5
    assert len(buf) == 5 and buf.full and buf.total_added == 7
    assert _ids(buf.data()) == [2, 3, 4, 5, 6]
    assert _ids(buf.latest(2)) == [5, 6]
    assert _ids(buf.latest(99)) == [2, 3, 4, 5, 6]


def test_single_sample_and_oversized_batch() -> None:
    buf = ReplayBuffer(4, FIELDS)
    buf.add(x=np.full(3, 7.0), y=np.full((2, 2), 7.0))  # one sample without the batch axis
    assert _ids(buf.data()) == [7]
    buf.add(**_batch(10, 10))  # more than the capacity: the last 4 survive
    assert _ids(buf.data()) == [16, 17, 18, 19]
    # same layout as adding one by one
    ref = ReplayBuffer(4, FIELDS)
    ref.add(x=np.full(3, 7.0), y=np.full((2, 2), 7.0))
    for i in range(10, 20):
        ref.add(**_batch(i, 1))
    for k in FIELDS:
        assert np.array_equal(ref._data[k], buf._data[k])
    assert ref._ptr == buf._ptr


def test_add_validates_fields_and_shapes() -> None:
    buf = ReplayBuffer(4, FIELDS)
    with pytest.raises(KeyError):
        buf.add(x=np.zeros((1, 3)))
    with pytest.raises(KeyError):
        buf.add(x=np.zeros((1, 3)), y=np.zeros((1, 2, 2)), z=np.zeros(1))
    with pytest.raises(ValueError, match="shape"):
        buf.add(x=np.zeros((1, 4)), y=np.zeros((1, 2, 2)))
    with pytest.raises(ValueError, match="samples"):
        buf.add(x=np.zeros((2, 3)), y=np.zeros((1, 2, 2)))
    buf.add(x=np.zeros((0, 3)), y=np.zeros((0, 2, 2)))
    assert len(buf) == 0
    with pytest.raises(ValueError):
        ReplayBuffer(0, FIELDS)


def test_sample_is_uniform_without_replacement_and_reproducible() -> None:
    buf = ReplayBuffer(50, FIELDS)
    buf.add(**_batch(0, 80))  # holds ids 30..79
    with pytest.raises(ValueError):
        ReplayBuffer(3, FIELDS).sample(2, np.random.default_rng(0))
    a = buf.sample(16, np.random.default_rng(3))
    b = buf.sample(16, np.random.default_rng(3))
    assert _ids(a) == _ids(b)
    assert len(set(_ids(a))) == 16 and all(30 <= i < 80 for i in _ids(a))
    # small buffer: the whole content in random order
    small = ReplayBuffer(10, FIELDS)
    small.add(**_batch(0, 5))
    assert sorted(_ids(small.sample(16, np.random.default_rng(0)))) == [0, 1, 2, 3, 4]
    assert len(_ids(small.sample(16, np.random.default_rng(0), replace=True))) == 16
    # uniform over the stored samples (after wrap-around)
    rng = np.random.default_rng(1)
    counts = np.zeros(80)
    for _ in range(400):
        for i in _ids(buf.sample(10, rng)):
            counts[i] += 1
    assert counts[:30].sum() == 0
    assert counts[30:].min() > 40 and counts[30:].max() < 125  # mean 80


def test_save_load_round_trip(tmp_path: Path) -> None:
    buf = ReplayBuffer(6, FIELDS, dtype=np.float32)
    buf.add(**_batch(0, 9))
    path = tmp_path / "buf.npz"
    buf.save(path)
    back = ReplayBuffer.load(path)
    assert back.capacity == 6 and back.fields == FIELDS and back.dtype == np.float32
    assert len(back) == len(buf) and back.total_added == 9
    assert _ids(back.data()) == _ids(buf.data())
    # resumes exactly: same next writes, same samples
    buf.add(**_batch(100, 2))
    back.add(**_batch(100, 2))
    assert _ids(back.data()) == _ids(buf.data())
    assert _ids(back.sample(4, np.random.default_rng(5))) == _ids(buf.sample(4, np.random.default_rng(5)))
    # a partially filled buffer round-trips too
    part = ReplayBuffer(6, FIELDS)
    part.add(**_batch(0, 2))
    part.save(tmp_path / "part.npz")
    assert _ids(ReplayBuffer.load(tmp_path / "part.npz").data()) == [0, 1]


def test_factories_have_the_paper_fields() -> None:
    m = model_buffer(10)
    a = actor_buffer(10)
    assert m.fields == MODEL_FIELDS == {"s_a": (4,), "s_d": (4,), "s_a_next": (4,)}
    assert a.fields == ACTOR_FIELDS == {"theta": (5,), "s_a": (4,), "theta_dot": (5,)}
    m.add(s_a=np.ones((3, 4)), s_d=np.zeros((3, 4)), s_a_next=np.ones((3, 4)))
    batch = m.sample(2, np.random.default_rng(0))
    assert batch["s_a"].shape == (2, 4) and batch["s_a"].dtype == np.float64
    m.clear()
    assert len(m) == 0
