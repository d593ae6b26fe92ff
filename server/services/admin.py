"""Camera profiles: create, read, replace.

Each function works inside the caller's session and never commits: the request owns the
transaction. Buildings, levels and lamps are ``server/buildings``.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from server.api import schemas
from server.db.models import CameraProfile
from server.db.repositories import (
    CameraRepository,
)
from server.errors import AlreadyExists, NotFound

# --------------------------------------------------------------------------- cameras


def camera_columns(body: schemas.CameraFields) -> dict[str, Any]:
    cols = body.model_dump(exclude={"camera_id", "photodiode"})
    cols["photodiode"] = body.photodiode.model_dump(exclude_none=True) if body.photodiode else None
    return cols


def get_camera(session: Session, camera_id: str) -> CameraProfile:
    cam = CameraRepository(session).get(camera_id)
    if cam is None:
        raise NotFound(f"Camera profile '{camera_id}' does not exist.")
    return cam


def create_camera(session: Session, body: schemas.CameraCreate) -> CameraProfile:
    repo = CameraRepository(session)
    if repo.get(body.camera_id) is not None:
        raise AlreadyExists(f"Camera profile '{body.camera_id}' already exists.")
    return repo.add(CameraProfile(camera_id=body.camera_id, **camera_columns(body)))


def replace_camera(cam: CameraProfile, body: schemas.CameraFields) -> CameraProfile:
    for name, value in camera_columns(body).items():
        setattr(cam, name, value)
    return cam
