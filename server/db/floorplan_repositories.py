"""Repository of the floor-plan table (``floorplan_models``); it never commits."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.db.floorplan_models import FloorPlanRecord
from server.db.models import Building, Level


class FloorPlanRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, level: Level) -> FloorPlanRecord | None:
        return self.session.scalars(
            select(FloorPlanRecord).where(FloorPlanRecord.level_pk == level.id)
        ).first()

    def for_building(self, building: Building) -> list[tuple[FloorPlanRecord, int]]:
        """A level's plan is one of a handful: the list is never long enough to page."""
        rows = self.session.execute(
            select(FloorPlanRecord, Level.ordinal)
            .join(Level, Level.id == FloorPlanRecord.level_pk)
            .where(Level.building_pk == building.id)
            .order_by(Level.ordinal)
        ).all()
        return [(plan, int(ordinal)) for plan, ordinal in rows]

    def add(self, row: FloorPlanRecord) -> FloorPlanRecord:
        self.session.add(row)
        self.session.flush()
        return row

    def flush(self) -> None:
        self.session.flush()

    def delete(self, row: FloorPlanRecord) -> None:
        self.session.delete(row)
        self.session.flush()
