"""Repository of the evaluation-report table (``report_models``); it never commits."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.db.models import Building
from server.db.report_models import EvalReportRecord


class EvalReportRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, building: Building, report_id: str) -> EvalReportRecord | None:
        return self.session.scalars(
            select(EvalReportRecord).where(
                EvalReportRecord.building_pk == building.id,
                EvalReportRecord.report_id == report_id,
            )
        ).first()

    def for_building(self, building: Building) -> list[EvalReportRecord]:
        """Newest first; bounded by ``max_reports_per_building``, so never paged."""
        return list(
            self.session.scalars(
                select(EvalReportRecord)
                .where(EvalReportRecord.building_pk == building.id)
                .order_by(EvalReportRecord.created_at.desc(), EvalReportRecord.id.desc())
            )
        )

    def count(self, building: Building) -> int:
        return int(
            self.session.scalar(
                select(func.count())
                .select_from(EvalReportRecord)
                .where(EvalReportRecord.building_pk == building.id)
            )
            or 0
        )

    def add(self, row: EvalReportRecord) -> EvalReportRecord:
        self.session.add(row)
        self.session.flush()
        return row

    def delete(self, row: EvalReportRecord) -> None:
        self.session.delete(row)
        self.session.flush()
