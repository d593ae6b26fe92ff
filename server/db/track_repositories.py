"""Repository of the tracks tables (``track_models``); it never commits."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from server.db.track_models import TrackEpochRecord, TrackRecord


class TrackRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, row: TrackRecord) -> TrackRecord:
        self.session.add(row)
        self.session.flush()
        return row

    def get(self, track_id: str) -> TrackRecord | None:
        return self.session.get(TrackRecord, track_id)

    def advance(self, track_id: str, expected_sequence: int, values: dict[str, Any]) -> bool:
        """Store a new state if the track is still at ``expected_sequence`` (compare-and-set:
        of two replicas applying the same sequence number, one wins)."""
        result = self.session.execute(
            update(TrackRecord)
            .where(TrackRecord.id == track_id, TrackRecord.sequence == expected_sequence)
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        return int(getattr(result, "rowcount", 0) or 0) > 0

    def add_epoch(self, row: TrackEpochRecord) -> None:
        self.session.add(row)
        self.session.flush()

    def epochs(self, track_id: str, limit: int) -> Sequence[TrackEpochRecord]:
        return self.session.scalars(
            select(TrackEpochRecord)
            .where(TrackEpochRecord.track_id == track_id)
            .order_by(TrackEpochRecord.sequence)
            .limit(limit)
        ).all()

    def delete(self, track_id: str) -> bool:
        self.session.execute(
            delete(TrackEpochRecord)
            .where(TrackEpochRecord.track_id == track_id)
            .execution_options(synchronize_session=False)
        )
        result = self.session.execute(
            delete(TrackRecord)
            .where(TrackRecord.id == track_id)
            .execution_options(synchronize_session=False)
        )
        return int(getattr(result, "rowcount", 0) or 0) > 0

    def purge_expired(self, now: datetime) -> int:
        expired = select(TrackRecord.id).where(TrackRecord.expires_at < now)
        self.session.execute(
            delete(TrackEpochRecord)
            .where(TrackEpochRecord.track_id.in_(expired))
            .execution_options(synchronize_session=False)
        )
        result = self.session.execute(
            delete(TrackRecord)
            .where(TrackRecord.expires_at < now)
            .execution_options(synchronize_session=False)
        )
        return int(getattr(result, "rowcount", 0) or 0)
