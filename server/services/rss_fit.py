"""``POST …/lamps/{lamp_id}/rss-model:fit``: fit a lamp's RSS model to a photodiode survey.

The numerics are :mod:`server.positioning.rss_fit`; here the rows are turned into arrays
against the lamp's surveyed position and normal, the fit is evaluated on the fitted rows and on
optional held-out rows, and (unless ``apply`` is false) the model is stored on the lamp with a
summary of how it was fitted (``lamps.rss_fit``), bumping the building's ``lamp_db_version``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from server.api import survey_schemas as ss
from server.buildings.domain import RSS_BOUNDS, RSS_SIGMA_REL_MAX
from server.db.base import utcnow
from server.db.models import Building, Lamp
from server.db.repositories import BuildingRepository
from server.errors import ValidationFailed
from server.positioning import rss_fit as fitting
from server.positioning.types import RssModel


def receiver_normal(row: ss.RssSurveyRow) -> tuple[float, float, float]:
    if row.normal is not None:
        return (row.normal[0], row.normal[1], row.normal[2])
    if row.tilt is not None:
        a = math.radians(row.tilt.angle_deg)
        az = math.radians(row.tilt.azimuth_deg)
        return (math.sin(a) * math.cos(az), math.sin(a) * math.sin(az), math.cos(a))
    return (0.0, 0.0, 1.0)


def _geometry(lamp: Lamp, rows: list[ss.RssSurveyRow], where: str) -> fitting.RssGeometry:
    geom = fitting.survey_geometry(
        (lamp.x, lamp.y, lamp.z),
        (lamp.normal_x, lamp.normal_y, lamp.normal_z),
        [(r.position.x, r.position.y, r.position.z) for r in rows],
        [receiver_normal(r) for r in rows],
    )
    bad = geom.invalid_rows()
    if bad:
        errors = [
            {"loc": ["body", where, i], "msg": reason, "type": "geometry"} for i, reason in bad
        ]
        first = bad[0]
        raise ValidationFailed(
            f"{where}[{first[0]}]: {first[1]} ({len(bad)} row(s) the model cannot describe).",
            errors=errors,
        )
    return geom


def _rms(values: np.ndarray) -> float:
    """RMS that cannot overflow (absurd surveys give absurd, finite errors)."""
    top = float(np.max(np.abs(values)))
    return top * float(np.sqrt(np.mean((values / top) ** 2))) if top > 0 else 0.0


def _stats(values: np.ndarray) -> dict[str, float]:
    return {
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "rms": _rms(values),
        "max": float(np.max(values)),
    }


def _evaluate(
    model: RssModel,
    geom: fitting.RssGeometry,
    rss: np.ndarray,
    include_rows: bool,
) -> dict[str, Any]:
    ev = fitting.evaluate_rows(model, geom, rss)
    out: dict[str, Any] = {
        "rows": len(rss),
        "rms_residual_log": _rms(ev.residual_log),
        "distance_error_m": _stats(ev.distance_error_m),
        "relative_distance_error": _stats(ev.distance_error_m / geom.distance_m),
    }
    if include_rows:
        out["per_row"] = [
            {
                "index": i,
                "rss": float(rss[i]),
                "predicted_rss": float(ev.predicted[i]),
                "residual_log": float(ev.residual_log[i]),
                "distance_m": float(geom.distance_m[i]),
                "distance_rss_m": float(ev.distance_rss_m[i]),
                "distance_error_m": float(ev.distance_error_m[i]),
            }
            for i in range(len(rss))
        ]
    return out


def model_body(model: RssModel, sigma_rel: float | None = None) -> dict[str, Any]:
    """The lamp record's ``rss_model`` for a fitted model, held to a lamp body's bounds
    (``server/buildings/domain.RSS_BOUNDS``).

    ``sigma_rel`` is the model's own relative error (the RMS log residual), which locate adds
    to each reading's so RSS-based fixes state an accuracy that covers reflections."""
    raw: dict[str, Any] = {"form": model.form}
    if model.form == "optical":
        raw.update(a=model.a, lambertian_order=model.lambertian_order)
        raw["receiver_exponent"] = model.receiver_exponent
    else:
        raw.update(c=model.c, lambertian_order=model.lambertian_order)
    for name, value in list(raw.items())[1:]:
        bound = RSS_BOUNDS[name]
        if value is None or not (math.isfinite(value) and 0 < value <= bound):
            raise ValidationFailed(
                f"The fitted model {raw} is outside what a lamp record accepts: {name} must "
                f"be in (0, {bound:g}]. Check the RSS units and the lamp's position."
            )
        raw[name] = float(value)
    raw["sigma_rel"] = None
    if sigma_rel is not None and math.isfinite(sigma_rel):
        raw["sigma_rel"] = min(float(sigma_rel), RSS_SIGMA_REL_MAX)
    return raw


