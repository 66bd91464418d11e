"""Fixed-capacity ring replay buffers of named float arrays (numpy only; no torch).

The learning loop keeps two of them (Section III-C): the *model* buffer of attacker transitions
``(s_a, s_d, s_a_next)`` and the *actor* buffer of expert labels ``(theta, s_a, theta_dot)``.  Once full,
the oldest samples are overwritten.  ``sample`` draws from an explicit ``np.random.Generator`` so a run is
reproducible, and ``save``/``load`` write the whole buffer (contents, write position, fill level) to one
``.npz`` file so an interrupted training run can resume exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FORMAT = "formpursuit.replay_buffer"
FORMAT_VERSION = 1

MODEL_FIELDS: dict[str, tuple[int, ...]] = {"s_a": (4,), "s_d": (4,), "s_a_next": (4,)}
"""Model-buffer sample: attacker state, nearest defender's state, attacker's next state ``[p, v]``."""
ACTOR_FIELDS: dict[str, tuple[int, ...]] = {"theta": (5,), "s_a": (4,), "theta_dot": (5,)}
"""Actor-buffer sample: a defender's shape estimate, the attacker state, the expert's rate label."""
TEAM_SIZE_FIELD: dict[str, tuple[int, ...]] = {"n": ()}
"""The field added to the actor buffer of an actor that sees the team size: each sample's team size."""


