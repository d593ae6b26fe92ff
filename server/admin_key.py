"""The bootstrap admin key: ``ONELAMP_ADMIN_KEY`` when set, else one generated once and kept in
the data directory (``admin-key``, readable by its owner only), so it survives a restart."""

from __future__ import annotations

import math
import os
import secrets
import stat
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

ENV_VAR = "ONELAMP_ADMIN_KEY"
FILE_NAME = "admin-key"
PREFIX = "olk-admin-"
#: The shortest admin key accepted, and the least character entropy it may have (Shannon's,
#: in bits per character, of the key's own characters): a random key of 32 hex digits scores
#: 3.7 on average and above 2.7 in 300 000 draws; a key of two or three characters far less.
MIN_LENGTH = 32
MIN_BITS_PER_CHAR = 2.5


class WeakAdminKey(ValueError):
    """``ONELAMP_ADMIN_KEY`` is too short or too predictable to guard the admin routes."""


def bits_per_char(secret: str) -> float:
    """The Shannon entropy of ``secret``'s character frequencies, in bits per character."""
    counts = Counter(secret)
    n = len(secret)
    return -sum(c / n * math.log2(c / n) for c in counts.values()) if n else 0.0


def weakness(secret: str) -> str | None:
    """Why ``secret`` is too weak for an admin key, or None when it is strong enough.

    Length at least :data:`MIN_LENGTH`, at least :data:`MIN_BITS_PER_CHAR` of character
    entropy, and not a shorter text repeated (``abcd`` × 8 scores 2 bits but ``0123…`` × 2
    scores 4). A simple screen against typed passwords, not a proof of randomness.
    """
    if len(secret) < MIN_LENGTH:
        return f"it has {len(secret)} characters; at least {MIN_LENGTH} are needed"
    if secret in (secret + secret)[1:-1]:
        return "it is a shorter text repeated"
    bits = bits_per_char(secret)
    if bits < MIN_BITS_PER_CHAR:
        return (
            f"its characters carry {bits:.1f} bits each; at least {MIN_BITS_PER_CHAR:.1f} "
            "are needed (too few distinct characters)"
        )
    return None


def check_strength(secret: str) -> None:
    """Raise :class:`WeakAdminKey` with a message saying why and what to do."""
    reason = weakness(secret)
    if reason is not None:
        raise WeakAdminKey(
            f"{ENV_VAR} is too weak: {reason}. Use a random key, e.g. "
            f"`python -c 'import secrets; print(secrets.token_urlsafe(32))'`, or unset it to "
            "let the server generate one."
        )


@dataclass(frozen=True)
class AdminKey:
    """The admin key in force and where it came from.

    Attributes
    ----------
    secret : str
        The key itself.
    source : {"environment", "created", "stored"}
        ``ONELAMP_ADMIN_KEY``, generated just now, or read from ``path``.
    path : Path or None
        The file holding it (None when it comes from the environment).
    """

    secret: str
    source: Literal["environment", "created", "stored"]
    path: Path | None = None


def key_path(data_dir: Path) -> Path:
    """Where the generated admin key of ``data_dir`` is kept."""
    return data_dir / FILE_NAME


def _read(path: Path) -> str | None:
    try:
        text = path.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        return None
    if not text:
        raise ValueError(f"{path} is empty; delete it to generate a new admin key")
    # A file another user could read is tightened rather than trusted as it is.
    if stat.S_IMODE(path.stat().st_mode) & 0o077:
        path.chmod(0o600)
    return text


def _create(path: Path, secret: str | None = None) -> str | None:
    """Write a new key (``secret``, default a new admin key) to ``path`` with mode 0600; None
    when another process won the race.

    The key is written to a private temporary file first and published with a hard link,
    which fails if ``path`` exists: two servers (or workers) starting at once never each keep
    their own key, and no reader ever sees a half-written file."""
    secret = secret or f"{PREFIX}{secrets.token_urlsafe(24)}"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(secret + "\n")
        os.link(tmp, path)
    except FileExistsError:
        return None
    finally:
        tmp.unlink(missing_ok=True)
    return secret


def stored_secret(path: Path, make: Callable[[], str]) -> str:
    """The secret kept in ``path``, else ``make()`` written there once (mode 0600; a
    concurrent start keeps the first one written)."""
    found = _read(path)
    if found is not None:
        return found
    created = _create(path, make())
    if created is not None:
        return created
    stored = _read(path)
    if stored is None:  # created and deleted again between our two looks
        raise ValueError(f"{path} vanished while it was being read; start again")
    return stored


def existing_admin_key(data_dir: Path, environ: dict[str, str] | None = None) -> AdminKey | None:
    """The environment's admin key, else the stored one, else None (nothing is written).

    Raises
    ------
    WeakAdminKey
        When ``ONELAMP_ADMIN_KEY`` is set to a weak key (:func:`weakness`).
    """
    env = os.environ if environ is None else environ
    given = env.get(ENV_VAR, "").strip()
    if given:
        check_strength(given)
        return AdminKey(given, "environment")
    path = key_path(data_dir)
    stored = _read(path)
    return None if stored is None else AdminKey(stored, "stored", path)


def resolve_admin_key(data_dir: Path, environ: dict[str, str] | None = None) -> AdminKey:
    """The admin key in force: the environment's, else the stored one, else a new one.

    Parameters
    ----------
    data_dir : Path
        The service's data directory (``ONELAMP_DATA_DIR``); created when a key is written.
    environ : dict, optional
        The environment to read ``ONELAMP_ADMIN_KEY`` from (default ``os.environ``).

    Returns
    -------
    AdminKey
    """
    found = existing_admin_key(data_dir, environ)
    if found is not None:
        return found
    path = key_path(data_dir)
    created = _create(path)
    if created is not None:
        return AdminKey(created, "created", path)
    stored = _read(path)
    if stored is None:  # created and deleted again between our two looks
        raise ValueError(f"{path} vanished while it was being read; start again")
    return AdminKey(stored, "stored", path)
