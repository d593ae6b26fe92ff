"""An API key's domain values: the scopes and what each grants, the principal a request acts
as, why a presented secret stands for none, and what one request's key checks hand on."""

from __future__ import annotations

from collections.abc import MutableMapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from server.db.models import ApiKey

SCOPES = ("locate", "survey", "admin")
# What each scope grants: admin grants everything; survey grants the admin data routes.
GRANTS = {"locate": {"locate"}, "survey": {"survey"}, "admin": {"locate", "survey", "admin"}}
BOOTSTRAP = "bootstrap-admin"


@dataclass(frozen=True)
class Principal:
    key_id: str
    name: str
    scopes: frozenset[str]
    # Accepted from this worker's last confirmed read while the database did not answer
    # (server.services.resilience); only the locate scope is served so.
    degraded: bool = False
    # The locate inputs' change count read with the key (repositories.ChangeCounter); None
    # when not read from the database (the bootstrap admin key, a degraded key).
    locate_inputs_epoch: int | None = None
    # The buildings the key may touch; None: every building (an unscoped or admin key).
    buildings: frozenset[str] | None = None

    def may(self, scope: str) -> bool:
        return any(scope in GRANTS[s] for s in self.scopes)

    def reaches(self, building_id: str) -> bool:
        """Whether the key may touch building ``building_id`` (existing or not)."""
        return self.buildings is None or building_id in self.buildings


class KeyRefused(StrEnum):
    """Why a presented secret stands for no principal."""

    unknown = "unknown"
    revoked = "revoked"


@dataclass(frozen=True)
class IssuedKey:
    """A key just issued: its row, and its secret, which is never stored or shown again."""

    row: ApiKey
    secret: str


@dataclass
class KeyCheck:
    """What the checks of one request's API key learned, kept on the request (the ASGI scope's
    ``state``) because that is all they share: the Idempotency-Key middleware runs before
    routing, the route's own check (``server.api.routing.KeyFirstRoute``) before FastAPI
    solves any dependency, and the audit and access-log middlewares after the answer. Routes
    and dependencies get the principal as a value, from ``server.api.deps.Caller``.

    Attributes
    ----------
    refused : set by the Idempotency-Key middleware when it looked the key up and found none,
        so the route charges that one failure without looking the key up again.
    looked_up : ``(secret, principal)``, set by ``server.api.deps.authenticate_first``
        before the body is read, so ``get_principal`` does not look the key up again.
    principal : the key the request acted as, set by ``server.api.deps.get_principal``
        (for the audit log and the access log).
    """

    refused: KeyRefused | None = None
    looked_up: tuple[str, Principal] | None = None
    principal: Principal | None = None


_KEY_CHECK = "onelamp_key_check"


def key_check(scope: MutableMapping[str, Any]) -> KeyCheck:
    """The request's :class:`KeyCheck` (``scope``: the ASGI scope, ``request.scope``)."""
    state: dict[str, Any] = scope.setdefault("state", {})
    found = state.get(_KEY_CHECK)
    if not isinstance(found, KeyCheck):
        found = state[_KEY_CHECK] = KeyCheck()
    return found


def authenticated_principal(scope: MutableMapping[str, Any]) -> Principal | None:
    """The key a finished request acted as, if it passed authentication (for middleware)."""
    found = scope.get("state", {}).get(_KEY_CHECK)
    return found.principal if isinstance(found, KeyCheck) else None
