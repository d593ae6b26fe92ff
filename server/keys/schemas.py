"""Request and response bodies of API keys (docs/api.md#keys).

A key row becomes :class:`KeyOut` from its attributes; :class:`KeyCreated` adds the secret,
which is shown once.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import Field, StringConstraints, model_validator

from server.api.schemas import Request, Response, Slug
from server.keys.domain import IssuedKey

Scope = Literal["locate", "survey", "admin"]


class KeyCreate(Request):
    name: Annotated[str, StringConstraints(min_length=1, max_length=200)]
    scopes: Annotated[list[Scope], Field(min_length=1, max_length=3)]
    buildings: Annotated[
        list[Slug] | None,
        Field(
            min_length=1,
            max_length=100,
            description="The building ids the key may touch (docs/api.md#building-scoped-keys); "
            "absent or null: every building. Not allowed with the admin scope, which always "
            "reaches every building.",
        ),
    ] = None

    @model_validator(mode="after")
    def _admin_reaches_everything(self) -> KeyCreate:
        if self.buildings is not None and "admin" in self.scopes:
            raise ValueError("an admin key reaches every building: omit buildings")
        return self


class KeyOut(Response):
    key_id: str
    name: str
    scopes: list[str]
    buildings: list[str] | None = None
    created_at: datetime
    revoked_at: datetime | None


class KeyCreated(KeyOut):
    secret: str

    @classmethod
    def of(cls, issued: IssuedKey) -> KeyCreated:
        """The answer to issuing a key: the row's fields and the secret."""
        return cls.model_validate(
            {**KeyOut.model_validate(issued.row).model_dump(), "secret": issued.secret}
        )
