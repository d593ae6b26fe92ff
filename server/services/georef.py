"""A building's georeference: setting it, testing it, and WGS84 positions for locate.

The stored form (``buildings.georeference``, JSON) is always an origin and rotation::

    {"origin_lat", "origin_lon", "origin_alt_m", "rotation_deg", "scale"?,
     "method": "origin" | "control-points", "control_points"?, "rms_m"?, "max_m"?}

``rotation_deg`` is the compass bearing of the building's ``+y`` axis, clockwise from true
north; ``origin_alt_m`` is metres above the WGS84 ellipsoid (see
:mod:`server.positioning.georef`). ``PATCH /v1/buildings/{id}`` may set the first four
directly; ``PUT …/georeference`` also fits them from control points. Either write bumps the
building's ``lamp_db_version``, which keys the small per-process cache the locate path reads.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from server.api import survey_schemas as ss
from server.db.models import Building
from server.db.repositories import BuildingRepository, SurveyRepository
from server.errors import OneLampError, ValidationFailed
from server.positioning.georef import (
    Georeference,
    GeoreferenceError,
    fit_control_points,
)
from server.services import resilience
from server.services.cache import BuildingSnapshot


class NoGeoreference(OneLampError):
    status, slug, title = 422, "no-georeference", "The building has no georeference"


def georeference_of(stored: dict[str, Any] | None) -> Georeference | None:
    """The :class:`Georeference` of a stored JSON value (None when absent)."""
    if not stored or stored.get("origin_lat") is None or stored.get("origin_lon") is None:
        return None
    return Georeference(
        origin_lat=float(stored["origin_lat"]),
        origin_lon=float(stored["origin_lon"]),
        origin_alt_m=float(stored.get("origin_alt_m") or 0.0),
        rotation_deg=float(stored.get("rotation_deg") or 0.0),
        scale=float(stored.get("scale") or 1.0),
    )


def require_georeference(building: Building) -> Georeference:
    geo = georeference_of(building.georeference)
    if geo is None:
        raise NoGeoreference(
            f"Building '{building.building_id}' has no georeference; set one with "
            f"PUT /v1/buildings/{building.building_id}/georeference."
        )
    return geo


def geo_point(g: np.ndarray) -> dict[str, float]:
    return {"lat": float(g[0]), "lon": float(g[1]), "alt": float(g[2])}


def _xyz(p: np.ndarray) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _stored(geo: Georeference, method: str, **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "origin_lat": geo.origin_lat,
        "origin_lon": geo.origin_lon,
        "origin_alt_m": geo.origin_alt_m,
        "rotation_deg": geo.rotation_deg,
    }
    if geo.scale != 1.0:
        out["scale"] = geo.scale
    out["method"] = method
    out.update(extra)
    return out


def resolve(body: ss.GeoreferenceSet) -> tuple[Georeference, dict[str, Any]]:
    """The georeference a request describes, and its view (stored form, residuals)."""
    if body.control_points is None:
        assert body.origin_lat is not None and body.origin_lon is not None
        geo = Georeference(
            body.origin_lat, body.origin_lon, body.origin_alt_m, body.rotation_deg % 360.0
        )
        return geo, {"georeference": _stored(geo, "origin"), "method": "origin"}
    local = np.array([[c.local.x, c.local.y, c.local.z] for c in body.control_points])
    wgs = np.array([[c.wgs84.lat, c.wgs84.lon, c.wgs84.alt] for c in body.control_points])
    try:
        fit = fit_control_points(local, wgs, fit_scale=body.fit_scale)
    except GeoreferenceError as exc:
        raise ValidationFailed(
            f"The control points cannot define a georeference: {exc}.",
            errors=[{"loc": ["body", "control_points"], "msg": str(exc), "type": "value_error"}],
        ) from None
    points = [
        {
            "local": _xyz(local[i]),
            "wgs84": geo_point(wgs[i]),
            "residual_m": _xyz(fit.residuals_m[i]),
            "error_m": float(np.linalg.norm(fit.residuals_m[i])),
        }
        for i in range(len(local))
    ]
    stored = _stored(
        fit.georeference,
        "control-points",
        control_points=[{"local": p["local"], "wgs84": p["wgs84"]} for p in points],
        rms_m=fit.rms_m,
        max_m=fit.max_m,
    )
    view = {
        "georeference": stored,
        "method": "control-points",
        "control_points": points,
        "rms_m": fit.rms_m,
        "max_m": fit.max_m,
    }
    return fit.georeference, view


def set_georeference(
    session: Session, building: Building, body: ss.GeoreferenceSet
) -> dict[str, Any]:
    _, view = resolve(body)
    building.georeference = view["georeference"]
    BuildingRepository(session).bump_lamp_db_version(building)
    session.flush()
    return {
        "building_id": building.building_id,
        **view,
        "version": building.version,
        "lamp_db_version": building.lamp_db_version,
    }


def test_points(building: Building, body: ss.GeoreferenceTest) -> dict[str, Any]:
    """Convert the request's points both ways; report the round-trip error of each."""
    if body.georeference is not None:
        geo, view = resolve(body.georeference)
        stored = view["georeference"]
    else:
        geo = require_georeference(building)
        stored = dict(building.georeference or {})
    local_out: list[dict[str, Any]] = []
    wgs_out: list[dict[str, Any]] = []
    worst = 0.0
    if body.local:
        p = np.array([[q.x, q.y, q.z] for q in body.local])
        g = geo.local_to_geodetic(p)
        err = np.linalg.norm(geo.geodetic_to_local(g) - p, axis=1)
        worst = max(worst, float(err.max()))
        local_out = [
            {"local": _xyz(p[i]), "wgs84": geo_point(g[i]), "round_trip_m": float(err[i])}
            for i in range(len(p))
        ]
    if body.wgs84:
        g = np.array([[q.lat, q.lon, q.alt] for q in body.wgs84])
        p = geo.geodetic_to_local(g)
        # The round trip is measured in metres in the building frame.
        err = np.linalg.norm(geo.geodetic_to_local(geo.local_to_geodetic(p)) - p, axis=1)
        worst = max(worst, float(err.max()))
        wgs_out = [
            {"wgs84": geo_point(g[i]), "local": _xyz(p[i]), "round_trip_m": float(err[i])}
            for i in range(len(g))
        ]
    return {
        "georeference": stored,
        "local_to_wgs84": local_out,
        "wgs84_to_local": wgs_out,
        "max_round_trip_m": worst,
    }


