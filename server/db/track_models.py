"""Tables of the tracks API (migration 0005_tracks): a track's filter state and its epochs.

- ``tracks``: one per track; ``state`` is the filter's whole state (JSON, see
  ``TrackFilter.to_dict``), ``sequence`` the last epoch applied (compare-and-set on it orders
  concurrent posts across replicas), ``expires_at`` the idle expiry.
- ``track_epochs``: one per applied epoch: the smoother's nodes, the outcome of every
  measurement and the filtered state at the epoch's last stamp.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Float, ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime


class TrackRecord(Base):
    __tablename__ = "tracks"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    building_pk: Mapped[int] = mapped_column(
        ForeignKey("buildings.id", ondelete="CASCADE"), index=True
    )
    # The building's slug as well, so a track is answered without another lookup.
    building_id: Mapped[str] = mapped_column(String(64))
    camera_id: Mapped[str] = mapped_column(String(64))
    # The fix log's keyed pseudonym (HMAC-SHA256) of the device id the app gave, or null.
    device_hash: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    key_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    sequence: Mapped[int] = mapped_column(Integer)
    state: Mapped[dict[str, Any]] = mapped_column(JSON)
    level_ordinal: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime())
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime(), index=True)


class TrackEpochRecord(Base):
    __tablename__ = "track_epochs"
    __table_args__ = (UniqueConstraint("track_id", "sequence"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    track_id: Mapped[str] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"), index=True)
    sequence: Mapped[int] = mapped_column(Integer)
    t_end: Mapped[float | None] = mapped_column(Float, nullable=True)
    nodes: Mapped[list[Any]] = mapped_column(JSON)
    outcomes: Mapped[list[Any]] = mapped_column(JSON)
    estimate: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
