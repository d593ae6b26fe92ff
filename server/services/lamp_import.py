"""Bulk lamp import and export's wire formats: JSON list, CSV or GeoJSON, read into rows
(:data:`RawRow`) and written from exported lamp bodies. The routes check each row against the
lamp body; ``server/buildings/service.import_lamps`` writes them all or nothing.

GeoJSON is a ``FeatureCollection`` of ``Point`` features, one a lamp: ``geometry`` is the
lamp's position, ``properties`` the rest of its body (``id`` or ``properties.lamp_id`` names
it). Its ``frame`` member says which coordinates: ``"building:<id>"`` (or ``"local"``) for the
building's frame, ``[x, y, z]`` metres; ``"wgs84"`` or absent (RFC 7946's default) for
``[lon, lat, alt]``, degrees and metres above the ellipsoid, converted through the building's
georeference. Exports write the same forms, so an export imports back unchanged.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from server.db.models import Building
from server.errors import PayloadTooLarge, ValidationFailed
from server.positioning.georef import Georeference

CSV_COLUMNS = [
    "lamp_id",
    "level",
    "x",
    "y",
    "z",
    "diameter_m",
    "normal_x",
    "normal_y",
    "normal_z",
    "lambertian_order",
    "half_power_semi_angle_deg",
    "optical_power_w",
    "scheme",
    "frequency_hz",
    "duty",
    "code",
    "unit_hz",
    "wide_ratio",
    "quiet_units",
    "beacon_dx",
    "beacon_dy",
    "beacon_diameter_m",
    "rss_form",
    "rss_c",
    "rss_a",
    "rss_lambertian_order",
    "rss_receiver_exponent",
    "position_sigma_m",
    "surveyed_by",
    "surveyed_at",
]


def _num(value: str) -> float | int | str:
    """CSV cells are text; pass numbers on as numbers and let validation judge the rest."""
    try:
        return int(value)
    except ValueError:
        try:
            return float(value)
        except ValueError:
            return value


def csv_row_to_body(row: dict[str, str]) -> dict[str, Any]:
    """One CSV row (header names as in ``CSV_COLUMNS``) to a lamp body."""
    cell = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
    unknown = sorted(set(cell) - set(CSV_COLUMNS))
    if unknown:
        raise ValueError(f"unknown column(s): {', '.join(unknown)}")

    def get(name: str) -> Any:
        v = cell.get(name, "")
        return None if v == "" else _num(v)

    body: dict[str, Any] = {
        "lamp_id": cell.get("lamp_id", ""),
        "level": get("level"),
        "position": {"x": get("x"), "y": get("y"), "z": get("z")},
    }
    for name in ("diameter_m", "lambertian_order", "half_power_semi_angle_deg", "optical_power_w"):
        if get(name) is not None:
            body[name] = get(name)
    if any(get(n) is not None for n in ("normal_x", "normal_y", "normal_z")):
        body["normal"] = [get("normal_x") or 0.0, get("normal_y") or 0.0, get("normal_z") or 0.0]
    scheme = cell.get("scheme", "")
    if scheme == "pwm":
        body["modulation"] = {
            "scheme": "pwm",
            "frequency_hz": get("frequency_hz"),
            "duty": get("duty"),
        }
    elif scheme == "itf":
        # Codes keep leading zeros: read the cell as text.
        mod: dict[str, Any] = {"scheme": "itf", "code": cell.get("code", "")}
        for name in ("unit_hz", "wide_ratio", "quiet_units"):
            if get(name) is not None:
                mod[name] = get(name)
        body["modulation"] = mod
    else:
        body["modulation"] = {"scheme": scheme}
    if any(get(n) is not None for n in ("beacon_dx", "beacon_dy", "beacon_diameter_m")):
        body["beacon"] = {
            "offset_m": {"x": get("beacon_dx"), "y": get("beacon_dy")},
            "diameter_m": get("beacon_diameter_m"),
        }
    form = cell.get("rss_form", "")
    if form:
        rss: dict[str, Any] = {"form": form, "lambertian_order": get("rss_lambertian_order")}
        if form == "electrical":
            rss["c"] = get("rss_c")
        else:
            rss["a"] = get("rss_a")
            if get("rss_receiver_exponent") is not None:
                rss["receiver_exponent"] = get("rss_receiver_exponent")
        body["rss_model"] = rss
    survey = {
        name: value
        for name, value in (
            ("surveyed_by", cell.get("surveyed_by", "")),
            ("surveyed_at", cell.get("surveyed_at", "")),
            ("position_sigma_m", get("position_sigma_m")),
        )
        if value not in ("", None)
    }
    if survey:
        body["survey"] = survey
    return body


def parse_csv(text: str, max_rows: int) -> list[dict[str, Any] | Exception]:
    reader = csv.DictReader(io.StringIO(text))
    if not reader.fieldnames or "lamp_id" not in [f.strip() for f in reader.fieldnames]:
        raise ValidationFailed("The CSV needs a header row with at least a lamp_id column.")
    rows: list[dict[str, Any] | Exception] = []
    try:
        for raw in reader:
            if len(rows) >= max_rows:
                raise PayloadTooLarge(f"At most {max_rows} rows per import.")
            try:
                rows.append(csv_row_to_body(raw))
            except ValueError as exc:
                rows.append(exc)
    except csv.Error as exc:
        # Unparseable CSV (a field over the csv module's 131,072-character limit, a NUL):
        # no cell of a lamp is that long, so the file is refused as a whole.
        raise ValidationFailed(
            f"The CSV cannot be read at line {reader.line_num}: {exc}.",
            errors=[{"loc": ["body"], "msg": str(exc), "type": "csv_error"}],
        ) from None
    return rows


def row_errors(exc: Exception) -> list[dict[str, Any]]:
    if isinstance(exc, ValidationError):
        return [
            {
                "loc": [p for p in e["loc"] if isinstance(p, str | int)],
                "msg": e["msg"],
                "type": e["type"],
            }
            for e in exc.errors()
        ]
    return [{"loc": [], "msg": str(exc), "type": "value_error"}]


# --------------------------------------------------------------------------- GeoJSON import

GEOJSON_MEDIA_TYPE = "application/geo+json"


def is_feature_collection(data: Any) -> bool:
    return isinstance(data, dict) and data.get("type") == "FeatureCollection"


class RowError(ValueError):
    """A row that is not a lamp body, with the lamp_id it names (if any) for the report."""

    def __init__(self, msg: str, lamp_id: Any = None) -> None:
        super().__init__(msg)
        self.lamp_id = lamp_id if isinstance(lamp_id, str) else None


@dataclass(frozen=True)
class Wgs84Feature:
    """A GeoJSON lamp in WGS84, turned into a lamp body once the building is known."""

    body: dict[str, Any]
    lon: float
    lat: float
    alt: float

    def resolve(
        self, georeference: Georeference | None, building_id: str
    ) -> dict[str, Any] | Exception:
        if georeference is None:
            return RowError(
                f"building '{building_id}' has no georeference, so WGS84 points cannot be "
                "placed; set one, or export and import in the building's frame",
                self.body.get("lamp_id"),
            )
        x, y, z = georeference.geodetic_to_local(np.array([self.lat, self.lon, self.alt]))
        return {**self.body, "position": {"x": float(x), "y": float(y), "z": float(z)}}


# A row as read from the body: a lamp body to check, a WGS84 feature to place first, or why
# the row is not a lamp body at all.
RawRow = dict[str, Any] | Wgs84Feature | Exception


def _local_frame(frame: Any) -> bool:
    if frame is None or frame == "wgs84":
        return False
    if isinstance(frame, str) and (frame == "local" or frame.startswith("building:")):
        return True
    raise ValidationFailed(
        "A GeoJSON import's 'frame' is 'wgs84' (or absent), 'local' or 'building:<id>'.",
        errors=[{"loc": ["body", "frame"], "msg": "unknown frame", "type": "value_error"}],
    )


def _feature_row(feature: Any, local: bool) -> dict[str, Any] | Wgs84Feature | Exception:
    if not isinstance(feature, dict) or feature.get("type") != "Feature":
        return RowError("not a GeoJSON Feature")
    props = feature.get("properties")
    name = props.get("lamp_id") if isinstance(props, dict) else None
    name = name if name is not None else feature.get("id")
    geometry = feature.get("geometry")
    if not isinstance(geometry, dict) or geometry.get("type") != "Point":
        return RowError("a lamp's geometry must be a Point", name)
    coords = geometry.get("coordinates")
    if (
        not isinstance(coords, list)
        or len(coords) != 3
        or not all(isinstance(c, int | float) and not isinstance(c, bool) for c in coords)
        or not all(math.isfinite(c) for c in coords)
    ):
        return RowError(
            "a lamp's Point needs three finite coordinates: [x, y, z] in the building frame, "
            "or [lon, lat, alt] in WGS84 (the lamp's height is needed)",
            name,
        )
    if not isinstance(props, dict):
        return RowError("a lamp's Feature needs a properties object", name)
    if "position" in props:
        return RowError("the position is the Feature's geometry, not a property", name)
    body = dict(props)
    if "lamp_id" not in body and name is not None:
        body["lamp_id"] = name
    if local:
        body["position"] = {"x": coords[0], "y": coords[1], "z": coords[2]}
        return body
    lon, lat, alt = (float(c) for c in coords)
    if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0 and -1e4 <= alt <= 1e5):
        return RowError(
            "WGS84 coordinates are [lon, lat, alt] within [-180, 180] and [-90, 90]", name
        )
    return Wgs84Feature(body, lon, lat, alt)


def parse_geojson(
    data: dict[str, Any], max_rows: int
) -> list[dict[str, Any] | Wgs84Feature | Exception]:
    features = data.get("features")
    if not isinstance(features, list):
        raise ValidationFailed("A GeoJSON FeatureCollection needs a 'features' list.")
    if len(features) > max_rows:
        raise PayloadTooLarge(f"At most {max_rows} rows per import.")
    local = _local_frame(data.get("frame"))
    return [_feature_row(f, local) for f in features]


# --------------------------------------------------------------------------- export


def _cell(value: Any) -> str:
    return "" if value is None else str(value)


def body_to_csv_row(body: dict[str, Any]) -> dict[str, str]:
    """The inverse of :func:`csv_row_to_body` for an exported body."""
    row = dict.fromkeys(CSV_COLUMNS, "")
    pos = body["position"]
    row.update(lamp_id=body["lamp_id"], level=_cell(body["level"]))
    row.update(x=_cell(pos["x"]), y=_cell(pos["y"]), z=_cell(pos["z"]))
    for name in ("diameter_m", "lambertian_order", "half_power_semi_angle_deg", "optical_power_w"):
        row[name] = _cell(body.get(name))
    if body.get("normal") is not None:
        normal = map(_cell, body["normal"])
        row.update(zip(("normal_x", "normal_y", "normal_z"), normal, strict=True))
    mod = body["modulation"]
    row["scheme"] = mod["scheme"]
    for name in ("frequency_hz", "duty", "code", "unit_hz", "wide_ratio", "quiet_units"):
        row[name] = _cell(mod.get(name))
    beacon = body.get("beacon")
    if beacon:
        row.update(
            beacon_dx=_cell(beacon["offset_m"]["x"]),
            beacon_dy=_cell(beacon["offset_m"]["y"]),
            beacon_diameter_m=_cell(beacon["diameter_m"]),
        )
    rss = body.get("rss_model")
    if rss:
        row.update(
            rss_form=rss["form"],
            rss_c=_cell(rss.get("c")),
            rss_a=_cell(rss.get("a")),
            rss_lambertian_order=_cell(rss.get("lambertian_order")),
            rss_receiver_exponent=_cell(rss.get("receiver_exponent")),
        )
    for name in ("position_sigma_m", "surveyed_by", "surveyed_at"):
        row[name] = _cell((body.get("survey") or {}).get(name))
    return row


def export_csv(bodies: Sequence[dict[str, Any]]) -> str:
    """Exported lamp bodies (``LampOut.exported``) as CSV, one row each."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for body in bodies:
        writer.writerow(body_to_csv_row(body))
    return out.getvalue()


