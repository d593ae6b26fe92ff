"""Survey workflows of a building (scope ``survey``): checks, lamp export, georeference, RSS
model fitting.

Writes follow the admin routes' rule: ``If-Match`` with the resource's ETag (or ``*``) is
required, and the answer carries the new ETag. ``PUT …/georeference`` is a write to the
building; ``POST …/rss-model:fit`` a write to the lamp, unless its body says ``"apply": false``
(a dry run, which needs no If-Match and stores nothing).
"""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response

from server.api import survey_schemas as ss
from server.api.conditional import check_if_match, etag
from server.api.deps import Caller, IfMatch, SessionDep, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.buildings import service as buildings
from server.buildings.schemas import LampOut
from server.db.repositories import LampRepository
from server.errors import (
    Forbidden,
    NotFound,
    PayloadTooLarge,
    PreconditionFailed,
    PreconditionRequired,
    Unauthorized,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.services import georef, lamp_import, rss_fit, survey

router = APIRouter(prefix="/v1/buildings/{building_id}", tags=["survey"], route_class=KeyFirstRoute)

AUTH = (Unauthorized, Forbidden, ValidationFailed, NotFound)
WRITE = (*AUTH, PreconditionFailed, PreconditionRequired)

_EXPORT_MEDIA = {
    "json": "application/json",
    "csv": "text/csv; charset=utf-8",
    "geojson": lamp_import.GEOJSON_MEDIA_TYPE,
}


@router.get(
    "/survey:check",
    response_model=ss.SurveyCheckOut,
    responses=responses(*AUTH),
    summary="Check a building's lamp survey for what would hurt positioning",
)
@route_policy(scope="survey")
def check_survey(
    building_id: str,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    receiver_height_m: Annotated[
        float,
        Query(ge=0, le=10, description="Camera height above each level's floor, metres."),
    ] = 1.0,
    footprint_margin_m: Annotated[
        float | None,
        Query(
            gt=0,
            le=1e4,
            description="How far beyond its level's other lamps a lamp may lie; default: "
            "max(3 m, twice the level's median lamp spacing).",
        ),
    ] = None,
) -> dict:
    b = buildings.get_building(session, building_id)
    params = survey.CheckParameters(
        receiver_height_m=receiver_height_m, footprint_margin_m=footprint_margin_m
    )
    return survey.check_survey(session, b, settings, params)


@router.get(
    "/lamps:export",
    response_class=Response,
    responses={
        200: {
            "description": "The building's lamps",
            "content": {
                "application/json": {
                    "schema": {
                        "oneOf": [
                            {
                                "type": "array",
                                "items": {"$ref": "#/components/schemas/LampCreate"},
                            },
                            {
                                "type": "object",
                                "description": "format=geojson, crs=local: a FeatureCollection "
                                "in the building's frame (not RFC 7946 GeoJSON).",
                            },
                        ]
                    }
                },
                "text/csv": {"schema": {"type": "string"}},
                lamp_import.GEOJSON_MEDIA_TYPE: {
                    "schema": {
                        "type": "object",
                        "description": "format=geojson, crs=wgs84: RFC 7946 GeoJSON.",
                    }
                },
            },
        },
        **responses(*AUTH, georef.NoGeoreference),
    },
    summary="Export the building's lamps as JSON, CSV or GeoJSON (importable as they are)",
)
@route_policy(scope="survey")
def export_lamps(
    building_id: str,
    session: SessionDep,
    _: Caller,
    format: Annotated[Literal["json", "csv", "geojson"], Query()] = "json",
    crs: Annotated[
        Literal["local", "wgs84"],
        Query(
            description="GeoJSON coordinates: the building's frame (served as "
            "application/json, since RFC 7946 GeoJSON is WGS84 only), or WGS84 lon/lat/alt "
            "(application/geo+json)."
        ),
    ] = "local",
) -> Response:
    b = buildings.get_building(session, building_id)
    if crs == "wgs84" and format != "geojson":
        raise ValidationFailed(
            "crs=wgs84 is for format=geojson; JSON and CSV carry the building's frame.",
            errors=[{"loc": ["query", "crs"], "msg": "only with geojson", "type": "value_error"}],
        )
    lamps = LampRepository(session).all_for_building(b.id)
    bodies = [LampOut.model_validate(lamp).exported() for lamp in lamps]
    if format == "csv":
        content = lamp_import.export_csv(bodies)
    elif format == "json":
        content = lamp_import.export_json(bodies)
    else:
        geo = georef.require_georeference(b) if crs == "wgs84" else None
        content = lamp_import.export_geojson(b, bodies, geo)
    # RFC 7946 section 4: GeoJSON coordinates are WGS84. A FeatureCollection in the building's
    # frame is plain JSON (docs/api.md#lamps), so no GeoJSON reader takes metres for degrees.
    local_features = format == "geojson" and crs == "local"
    media = _EXPORT_MEDIA["json"] if local_features else _EXPORT_MEDIA[format]
    ext = {"json": "json", "csv": "csv", "geojson": "local.json" if local_features else "geojson"}
    return Response(
        content=content,
        media_type=media,
        headers={
            "Content-Disposition": f'attachment; filename="{building_id}-lamps.{ext[format]}"',
            "X-Lamp-DB-Version": b.lamp_db_version,
        },
    )


@router.put(
    "/georeference",
    response_model=ss.GeoreferenceOut,
    responses=responses(*WRITE),
    summary="Set the building's georeference: origin and rotation, or fitted control points",
)
@route_policy(scope="survey")
def put_georeference(
    building_id: str,
    body: ss.GeoreferenceSet,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    b = buildings.get_building(session, building_id)
    check_if_match(if_match, b.version, f"building '{building_id}'")
    out = georef.set_georeference(session, b, body)
    response.headers["ETag"] = etag(b.version)
    return out


@router.post(
    "/georeference:test",
    response_model=ss.GeoreferenceTestOut,
    responses=responses(*AUTH, georef.NoGeoreference),
    summary="Convert points local -> WGS84 and back with the building's (or a candidate) "
    "georeference",
)
@route_policy(scope="survey")
def test_georeference(
    building_id: str, body: ss.GeoreferenceTest, session: SessionDep, _: Caller
) -> dict:
    b = buildings.get_building(session, building_id)
    return georef.test_points(b, body)


@router.post(
    "/lamps/{lamp_id}/rss-model:fit",
    response_model=ss.RssFitOut,
    responses=responses(*WRITE, PayloadTooLarge, UnsupportedMediaType),
    summary="Fit the lamp's RSS model to a photodiode survey (log-space least squares)",
)
@route_policy(scope="survey", body="import")
def fit_rss_model(
    building_id: str,
    lamp_id: str,
    body: ss.RssFitRequest,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    b = buildings.get_building(session, building_id)
    lamp = buildings.get_lamp(session, b, lamp_id)
    if body.apply:
        check_if_match(if_match, lamp.version, f"lamp '{lamp_id}'")
    out = rss_fit.fit_lamp_rss(session, b, lamp, body)
    response.headers["ETag"] = etag(lamp.version)
    return out
