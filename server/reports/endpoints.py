"""``/v1/buildings/{building_id}/reports`` (scope ``survey``): evaluation reports published by
``onelamp eval --publish``, listed and drawn by the console (docs/api.md#evaluation-reports)."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from server.api.deps import Caller, SessionDep, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.buildings import service as buildings
from server.errors import (
    Conflict,
    Forbidden,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.reports import schemas, service

router = APIRouter(tags=["evaluation reports"], route_class=KeyFirstRoute)
REPORTS = "/v1/buildings/{building_id}/reports"

AUTH = (Unauthorized, Forbidden, ValidationFailed, NotFound)


@router.post(
    REPORTS,
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.EvalReportSummary,
    responses=responses(*AUTH, Conflict, PayloadTooLarge, UnsupportedMediaType),
    summary="Publish an evaluation report (onelamp eval's report.json and its results)",
    description="Stores `report` (report.json as written) and `results` (results.jsonl's "
    "lines; only each frame's truth and estimates are kept) for the building's console. "
    "The body is held to `max_report_bytes`, and a building keeps at most "
    "`max_reports_per_building` reports (409 past it).",
)
@route_policy(scope="survey", body="report")
def publish_report(
    building_id: str,
    body: schemas.EvalReportIn,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
) -> dict:
    b = buildings.get_building(session, building_id)
    row = service.publish(
        session,
        settings,
        b,
        body.name,
        body.report.model_dump(mode="json"),
        [r.model_dump(mode="json") for r in body.results],
    )
    response.headers["Location"] = f"/v1/buildings/{building_id}/reports/{row.report_id}"
    return service.summary(row, building_id)


@router.get(
    REPORTS,
    response_model=schemas.Page[schemas.EvalReportSummary],
    responses=responses(*AUTH),
    summary="The building's published evaluation reports, newest first",
)
@route_policy(scope="survey")
def list_reports(building_id: str, session: SessionDep, _: Caller) -> dict:
    b = buildings.get_building(session, building_id)
    items = [service.summary(row, building_id) for row in service.list_all(session, b)]
    return {"items": items, "total": len(items)}


@router.get(
    f"{REPORTS}/{{report_id}}",
    response_class=Response,
    responses={
        200: {"model": schemas.EvalReportOut, "description": "The report, as published."},
        **responses(*AUTH),
    },
    summary="One published report: its summary, report.json and the results",
)
@route_policy(scope="survey")
def get_report(building_id: str, report_id: str, session: SessionDep, _: Caller) -> Response:
    row = service.get(session, buildings.get_building(session, building_id), report_id)
    return Response(row.document, media_type="application/json")


@router.delete(
    f"{REPORTS}/{{report_id}}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses=responses(*AUTH),
    summary="Delete a published report",
)
@route_policy(scope="survey")
def delete_report(building_id: str, report_id: str, session: SessionDep, _: Caller) -> Response:
    service.delete(session, buildings.get_building(session, building_id), report_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
