"""Evaluation reports of a building: publish, list, read and delete
(docs/api.md#evaluation-reports).

A report is stored as the JSON its read returns, written once: reading one sends those bytes
without parsing them again, and a report is never edited (publish a new one instead).
"""

from __future__ import annotations

import json
import secrets
from typing import Any

from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.models import Building
from server.db.report_models import EvalReportRecord
from server.db.report_repositories import EvalReportRepository
from server.errors import Conflict, NotFound, PayloadTooLarge
from server.settings import Settings

_TEXT = 200


def _label(value: Any) -> str | None:
    return str(value)[:_TEXT] if isinstance(value, str | int) and str(value).strip() else None


def _ordered(values: list[Any]) -> list[str]:
    return list(dict.fromkeys(str(v) for v in values if isinstance(v, str)))


def _document(out: dict[str, Any]) -> bytes:
    """The stored JSON, its ``bytes`` its own length (a few passes: the digits count too)."""
    document = b""
    for _ in range(4):
        out["bytes"] = len(document)
        document = json.dumps(out, separators=(",", ":"), allow_nan=False).encode()
        if out["bytes"] == len(document):
            break
    return document


def summary(row: EvalReportRecord, building_id: str) -> dict[str, Any]:
    return {
        "report_id": row.report_id,
        "building_id": building_id,
        "name": row.name,
        "dataset": row.dataset,
        "modes": row.modes,
        "algorithms": row.algorithms,
        "row_count": row.row_count,
        "result_count": row.result_count,
        "bytes": row.size_bytes,
        "created_at": row.created_at,
    }


def publish(
    session: Session,
    settings: Settings,
    building: Building,
    name: str | None,
    report: dict[str, Any],
    results: list[dict[str, Any]],
) -> EvalReportRecord:
    """Store a report (``report.json``'s object) and its results for ``building``.

    Raises
    ------
    Conflict
        The building already keeps ``max_reports_per_building`` reports.
    PayloadTooLarge
        The stored document would pass ``max_report_bytes``.
    """
    repo = EvalReportRepository(session)
    if repo.count(building) >= settings.max_reports_per_building:
        raise Conflict(
            f"Building {building.building_id!r} keeps {settings.max_reports_per_building} "
            "reports already; delete one first."
        )
    meta = report.get("meta") or {}
    rows = report.get("rows") or []
    dataset = _label(meta.get("dataset_name")) or _label(meta.get("dataset"))
    row = EvalReportRecord(
        report_id=secrets.token_hex(8),
        building_pk=building.id,
        name=name or dataset or "evaluation report",
        dataset=dataset,
        modes=_ordered([r.get("mode") for r in rows] + [r.get("mode") for r in results]),
        algorithms=_ordered([r.get("algorithm") for r in rows]),
        row_count=len(rows),
        result_count=len(results),
        size_bytes=0,
        document=b"",
        created_at=utcnow(),
    )
    out = {**summary(row, building.building_id), "report": report, "results": results}
    out["created_at"] = row.created_at.isoformat()
    document = _document(out)
    if len(document) > settings.max_report_bytes:
        raise PayloadTooLarge(
            f"The report takes {len(document)} bytes stored; the limit is "
            f"{settings.max_report_bytes}."
        )
    row.size_bytes, row.document = len(document), document
    return repo.add(row)


def list_all(session: Session, building: Building) -> list[EvalReportRecord]:
    return EvalReportRepository(session).for_building(building)


def get(session: Session, building: Building, report_id: str) -> EvalReportRecord:
    row = EvalReportRepository(session).get(building, report_id)
    if row is None:
        raise NotFound(f"Building {building.building_id!r} has no report {report_id!r}.")
    return row


def delete(session: Session, building: Building, report_id: str) -> None:
    repo = EvalReportRepository(session)
    repo.delete(get(session, building, report_id))
