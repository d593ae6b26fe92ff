"""An API key's domain values: the scopes and what each grants, the principal a request acts
as, and why a presented secret stands for none."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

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