def fit_lamp_rss(
    session: Session, building: Building, lamp: Lamp, body: ss.RssFitRequest
) -> dict[str, Any]:
    fixed = body.fixed or ss.RssFitFixed()
    free = 1 + (fixed.lambertian_order is None)
    if body.form == "optical":
        free += fixed.receiver_exponent is None
    if len(body.rows) < free + 2:
        raise ValidationFailed(
            f"Fitting {free} parameters needs at least {free + 2} rows; got {len(body.rows)}.",
            errors=[{"loc": ["body", "rows"], "msg": "too few rows", "type": "too_short"}],
        )
    geom = _geometry(lamp, body.rows, "rows")
    rss = np.array([r.rss for r in body.rows])
    default_m = lamp.lambertian_order if lamp.lambertian_order else 1.0
    fit = fitting.fit_rss_model(
        body.form,
        geom,
        rss,
        lambertian_order=fixed.lambertian_order,
        receiver_exponent=fixed.receiver_exponent,
        default_lambertian_order=default_m,
        loss=body.loss,
        loss_scale=body.loss_scale,
    )
    fit_stats = _evaluate(fit.model, geom, rss, body.include_rows)
    stored = model_body(fit.model, fit_stats.get("rms_residual_log"))
    parameters: dict[str, dict[str, Any]] = {}
    constant = "a" if body.form == "optical" else "c"
    value = stored[constant]
    rel = fit.stderr.get(f"{constant}_rel")
    parameters[constant] = {
        "value": value,
        "stderr": None if rel is None else value * rel,
        "fixed": False,
    }
    names = ["lambertian_order"] + (["receiver_exponent"] if body.form == "optical" else [])
    for name in names:
        parameters[name] = {
            "value": stored[name],
            "stderr": fit.stderr.get(name),
            "fixed": name in fit.fixed,
        }
    validation = None
    if body.validation_rows:
        vgeom = _geometry(lamp, body.validation_rows, "validation_rows")
        vrss = np.array([r.rss for r in body.validation_rows])
        validation = _evaluate(fit.model, vgeom, vrss, body.include_rows)
    fitted_at = utcnow()
    if body.apply:
        lamp.rss_model = stored
        lamp.rss_fit = {
            "fitted_at": fitted_at.isoformat(),
            "loss": body.loss,
            "loss_scale": body.loss_scale,
            "parameters": parameters,
            "notes": list(fit.notes),
            "fit": {k: v for k, v in fit_stats.items() if k != "per_row"},
            "validation": None
            if validation is None
            else {k: v for k, v in validation.items() if k != "per_row"},
        }
        BuildingRepository(session).bump_lamp_db_version(building)
        session.flush()
    return {
        "building_id": building.building_id,
        "lamp_id": lamp.lamp_id,
        "form": body.form,
        "rss_model": stored,
        "parameters": parameters,
        "notes": list(fit.notes),
        "fit": fit_stats,
        "validation": validation,
        "applied": body.apply,
        "lamp_version": lamp.version,
        "lamp_db_version": building.lamp_db_version,
        "fitted_at": fitted_at,
    }
