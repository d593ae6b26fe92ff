"""The server secret that keys device-id pseudonyms (docs/api.md#privacy-and-fix-log).

``ONELAMP_DEVICE_ID_KEY`` when set, else one generated once and kept in the data directory
(``device-id-key``, readable by its owner only), like the generated admin key
(:mod:`server.admin_key`). It never goes into the database: a copy of the fix log alone does
not let anyone test guessed device ids against its pseudonyms. Replicas that share a database
must share this key (set the variable), or each one's pseudonyms differ and an erasure sent
to one replica misses the rows another wrote.
"""

from __future__ import annotations

import secrets
from pathlib import Path

from server.admin_key import stored_secret, weakness

ENV_VAR = "ONELAMP_DEVICE_ID_KEY"
FILE_NAME = "device-id-key"


class WeakDeviceIdKey(ValueError):
    """``ONELAMP_DEVICE_ID_KEY`` is too short or too predictable to key the pseudonyms."""


def resolve_device_key(given: str | None, data_dir: Path) -> bytes:
    """The device-id key in force: ``given`` (the setting), else the data directory's.

    Raises
    ------
    WeakDeviceIdKey
        When ``given`` fails the admin key's strength rules (:func:`server.admin_key.weakness`).
    """
    if given:
        reason = weakness(given)
        if reason is not None:
            raise WeakDeviceIdKey(f"{ENV_VAR} is too weak: {reason}.")
        return given.encode("utf-8")
    secret = stored_secret(data_dir / FILE_NAME, lambda: secrets.token_urlsafe(32))
    return secret.encode("utf-8")
