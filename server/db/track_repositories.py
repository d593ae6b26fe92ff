"""Repository of the tracks tables (``track_models``); it never commits."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from server.db.models import Level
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

    def levels(self, building_pk: int) -> dict[int, tuple[float, str]]:
        """Floor elevation (m) and short name of every level of the building, by ordinal
        (the barometer's level, docs/tracking.md#barometer)."""
        rows = self.session.execute(
            select(Level.ordinal, Level.elevation_m, Level.short_name).where(
                Level.building_pk == building_pk
            )
        )
        return {int(o): (float(e), str(n)) for o, e, n in rows}

    def advance(self, track_id: str, expected_sequence: int, values: dict[str, Any]) -> bool:
        """Store a new state if the track is still at ``expected_sequence`` (compare-and-set:
        of two replicas applying the same sequence number, one wins)."""
        result = self.session.execute(
            update(TrackRecord)
            .where(TrackRecord.id == track_id, TrackRecord.sequence == expected_sequence)
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result) > 0

    def add_epoch(self, row: TrackEpochRecord) -> None:
        self.session.add(row)
        self.session.flush()

    def epochs(self, track_id: str, limit: int, since: datetime) -> Sequence[TrackEpochRecord]:
        """The track's epochs stored at or after ``since``, in sequence order."""
        return self.session.scalars(
            select(TrackEpochRecord)
            .where(TrackEpochRecord.track_id == track_id, TrackEpochRecord.created_at >= since)
            .order_by(TrackEpochRecord.sequence)
            .limit(limit)
        ).all()

    def purge_epochs_before(self, track_id: str, cutoff: datetime) -> int:
        """Delete the track's epochs stored before ``cutoff`` (its retention)."""
        result = self.session.execute(
            delete(TrackEpochRecord)
            .where(TrackEpochRecord.track_id == track_id, TrackEpochRecord.created_at < cutoff)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result)

    def delete(self, track_id: str) -> bool:
        return self._delete(TrackRecord.id == track_id) > 0

    def delete_device(
        self, device_hashes: Collection[str], building_ids: Collection[str] | None
    ) -> int:
        """Delete a device's tracks (any of its pseudonyms) and their epochs: in the buildings
        named, or everywhere."""
        cond = [TrackRecord.device_hash.in_(sorted(device_hashes))]
        if building_ids is not None:
            cond.append(TrackRecord.building_id.in_(sorted(building_ids)))
        return self._delete(*cond)

    def purge_expired(self, now: datetime) -> int:
        return self._delete(TrackRecord.expires_at < now)

    def purge_idle_before(self, building_pk: int, cutoff: datetime) -> int:
        """Delete the building's tracks last advanced before ``cutoff`` (its retention)."""
        return self._delete(TrackRecord.building_pk == building_pk, TrackRecord.updated_at < cutoff)

    def _delete(self, *where: Any) -> int:
        """Delete the tracks matching ``where`` and their epochs; how many tracks."""
        ids = select(TrackRecord.id).where(*where)
        self.session.execute(
            delete(TrackEpochRecord)
            .where(TrackEpochRecord.track_id.in_(ids.scalar_subquery()))
            .execution_options(synchronize_session=False)
        )
        result = self.session.execute(
            delete(TrackRecord).where(*where).execution_options(synchronize_session=False)
        )
        return _rowcount(result)


def _rowcount(result: Any) -> int:
    return int(getattr(result, "rowcount", 0) or 0)
