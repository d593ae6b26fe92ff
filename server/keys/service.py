"""API keys: issuing, listing and revoking them, hashing and checking secrets.

Each function works inside the caller's session and never commits: the request owns the
transaction. It takes plain values and returns rows or domain values
(``server/keys/domain.py``), never request or response bodies.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from collections.abc import Sequence
from dataclasses import replace

from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.models import ApiKey
from server.db.repositories import ApiKeyRepository
from server.errors import NotFound
from server.keys.domain import BOOTSTRAP, SCOPES, IssuedKey, KeyRefused, Principal
from server.services import resilience

SECRET_PREFIX = "olk"


def hash_secret(secret: str) -> str:
    return hashlib.sha256(secret.encode("utf-8")).hexdigest()


def issue_key(
    session: Session, name: str, scopes: list[str], buildings: list[str] | None = None
) -> IssuedKey:
    """Create a key; returns the row and the secret, which is never stored or shown again.

    ``buildings`` limits the key to those building ids (None: every building); an admin key
    always has every building, so the caller refuses the two together.
    """
    key_id = f"key_{secrets.token_hex(6)}"
    secret = f"{SECRET_PREFIX}.{key_id}.{secrets.token_urlsafe(32)}"
    row = ApiKey(
        key_id=key_id,
        name=name,
        scopes=sorted(set(scopes), key=SCOPES.index),
        secret_hash=hash_secret(secret),
        created_at=utcnow(),
        buildings=None if buildings is None else sorted(set(buildings)),
    )
    ApiKeyRepository(session).add(row)
    return IssuedKey(row, secret)


def list_keys(session: Session, *, limit: int, offset: int) -> tuple[Sequence[ApiKey], int]:
    """One page of the keys (revoked ones included), and how many there are."""
    return ApiKeyRepository(session).list(limit=limit, offset=offset)


def revoke_key(session: Session, key_id: str) -> ApiKey:
    """Revoke key ``key_id``: every worker refuses it from its next request on."""
    repo = ApiKeyRepository(session)
    key = repo.get(key_id)
    if key is None:
        raise NotFound(f"Key '{key_id}' does not exist.")
    repo.revoke(key)
    return key


#: How long a key this worker confirmed still passes a lockout of its client address.
KNOWN_KEY_WINDOW_S = 3600.0


def known_to_this_worker(secret: str, admin_key_hash: str | None) -> bool:
    """Whether ``secret`` is the admin key or one this worker confirmed valid within
    :data:`KNOWN_KEY_WINDOW_S`, no revocation having been read since: a client address locked
    out for failed authentications still lets such a key through to the normal per-request
    check, so phones behind the same NAT as a misbehaving client keep working. No database
    read: a guess matches a known key only by finding a secret."""
    digest = hash_secret(secret)
    if admin_key_hash is not None and hmac.compare_digest(digest, admin_key_hash):
        return True
    fallbacks = resilience.current()
    return fallbacks is not None and fallbacks.keys.recent(digest, KNOWN_KEY_WINDOW_S) is not None


def well_formed(secret: str) -> bool:
    """Whether ``secret`` has the shape of an issued key (``olk.<key id>.<token>``)."""
    parts = secret.split(".")
    return len(parts) == 3 and parts[0] == SECRET_PREFIX and len(secret) <= 200


def is_admin_key(secret: str, admin_key_hash: str | None) -> bool:
    return admin_key_hash is not None and hmac.compare_digest(hash_secret(secret), admin_key_hash)


def authenticate(session: Session, secret: str, admin_key_hash: str | None) -> Principal | None:
    """The principal a presented secret stands for, or None (see :func:`check_key`)."""
    found = check_key(session, secret, admin_key_hash)
    return found if isinstance(found, Principal) else None


def check_key(session: Session, secret: str, admin_key_hash: str | None) -> Principal | KeyRefused:
    """The principal a presented secret stands for, or why it stands for none.

    Only a secret that matches a revoked key's hash is called revoked: a wrong secret for an
    existing key id is as unknown as one that names no key.

    Looked up on every request (one indexed query), so a revoked key stops working at once
    on every worker. Only while the database does not answer is a key accepted from this
    worker's last confirmed read, for ``db_outage_grace_s`` and only if no revocation has been
    read since (``server.services.resilience``).
    """
    if admin_key_hash is not None and hmac.compare_digest(hash_secret(secret), admin_key_hash):
        return Principal(BOOTSTRAP, BOOTSTRAP, frozenset({"admin"}))
    if not well_formed(secret):
        return KeyRefused.unknown
    parts = secret.split(".")
    digest = hash_secret(secret)
    fallbacks = resilience.current()
    try:
        found = ApiKeyRepository(session).get_with_revocations(parts[1])
    except Exception as exc:
        # The database did not answer: a key this worker confirmed recently still locates.
        cached = fallbacks.keys.recent(digest, fallbacks.grace_s) if fallbacks else None
        if not resilience.is_db_down(exc) or not isinstance(cached, Principal):
            raise
        resilience.reset_session(session)
        return replace(cached, degraded=True, locate_inputs_epoch=None)
    if found is None:
        return KeyRefused.unknown
    row, revocations, epoch = found
    if fallbacks is not None:
        fallbacks.keys.saw_revocations(revocations)
    if not hmac.compare_digest(row.secret_hash, digest):
        return KeyRefused.unknown
    if row.revoked_at is not None:
        if fallbacks is not None:
            fallbacks.keys.forget(digest)
        return KeyRefused.revoked
    reach = None if row.buildings is None or "admin" in row.scopes else frozenset(row.buildings)
    principal = Principal(row.key_id, row.name, frozenset(row.scopes), buildings=reach)
    if fallbacks is not None:
        fallbacks.keys.confirm(digest, principal, revocations)
    return replace(principal, locate_inputs_epoch=epoch)
