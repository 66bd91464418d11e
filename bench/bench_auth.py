"""Cost of authenticating one team message: HMAC-SHA256 sign and verify of a shape estimate (layout 2)
and of an episode status, against the plain encode/decode, in microseconds per message.

    .venv/bin/python bench/bench_auth.py [--n 20000]

Each figure is the best of 5 rounds of ``n`` messages, the signed and plain forms alternating in one run.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np


def best_us(fn: Callable[[], object], n: int, rounds: int = 5) -> float:
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    n = ap.parse_args().n
    from formpursuit.security.auth import Freshness, Signer, Verifier
    from formpursuit.security.keys import KeyRing
    from formpursuit_msgs_py.shapes import (
        decode_shape_any,
        decode_shape_estimate,
        encode_shape_estimate,
        encode_shape_estimate_v2,
    )
    from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, encode_status, encode_status_v2

    key = bytes(range(32))
    signer = Signer("d1", key)
    verifier = Verifier(KeyRing({"d1": key}), Freshness(1e9, 1e9))
    pos, theta = np.array([1.0, 2.0]), np.array([0.0, 1.0, 0.5, 1.5, -1.0])
    msg_v1 = encode_shape_estimate(1, 5.0, pos, theta)
    msg_v2 = encode_shape_estimate_v2(1, 5.0, pos, theta, signer)
    status = EpisodeStatus(EpisodeState.RUNNING, 5.0)

    def verify_fresh() -> object:  # a new counter each time: the verifier's full accept path
        m = encode_shape_estimate_v2(1, 5.0, pos, theta, signer)
        return decode_shape_any(m).verify(verifier, "d1", 5.0)

    body = b"x" * 64
    c, mac = signer.sign("shape", 2, 5.0, body)

    def verify_only() -> object:  # the code check and the counter, nothing else
        verifier.last_counter["d1"] = 0
        return verifier.verify("shape", 2, "d1", c, 5.0, body, mac, 5.0)

    rows = [
        ("HMAC-SHA256 sign (64-byte body)", lambda: signer.sign("shape", 2, 5.0, body)),
        ("HMAC-SHA256 verify (64-byte body)", verify_only),
        ("shape encode, layout 1 (unsigned)", lambda: encode_shape_estimate(1, 5.0, pos, theta)),
        ("shape encode + sign, layout 2",
         lambda: encode_shape_estimate_v2(1, 5.0, pos, theta, signer)),
        ("shape decode, layout 1", lambda: decode_shape_estimate(msg_v1)),
        ("shape decode, layout 2 (no verify)", lambda: decode_shape_any(msg_v2)),
        ("shape encode + sign + decode + verify", verify_fresh),
        ("status encode (unsigned)", lambda: encode_status(status)),
        ("status encode + sign", lambda: encode_status_v2(status, "d1", signer)),
    ]
    print(f"per message, best of 5 x {n} [us]:")
    for name, fn in rows:
        print(f"  {name:40s} {best_us(fn, n):7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
