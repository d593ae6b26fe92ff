"""API keys (scope ``admin``): issue, list, revoke.

The routes own the HTTP (status codes); they call the service and answer rows through the
response models (``from_attributes``).
"""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from server.api.deps import Caller, PagingDep, SessionDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.api.schemas import Page
from server.errors import Forbidden, NotFound, Unauthorized, ValidationFailed, responses
from server.keys import schemas, service

router = APIRouter(prefix="/v1/keys", tags=["keys"], route_class=KeyFirstRoute)

AUTH = (Unauthorized, Forbidden, ValidationFailed)


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.KeyCreated,
    responses=responses(*AUTH),
)
@route_policy(scope="admin")
def create_key(body: schemas.KeyCreate, session: SessionDep, _: Caller) -> schemas.KeyCreated:
    issued = service.issue_key(session, body.name, list(body.scopes), body.buildings)
    return schemas.KeyCreated.of(issued)


@router.get("", response_model=Page[schemas.KeyOut], responses=responses(*AUTH))
@route_policy(scope="admin")
def list_keys(session: SessionDep, _: Caller, paging: PagingDep) -> dict:
    rows, total = service.list_keys(session, limit=paging.limit, offset=paging.offset)
    return {"items": [schemas.KeyOut.model_validate(k) for k in rows], "total": total}


@router.delete(
    "/{key_id}", status_code=status.HTTP_204_NO_CONTENT, responses=responses(*AUTH, NotFound)
)
@route_policy(scope="admin")
def revoke_key(key_id: str, session: SessionDep, _: Caller) -> Response:
    service.revoke_key(session, key_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
