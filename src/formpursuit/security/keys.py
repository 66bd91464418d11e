"""Key files: one secret per principal (a robot ``d0``, the simulator ``sim``, the referee ``ref``), each
in ``<dir>/<name>.key`` as 64 hex digits, readable by its owner only.

``formpursuit keys init DIR --names d0,d1,...`` makes them (``formpursuit.cli``).  Loading refuses a key
file or directory that group or others may read or write, and a file owned by another user, with an error
that says what to run.  Names are ROS name tokens (letters, digits, ``_``), so a name is also a robot name.
"""

from __future__ import annotations

import os
import re
import secrets
import stat
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from hashlib import sha256
from pathlib import Path

KEY_BYTES = 32
"""Length of one secret (HMAC-SHA256 keys of the hash's block-size class)."""

KEY_SUFFIX = ".key"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")


class KeyFileError(ValueError):
    """A key directory or file that cannot be used (missing, malformed, or readable by others)."""


def check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise KeyFileError(f"key name {name!r} must be a letter then letters, digits or '_' (<= 64)")
    return name


def _check_private(path: Path, what: str) -> None:
    st = path.stat()
    if st.st_mode & 0o077:
        fix = "chmod 700" if stat.S_ISDIR(st.st_mode) else "chmod 600"
        raise KeyFileError(f"{what} {path} has mode {stat.S_IMODE(st.st_mode):04o}: group or others may "
                           f"access it, so it is no secret; run `{fix} {path}` (or make new keys)")
    if hasattr(os, "geteuid") and st.st_uid != os.geteuid():
        raise KeyFileError(f"{what} {path} belongs to uid {st.st_uid}, not to this user ({os.geteuid()})")


def fingerprint(key: bytes) -> str:
    """A short public name of a key (first 16 hex digits of its SHA-256), safe to print and compare."""
    return sha256(b"formpursuit-key-fingerprint\0" + key).hexdigest()[:16]


@dataclass(frozen=True)
class KeyRing:
    """The secrets a node holds, by principal name (never printed: ``repr`` shows fingerprints only)."""

    keys: Mapping[str, bytes] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, key in self.keys.items():
            check_name(name)
            if not isinstance(key, bytes) or len(key) != KEY_BYTES:
                raise KeyFileError(f"key {name!r} must be {KEY_BYTES} bytes")

    def __contains__(self, name: object) -> bool:
        return name in self.keys

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self.keys))

    def __len__(self) -> int:
        return len(self.keys)

    def get(self, name: str) -> bytes | None:
        return self.keys.get(name)

    def __repr__(self) -> str:
        return "KeyRing(" + ", ".join(f"{n}={fingerprint(self.keys[n])}" for n in self) + ")"


def _write_key(path: Path, key: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(key.hex() + "\n")
    os.chmod(path, 0o600)  # whatever the umask was


def init_keys(directory: str | Path, names: Iterable[str]) -> list[Path]:
    """Make ``directory`` (mode 0700) and a fresh key for each name; refuses to overwrite a key."""
    d = Path(directory)
    wanted = [check_name(n) for n in names]
    if not wanted:
        raise KeyFileError("no key names given")
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(d, 0o700)
    return add_keys(d, wanted)


def add_keys(directory: str | Path, names: Iterable[str]) -> list[Path]:
    """Add a fresh key for each name to an existing key directory; an existing key is never replaced."""
    d = Path(directory)
    if not d.is_dir():
        raise KeyFileError(f"key directory {d} does not exist (make it with `formpursuit keys init`)")
    _check_private(d, "key directory")
    out = []
    for name in (check_name(n) for n in names):
        path = d / f"{name}{KEY_SUFFIX}"
        if path.exists():
            raise KeyFileError(f"key {path} exists already; remove it first to replace it")
        _write_key(path, secrets.token_bytes(KEY_BYTES))
        out.append(path)
    return out


def load_key(path: str | Path) -> bytes:
    p = Path(path)
    try:
        _check_private(p, "key file")
        text = p.read_text().strip()
    except OSError as exc:
        raise KeyFileError(f"cannot read key file {p}: {exc.strerror or exc}") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise KeyFileError(f"key file {p} must hold {2 * KEY_BYTES} hex digits")
    return key


def load_keyring(directory: str | Path, names: Iterable[str] | None = None) -> KeyRing:
    """The keys of ``directory`` (all, or only ``names``, each of which must exist)."""
    d = Path(directory)
    if not d.is_dir():
        raise KeyFileError(f"key directory {d} does not exist (make it with `formpursuit keys init`)")
    _check_private(d, "key directory")
    if names is None:
        files = sorted(d.glob(f"*{KEY_SUFFIX}"))
        chosen = {f.name[: -len(KEY_SUFFIX)]: f for f in files}
    else:
        chosen = {check_name(n): d / f"{n}{KEY_SUFFIX}" for n in names}
        missing = sorted(n for n, f in chosen.items() if not f.is_file())
        if missing:
            raise KeyFileError(f"no key for {', '.join(missing)} in {d} (add with `formpursuit keys add`)")
    ring = {}
    for name, path in chosen.items():
        check_name(name)
        ring[name] = load_key(path)
    if not ring:
        raise KeyFileError(f"no keys in {d}")
    return KeyRing(ring)


__all__ = ["KEY_BYTES", "KeyFileError", "KeyRing", "add_keys", "check_name", "fingerprint", "init_keys",
           "load_key", "load_keyring"]
