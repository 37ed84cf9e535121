"""Message authentication with a run key: only the run's own nodes are believed.

DDS security (SROS2) is not available with these wheels (their Fast DDS has no security plugins), and anyone on the
domain can read the run ID from the latched config. So every message of the run that a node acts on carries a tag:
HMAC-SHA256 (RFC 2104) of every byte before it, truncated to :data:`TAG_SIZE` bytes, keyed by a random key drawn
for the run. The tagged bytes hold the run ID and the writer's step, and every writer publishes each step once and
in order, so a reader that keeps each writer's last step refuses a replayed genuine message as well as a forged one.

The key never enters the bag, the logs or the graph: the launcher hands it to its child processes as a file of
mode 0600 named in :data:`KEY_FILE_VARIABLE`, and several hosts of one run share a file given with ``--run-key``.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
from pathlib import Path

#: Bytes of the tag at the end of a message: 128 bits, RFC 2104's advice of at least half the hash.
TAG_SIZE = 16
#: Bytes of a run key (SHA-256's output, the most HMAC-SHA256 uses without hashing the key first).
KEY_SIZE = 32
#: The environment variable that names a node's key file.
KEY_FILE_VARIABLE = "PLATOON_RUN_KEY_FILE"
#: What a reader says of a message of the run's ID whose tag its key does not give.
UNTAGGED = "without the run key's tag (forged, or from a host with another --run-key)"
#: SHA-256's block [bytes], to which HMAC pads the key.
_BLOCK = 64
#: A tag that no key gives: a message written where no key exists (the reference engine's bags).
NO_TAG = bytes(TAG_SIZE)


class RunKeyError(ValueError):
    """A key file that cannot be used: missing, readable by others, or not a key."""


class RunKey:
    """The secret of one run: tags messages and checks them."""

    __slots__ = ("_inner", "_key", "_outer")

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_SIZE:
            raise RunKeyError(f"a run key is {KEY_SIZE} bytes, not {len(key)}")
        self._key = key
        # RFC 2104 with the key's two blocks hashed once: a tag is then two SHA-256 states copied and finished, 0.52 µs
        # against 0.83 µs for a copy of hmac.new's state and 1.32 µs for hmac.digest (124 bytes, timeit, SHA-NI)
        block = key.ljust(_BLOCK, b"\0")
        self._inner = hashlib.sha256(bytes(b ^ 0x36 for b in block))
        self._outer = hashlib.sha256(bytes(b ^ 0x5C for b in block))

    def __repr__(self) -> str:
        return "RunKey(<secret>)"  # never its bytes, in a log or a traceback

    @classmethod
    def generate(cls) -> RunKey:
        return cls(secrets.token_bytes(KEY_SIZE))

    def tag(self, payload: bytes) -> bytes:
        """The tag of ``payload``: HMAC-SHA256, truncated."""
        inner = self._inner.copy()
        inner.update(payload)
        outer = self._outer.copy()
        outer.update(inner.digest())
        return outer.digest()[:TAG_SIZE]

    def sign(self, payload: bytes) -> bytes:
        """``payload`` followed by its tag."""
        return payload + self.tag(payload)

    def authentic(self, message: bytes) -> bool:
        """True if ``message`` ends in the tag of the bytes before it (compared in constant time)."""
        # tag() written out: a frame less on every message a node reads (0.1 µs of 0.8, bench/hot_path.py)
        inner = self._inner.copy()
        inner.update(message[:-TAG_SIZE])
        outer = self._outer.copy()
        outer.update(inner.digest())
        return hmac.compare_digest(message[-TAG_SIZE:], outer.digest()[:TAG_SIZE])

    def write(self, path: Path) -> None:
        """Save the key as hex text in a new file that only its owner may read (mode 0600)."""
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(descriptor, "w") as stream:
            stream.write(self._key.hex() + "\n")


def read_key(path: str | Path) -> RunKey:
    """The key in ``path``: 64 hexadecimal digits, in a file that group and others may not read or write."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except OSError as error:
        raise RunKeyError(f"{path}: {error.strerror.lower() if error.strerror else error}") from None
    if not stat.S_ISREG(mode):
        raise RunKeyError(f"{path}: not a file")
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise RunKeyError(f"{path}: mode {stat.S_IMODE(mode):04o} lets others read it; a run key's file is 0600 (chmod 600 {path})")
    try:
        with open(path, "rb") as stream:  # a key and its line end, never more: a file of any size is read in bounded memory
            text = stream.read(4 * KEY_SIZE).decode("ascii").strip()
        key = bytes.fromhex(text)
    except (OSError, UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_SIZE:
        raise RunKeyError(f"{path}: not a run key ({2 * KEY_SIZE} hexadecimal digits, as `{new_key_command(path)}` writes)")
    return RunKey(key)


def new_key_command(path: str | Path) -> str:
    """A shell command that writes a new key file at ``path``."""
    return f"umask 077; python3 -c 'import secrets; print(secrets.token_hex({KEY_SIZE}))' > {path}"
