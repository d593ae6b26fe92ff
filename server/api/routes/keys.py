"""API keys (scope ``admin``)."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from server.api import schemas
from server.api.deps import AdminKey, PagingDep, SessionDep
from server.db.repositories import ApiKeyRepository
from server.errors import Forbidden, NotFound, Unauthorized, ValidationFailed, responses
from server.services.keys import issue_key
from server.services.views import key_view

router = APIRouter(prefix="/v1/keys", tags=["keys"])

AUTH = (Unauthorized, Forbidden, ValidationFailed)


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.KeyCreated,
    responses=responses(*AUTH),
)
def create_key(body: schemas.KeyCreate, session: SessionDep, _: AdminKey) -> dict:
    row, secret = issue_key(session, body.name, list(body.scopes), body.buildings)
    return {**key_view(row), "secret": secret}


@router.get("", response_model=schemas.Page[schemas.KeyOut], responses=responses(*AUTH))
def list_keys(session: SessionDep, _: AdminKey, paging: PagingDep) -> dict:
    rows, total = ApiKeyRepository(session).list(limit=paging.limit, offset=paging.offset)
    return {"items": [key_view(k) for k in rows], "total": total}


@router.delete(
    "/{key_id}", status_code=status.HTTP_204_NO_CONTENT, responses=responses(*AUTH, NotFound)
)
def revoke_key(key_id: str, session: SessionDep, _: AdminKey) -> Response:
    repo = ApiKeyRepository(session)
    key = repo.get(key_id)
    if key is None:
        raise NotFound(f"Key '{key_id}' does not exist.")
    repo.revoke(key)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
