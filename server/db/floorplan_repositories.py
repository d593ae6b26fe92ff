"""Repository of the floor-plan table (``floorplan_models``); it never commits."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.floorplan_models import FloorPlanRecord
from server.db.models import Level


class FloorPlanRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, level: Level) -> FloorPlanRecord | None:
        return self.session.scalars(
            select(FloorPlanRecord).where(FloorPlanRecord.level_pk == level.id)
        ).first()

    def add(self, row: FloorPlanRecord) -> FloorPlanRecord:
        self.session.add(row)
        self.session.flush()
        return row

    def flush(self) -> None:
        self.session.flush()

    def delete(self, row: FloorPlanRecord) -> None:
        self.session.delete(row)
        self.session.flush()
