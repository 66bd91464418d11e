"""Message authentication in the nodes (docs/security.md): the key parameters, the key ring, the signer."""

from __future__ import annotations

from typing import Any

from rclpy.node import Node

from formpursuit_nodes.kit.params import ParamSpec

__all__ = [
    "auth_param_specs",
    "load_auth",
    "signer_for",
    "signing_param_specs",
    "status_signer",
]


def auth_param_specs() -> list[ParamSpec]:
    """Message authentication (docs/security.md): the key directory and the freshness window."""
    return [
        ParamSpec("keys_dir", "", "directory of key files (formpursuit keys init); empty: team messages are "
                  "not authenticated"),
        ParamSpec("key_name", "", "this node's principal name in keys_dir (empty: the node's default)"),
        ParamSpec("status_senders", "sim,ref", "principals whose signed episode status is obeyed "
                  "(comma list)"),
        ParamSpec("future_tolerance", 0.2, "a message or pose stamped further ahead of this node's clock is "
                  "dropped [s]", 0.0, 10.0),
        ParamSpec("status_max_age", 60.0, "an authenticated status older than this is dropped [s]", 0.1, 1e6),
    ]


def signing_param_specs(default_name: str) -> list[ParamSpec]:
    """What a node that only signs (the simulator, the referee: they publish the episode status) reads."""
    return [
        ParamSpec("keys_dir", "", "directory of key files (formpursuit keys init); empty: the status is not "
                  "signed"),
        ParamSpec("key_name", default_name, "the principal this node signs as (its key file in keys_dir)"),
    ]


def status_signer(node: Node, p: dict[str, Any]) -> tuple[Any, str]:
    """``(Signer | None, principal name)`` of a status publisher (:func:`signing_param_specs`)."""
    ring = load_auth(node, p)
    return signer_for(ring, p, p["key_name"]), p["key_name"]


def load_auth(node: Node, p: dict[str, Any]) -> Any:
    """The ``KeyRing`` of ``keys_dir`` (``None`` when it is empty); a clear error for unusable key files."""
    from formpursuit.security.keys import load_keyring

    if not p.get("keys_dir"):
        return None
    ring = load_keyring(p["keys_dir"])
    node.get_logger().info(f"authenticated team messages: keys of {', '.join(ring)}")
    return ring


def signer_for(ring: Any, p: dict[str, Any], default_name: str) -> Any:
    """The ``Signer`` of this node (``key_name``, else ``default_name``) when ``ring`` holds its key."""
    from formpursuit.security.auth import Signer

    if ring is None:
        return None
    name = p.get("key_name") or default_name
    if name not in ring:
        raise ValueError(f"no key named {name!r} in {p['keys_dir']} to sign with (add it with "
                         f"`formpursuit keys add {p['keys_dir']} {name}`)")
    return Signer.from_ring(ring, name)
