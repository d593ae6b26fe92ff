"""Camera profiles (scope ``survey``).

The routes own the HTTP: status codes, ``ETag`` and ``Location`` headers, ``If-Match``. They
turn bodies into domain values (``CameraFields.spec``), call the service, and answer rows
through the response model (``from_attributes``).
"""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from server.api.conditional import check_if_match, etag
from server.api.deps import Caller, IfMatch, PagingDep, SessionDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.api.schemas import Page
from server.cameras import schemas, service
from server.errors import (
    AlreadyExists,
    Forbidden,
    NotFound,
    PreconditionFailed,
    PreconditionRequired,
    Unauthorized,
    ValidationFailed,
    responses,
)

router = APIRouter(prefix="/v1/cameras", tags=["cameras"], route_class=KeyFirstRoute)

AUTH = (Unauthorized, Forbidden, ValidationFailed)
WRITE = (*AUTH, NotFound, PreconditionFailed, PreconditionRequired)


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.CameraOut,
    responses=responses(*AUTH, AlreadyExists),
)
@route_policy(scope="survey")
def create_camera(
    body: schemas.CameraCreate, session: SessionDep, _: Caller, response: Response
) -> schemas.CameraOut:
    cam = service.create_camera(session, body.camera_id, body.spec())
    response.headers["ETag"] = etag(cam.version)
    response.headers["Location"] = f"/v1/cameras/{cam.camera_id}"
    return schemas.CameraOut.model_validate(cam)


@router.get("", response_model=Page[schemas.CameraOut], responses=responses(*AUTH))
@route_policy(scope="survey")
def list_cameras(session: SessionDep, _: Caller, paging: PagingDep) -> dict:
    rows, total = service.list_cameras(session, limit=paging.limit, offset=paging.offset)
    return {"items": [schemas.CameraOut.model_validate(c) for c in rows], "total": total}


@router.get("/{camera_id}", response_model=schemas.CameraOut, responses=responses(*AUTH, NotFound))
@route_policy(scope="survey")
def get_camera(
    camera_id: str, session: SessionDep, _: Caller, response: Response
) -> schemas.CameraOut:
    cam = service.get_camera(session, camera_id)
    response.headers["ETag"] = etag(cam.version)
    return schemas.CameraOut.model_validate(cam)


@router.put("/{camera_id}", response_model=schemas.CameraOut, responses=responses(*WRITE))
@route_policy(scope="survey")
def replace_camera(
    camera_id: str,
    body: schemas.CameraPut,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.CameraOut:
    if body.camera_id is not None and body.camera_id != camera_id:
        raise ValidationFailed("The body's camera_id differs from the one in the path.")
    cam = service.get_camera(session, camera_id)
    check_if_match(if_match, cam.version, f"camera '{camera_id}'")
    service.replace_camera(cam, body.spec())
    session.flush()
    response.headers["ETag"] = etag(cam.version)
    return schemas.CameraOut.model_validate(cam)


@router.delete("/{camera_id}", status_code=status.HTTP_204_NO_CONTENT, responses=responses(*WRITE))
@route_policy(scope="survey")
def delete_camera(
    camera_id: str, session: SessionDep, _: Caller, if_match: IfMatch = None
) -> Response:
    cam = service.get_camera(session, camera_id)
    check_if_match(if_match, cam.version, f"camera '{camera_id}'")
    service.delete_camera(session, cam)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