class ReplayBuffer:
    """Ring buffer of ``capacity`` samples, each a set of named float arrays of fixed shapes.

    ``fields`` maps a name to the shape of one sample (``{"s_a": (4,)}``).  Storage is allocated once.
    """

    def __init__(self, capacity: int, fields: Mapping[str, tuple[int, ...]], dtype: Any = np.float64) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if not fields:
            raise ValueError("a replay buffer needs at least one field")
        self.capacity = int(capacity)
        self.fields: dict[str, tuple[int, ...]] = {k: tuple(int(d) for d in v) for k, v in fields.items()}
        self.dtype = np.dtype(dtype)
        self._data: dict[str, NDArray[Any]] = {
            k: np.zeros((self.capacity, *shape), dtype=self.dtype) for k, shape in self.fields.items()
        }
        self._ptr = 0  # next write position
        self._size = 0
        self.total_added = 0
        """Samples ever added (including overwritten ones)."""

    def __len__(self) -> int:
        return self._size

    @property
    def full(self) -> bool:
        return self._size == self.capacity

    def add(self, **arrays: NDArray[Any]) -> None:
        """Append a batch ``[k, *shape]`` (or one sample ``[*shape]``) of every field; returns nothing.

        All fields must be given with the same ``k``.  If ``k > capacity`` only the last ``capacity``
        samples are kept (as if they had been added one by one).
        """
        if set(arrays) != set(self.fields):
            missing = sorted(set(self.fields) - set(arrays))
            extra = sorted(set(arrays) - set(self.fields))
            raise KeyError(f"add(): missing fields {missing}, unknown fields {extra}")
        batch: dict[str, NDArray[Any]] = {}
        k: int | None = None
        for name, shape in self.fields.items():
            a = np.asarray(arrays[name], dtype=self.dtype)
            if a.shape == shape:
                a = a[None]
            if a.shape[1:] != shape:
                raise ValueError(f"add(): field {name!r} has shape {a.shape}, expected [k, *{shape}]")
            if k is None:
                k = a.shape[0]
            elif a.shape[0] != k:
                raise ValueError(f"add(): field {name!r} has {a.shape[0]} samples, expected {k}")
            batch[name] = a
        assert k is not None
        if k == 0:
            return
        self.total_added += k
        if k > self.capacity:
            # Keep the last `capacity` samples, laid out where sequential adds would have put them.
            skip = k - self.capacity
            self._ptr = (self._ptr + skip) % self.capacity
            batch = {name: a[skip:] for name, a in batch.items()}
            k = self.capacity
        idx = (self._ptr + np.arange(k)) % self.capacity
        for name, a in batch.items():
            self._data[name][idx] = a
        self._ptr = int((self._ptr + k) % self.capacity)
        self._size = min(self.capacity, self._size + k)

    def _chronological_index(self) -> NDArray[np.int64]:
        start = (self._ptr - self._size) % self.capacity
        return np.asarray((start + np.arange(self._size)) % self.capacity, dtype=np.int64)

    def data(self) -> dict[str, NDArray[Any]]:
        """Copies of every stored sample, oldest first: ``{name: [len, *shape]}``."""
        idx = self._chronological_index()
        return {name: a[idx].copy() for name, a in self._data.items()}

    def latest(self, k: int) -> dict[str, NDArray[Any]]:
        """The ``min(k, len)`` most recent samples, oldest first."""
        idx = self._chronological_index()[max(0, self._size - k):]
        return {name: a[idx].copy() for name, a in self._data.items()}

    def sample(
        self, batch_size: int, rng: np.random.Generator, replace: bool = False
    ) -> dict[str, NDArray[Any]]:
        """A uniform random mini-batch ``{name: [m, *shape]}`` drawn with ``rng``.

        Without replacement (the default) ``m = min(batch_size, len)``: early in training, while the
        buffer holds fewer than ``batch_size`` samples, the batch is all of them in random order.  With
        replacement ``m = batch_size``.  An empty buffer raises ``ValueError``.
        """
        if self._size == 0:
            raise ValueError("sample(): the buffer is empty")
        if batch_size < 1:
            raise ValueError(f"sample(): batch_size must be >= 1, got {batch_size}")
        if replace:
            pos = rng.integers(0, self._size, size=batch_size)
        else:
            pos = rng.choice(self._size, size=min(batch_size, self._size), replace=False)
        idx = self._chronological_index()[pos]
        return {name: a[idx].copy() for name, a in self._data.items()}

    def clear(self) -> None:
        self._ptr = 0
        self._size = 0

    # -- checkpoints -----------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, NDArray[Any]]:
        """Everything needed to rebuild the buffer, as numpy arrays (for one ``.npz`` or a larger one)."""
        out: dict[str, NDArray[Any]] = {
            "format": np.array(FORMAT),
            "version": np.array(FORMAT_VERSION),
            "capacity": np.array(self.capacity),
            "ptr": np.array(self._ptr),
            "size": np.array(self._size),
            "total_added": np.array(self.total_added),
            "dtype": np.array(self.dtype.str),
            "field_names": np.array(list(self.fields)),
        }
        for name, shape in self.fields.items():
            out[f"shape/{name}"] = np.array(shape, dtype=np.int64)
            out[f"data/{name}"] = self._data[name]
        return out

    @classmethod
    def from_state_dict(cls, state: Mapping[str, NDArray[Any]]) -> ReplayBuffer:
        if str(state["format"]) != FORMAT:
            raise ValueError(f"not a replay buffer (format {state['format']!s})")
        if int(state["version"]) != FORMAT_VERSION:
            raise ValueError(f"unsupported replay-buffer format version {int(state['version'])}")
        names = [str(n) for n in np.atleast_1d(state["field_names"])]
        fields = {n: tuple(int(d) for d in np.atleast_1d(state[f"shape/{n}"])) for n in names}
        buf = cls(int(state["capacity"]), fields, dtype=np.dtype(str(state["dtype"])))
        for n in names:
            data = np.asarray(state[f"data/{n}"], dtype=buf.dtype)
            if data.shape != buf._data[n].shape:
                raise ValueError(f"field {n!r}: stored shape {data.shape} != {buf._data[n].shape}")
            buf._data[n][...] = data
        buf._ptr = int(state["ptr"])
        buf._size = int(state["size"])
        buf.total_added = int(state["total_added"])
        if not (0 <= buf._ptr < buf.capacity and 0 <= buf._size <= buf.capacity):
            raise ValueError("corrupt replay buffer: write position or size out of range")
        return buf

    def save(self, path: str | Path) -> None:
        """Write the buffer to ``path`` (``.npz``, compressed)."""
        state: dict[str, Any] = self.state_dict()
        np.savez_compressed(path, **state)

    @classmethod
    def load(cls, path: str | Path) -> ReplayBuffer:
        with np.load(path, allow_pickle=False) as f:
            return cls.from_state_dict({k: f[k] for k in f.files})


def model_buffer(capacity: int) -> ReplayBuffer:
    """The model replay buffer ``B^m`` of ``(s_a, s_d, s_a_next)`` samples."""
    return ReplayBuffer(capacity, MODEL_FIELDS)


def actor_buffer(capacity: int, team_size: bool = False) -> ReplayBuffer:
    """The actor replay buffer ``B^pi`` of ``(theta, s_a, theta_dot)`` samples, with each sample's team size
    ``n`` when ``team_size`` (an actor that sees it)."""
    return ReplayBuffer(capacity, {**ACTOR_FIELDS, **TEAM_SIZE_FIELD} if team_size else ACTOR_FIELDS)
