"""Camera profiles: the rules over the rows.

Each function works inside the caller's session and never commits: the request owns the
transaction. It takes domain values (``server/cameras/domain.py``) and returns rows, never
request or response bodies; the routes own status codes, ETags and headers. A profile's
writes count as changes to the locate inputs through the session's flush hook
(``server/db/repositories.count_locate_input_changes_in_flush``).
"""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy.orm import Session

from server.cameras.domain import CameraSpec
from server.db.models import CameraProfile
from server.db.repositories import CameraRepository
from server.errors import AlreadyExists, NotFound


def get_camera(session: Session, camera_id: str) -> CameraProfile:
    cam = CameraRepository(session).get(camera_id)
    if cam is None:
        raise NotFound(f"Camera profile '{camera_id}' does not exist.")
    return cam


def list_cameras(
    session: Session, *, limit: int, offset: int
) -> tuple[Sequence[CameraProfile], int]:
    """One page of the profiles, and how many there are."""
    return CameraRepository(session).list(limit=limit, offset=offset)


def create_camera(session: Session, camera_id: str, spec: CameraSpec) -> CameraProfile:
    repo = CameraRepository(session)
    if repo.get(camera_id) is not None:
        raise AlreadyExists(f"Camera profile '{camera_id}' already exists.")
    return repo.add(CameraProfile(camera_id=camera_id, **spec.columns()))


def replace_camera(cam: CameraProfile, spec: CameraSpec) -> CameraProfile:
    """Overwrite every registered column of ``cam`` with ``spec``."""
    for name, value in spec.columns().items():
        setattr(cam, name, value)
    return cam


def delete_camera(session: Session, cam: CameraProfile) -> None:
    CameraRepository(session).delete(cam)
