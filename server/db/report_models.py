"""The table of published evaluation reports (migration 0009_eval_reports): what
``onelamp eval --publish`` sent for a building, so every console shows the same report.

``document`` is the stored answer of ``GET .../reports/{report_id}`` (its summary, the report
and the results, as the service checked them), loaded only when one report is asked for;
the other columns are its summary, for lists.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, Integer, LargeBinary, String
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime


class EvalReportRecord(Base):
    __tablename__ = "eval_reports"

    id: Mapped[int] = mapped_column(primary_key=True)
    # The public id (``GET .../reports/{report_id}``): random, so ids do not count reports.
    report_id: Mapped[str] = mapped_column(String(32), unique=True, index=True)
    # Deleting the building deletes its reports.
    building_pk: Mapped[int] = mapped_column(
        ForeignKey("buildings.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(200))
    dataset: Mapped[str | None] = mapped_column(String(200), nullable=True)
    modes: Mapped[list[Any]] = mapped_column(JSON)
    algorithms: Mapped[list[Any]] = mapped_column(JSON)
    row_count: Mapped[int] = mapped_column(Integer)
    result_count: Mapped[int] = mapped_column(Integer)
    size_bytes: Mapped[int] = mapped_column(Integer)
    document: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
