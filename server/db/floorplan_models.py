"""The table of level floor plans (migration 0007_floor_plans): one image per level, kept
server-side so every installer sees the same plan, and the control points that place it.

``control_points`` is the list the survey sent (``{"pixel": [u, v], "position": [x, y]}``),
``model`` the fit chosen for it (``similarity`` or ``affine``); the fit itself is computed
again on every read (a few points: microseconds), so it can never disagree with them.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, Integer, LargeBinary, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime


class FloorPlanRecord(Base):
    __tablename__ = "floor_plans"

    id: Mapped[int] = mapped_column(primary_key=True)
    # The level it belongs to; deleting the level (or its building) deletes it.
    level_pk: Mapped[int] = mapped_column(
        ForeignKey("levels.id", ondelete="CASCADE"), unique=True, index=True
    )
    media_type: Mapped[str] = mapped_column(String(32))
    width_px: Mapped[int] = mapped_column(Integer)
    height_px: Mapped[int] = mapped_column(Integer)
    # Loaded only when the image itself is asked for (a list of plans reads none).
    image: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    size_bytes: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64))
    control_points: Mapped[list[Any]] = mapped_column(JSON)
    model: Mapped[str | None] = mapped_column(String(16), nullable=True)
    version: Mapped[int] = mapped_column(Integer)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime())
    # Optimistic locking, as the other survey tables: racing writers cannot both win.
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012
