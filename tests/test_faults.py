"""The fault relay's per-message faults (formpursuit.evaluation.link_faults): rates and burst lengths as
specified."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.evaluation.link_faults import FaultSpec, LinkFaults


def _losses(spec: FaultSpec, n: int = 200_000) -> np.ndarray:
    link = LinkFaults(spec, np.random.default_rng(3))
    return np.array([not link.deliveries(k * 0.01) for k in range(n)])


def _runs(lost: np.ndarray) -> np.ndarray:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]])))
    return edges[1::2] - edges[::2]


@pytest.mark.parametrize(("loss", "burst"), [(0.2, 1.0), (0.2, 5.0), (0.4, 3.0)])
def test_loss_rate_and_mean_burst(loss: float, burst: float) -> None:
    lost = _losses(FaultSpec(loss=loss, burst=burst))
    assert abs(lost.mean() - loss) < 0.01
    runs = _runs(lost)
    expected = burst if burst > 1 else 1.0 / (1.0 - loss)  # independent loss: geometric runs
    assert abs(runs.mean() - expected) < 0.05 * expected


def test_delay_jitter_reorder_and_duplicates() -> None:
    link = LinkFaults(FaultSpec(delay=0.1, jitter=0.03, duplicate=0.1, reorder=0.05, reorder_hold=0.2),
                      np.random.default_rng(0))
    times = [link.deliveries(k * 0.05) for k in range(20_000)]
    delays = np.array([t - k * 0.05 for k, ts in enumerate(times) for t in ts])
    assert abs(np.mean([len(ts) == 2 for ts in times]) - 0.1) < 0.01
    assert delays.min() >= 0.07 - 1e-12 and delays.max() <= 0.33 + 1e-12
    assert abs(np.mean(delays > 0.2) - 0.05) < 0.01  # the held-back ones
    first = np.array([ts[0] for ts in times])
    assert np.any(np.diff(first) < 0)  # some arrive before their predecessors


@pytest.mark.parametrize("bad", ["loss=1.5", "burst=0.5", "delay=-1", "x=1", "loss"])
def test_bad_fault_specs_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        FaultSpec.parse(bad)