# --------------------------------------------------------------------------- locate path

_CACHE_SIZE = 256
_cache: OrderedDict[tuple[str, str], Georeference | None] = OrderedDict()
_cache_lock = threading.Lock()


def _cached_georeference(session: Session, snap: BuildingSnapshot) -> Georeference | None:
    key = (snap.building_id, snap.lamp_db_version)
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    try:
        stored = SurveyRepository(session).georeference(snap.building_id)
    except Exception as exc:
        # Through a database outage locate answers from its last snapshot; the WGS84
        # position is then left out rather than failing the fix.
        if not resilience.is_db_down(exc):
            raise
        resilience.reset_session(session)
        return None
    geo = georeference_of(stored)
    with _cache_lock:
        _cache[key] = geo
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    return geo


def geo_for(
    session: Session, snap: BuildingSnapshot, position: dict[str, Any]
) -> dict[str, float] | None:
    """WGS84 ``{lat, lon, alt}`` of a locate position, when the building is georeferenced.

    The georeference is read once per ``lamp_db_version`` (every georeference write bumps it).
    """
    geo = _cached_georeference(session, snap)
    if geo is None:
        return None
    g = geo.local_to_geodetic(np.array([position["x"], position["y"], position["z"]]))
    return geo_point(g)


def bearing_for(
    session: Session, snap: BuildingSnapshot, heading_deg: float | None
) -> float | None:
    """Compass bearing of a fix's heading when the building is georeferenced, else None."""
    if heading_deg is None:
        return None
    geo = _cached_georeference(session, snap)
    return None if geo is None else geo.bearing_deg(heading_deg)
