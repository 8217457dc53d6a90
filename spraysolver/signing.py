"""The per-user key that signs checkpoints, so that a checkpoint edited after it was written
is refused even when its SHA-256 was recomputed.

The SHA-256 a checkpoint holds catches accidents (a flipped bit, a truncated file), not
edits: anyone can recompute it. The signature is an HMAC-SHA256 of that digest with a key
the output directory does not hold: 32 random bytes created on first use in
``checkpoint.key`` under the user's configuration directory (``$SPRAYSOLVER_CONFIG_DIR``,
else ``$XDG_CONFIG_HOME/spraysolver``, else ``~/.config/spraysolver``), readable by the user
only (mode 0600, its directory 0700). A checkpoint also names the key that signed it
(``key_id``, a digest of the key that does not reveal it), so that one signed by another
user or on another machine is told apart from one edited here.

Not protected: someone who can read the key (the user, root) can sign anything; the key
protects the checkpoint's content, not the output files (those are checked against the
digests the checkpoint holds).
"""

from __future__ import annotations

import hashlib
import hmac
import os
from pathlib import Path

CONFIG_ENV = "SPRAYSOLVER_CONFIG_DIR"
"""Environment variable naming the configuration directory (tests, shared accounts)."""

KEY_FILE = "checkpoint.key"
KEY_BYTES = 32


class SigningKeyError(OSError):
    """The key cannot be read or created (the message names the file and the reason)."""


def config_dir() -> Path:
    """The user's spraysolver configuration directory (module docstring)."""
    if os.environ.get(CONFIG_ENV):
        return Path(os.environ[CONFIG_ENV])
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "spraysolver"


def key_path() -> Path:
    """Where the signing key is kept."""
    return config_dir() / KEY_FILE


def key() -> bytes:
    """The signing key, created (mode 0600) if there is none yet; ``SigningKeyError`` if it
    cannot be read or created."""
    path = key_path()
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not path.exists():
            _create(path)
        text = path.read_text(encoding="ascii").strip()
        value = bytes.fromhex(text)
    except (OSError, ValueError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or str(err)
        raise SigningKeyError(
            f"cannot read or create the checkpoint key {path} ({reason})"
        ) from None
    if len(value) != KEY_BYTES:
        raise SigningKeyError(f"the checkpoint key {path} is not {KEY_BYTES} hex bytes; remove it")
    return value


def _create(path: Path) -> None:
    """Write a new random key to ``path``, whole or not at all: it is written to a private
    temporary file and linked to its name (``os.link`` fails if another process made the key
    first; that key is then used)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(os.urandom(KEY_BYTES).hex())
            handle.flush()
            os.fsync(handle.fileno())
        try:
            os.link(tmp, path)
        except FileExistsError:
            pass
    finally:
        tmp.unlink(missing_ok=True)


def key_id(secret: bytes) -> str:
    """A name of the key that does not reveal it (16 hex digits)."""
    return hashlib.sha256(b"spraysolver checkpoint key id\0" + secret).hexdigest()[:16]


def sign(digest: str) -> tuple[str, str]:
    """``(key_id, signature)`` of a hex ``digest`` with this user's key."""
    secret = key()
    return key_id(secret), hmac.new(secret, digest.encode(), hashlib.sha256).hexdigest()


def check(digest: str, signer: str, signature: str) -> str:
    """Why ``signature`` is not this user's signature of ``digest`` by ``signer``, or ``""``
    when it is: ``"elsewhere"`` for another key, ``"edited"`` for this key's name with a
    wrong signature."""
    secret = key()
    if not hmac.compare_digest(signer.encode(), key_id(secret).encode()):
        return "elsewhere"
    want = hmac.new(secret, digest.encode(), hashlib.sha256).hexdigest()
    return "" if hmac.compare_digest(signature.encode(), want.encode()) else "edited"