def export_json(bodies: Sequence[dict[str, Any]]) -> str:
    return json.dumps(list(bodies), indent=2, allow_nan=False)


def export_geojson(
    building: Building, bodies: Sequence[dict[str, Any]], georeference: Georeference | None
) -> str:
    """Exported lamp bodies as Point features: building frame, or WGS84 when
    ``georeference`` is given."""
    if bodies and georeference is not None:
        local = np.array([[b["position"][k] for k in "xyz"] for b in bodies])
        geodetic = georeference.local_to_geodetic(local)
        coords = [[float(g[1]), float(g[0]), float(g[2])] for g in geodetic]
    else:
        coords = [[b["position"][k] for k in "xyz"] for b in bodies]
    features = [
        {
            "type": "Feature",
            "id": b["lamp_id"],
            "geometry": {"type": "Point", "coordinates": c},
            "properties": {k: v for k, v in b.items() if k != "position"},
        }
        for b, c in zip(bodies, coords, strict=True)
    ]
    collection = {
        "type": "FeatureCollection",
        "frame": "wgs84" if georeference is not None else f"building:{building.building_id}",
        "building_id": building.building_id,
        "lamp_db_version": building.lamp_db_version,
        "features": features,
    }
    return json.dumps(collection, indent=2, allow_nan=False)
