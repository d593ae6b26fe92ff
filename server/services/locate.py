"""``POST /v1/locate``: identify the lamps, pick the algorithms the inputs allow, solve.

``auto`` tries the algorithms whose inputs are present in a fixed order and answers with the
first that succeeds (the order is :mod:`server.positioning.policy`'s); ``all`` runs every one
and lists them in ``estimates``, answering with the same choice as ``auto``. With several
lamps, the lamp whose estimate states the smallest 95 % horizontal radius leads.
A named algorithm that lacks an input is refused with 422 insufficient-inputs naming it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from server.api import schemas
from server.cameras.domain import camera_intrinsics
from server.errors import InsufficientInputs, OneLampError, ValidationFailed
from server.positioning import policy, rotations
from server.positioning.projection import UndistortionError, undistort_observation
from server.positioning.types import (
    CameraIntrinsics,
    ChenCalibration,
    Ellipse,
    InputSigmas,
    Observation,
    PoseEstimate,
)
from server.services import georef, solvers
from server.services.cache import BuildingSnapshot, CachedLamp, LampCache, StoredCamera
from server.services.identify import Tolerances, identify, load_for_locate, signal_disagrees
from server.settings import Settings


class NoFix(OneLampError):
    status, slug, title = 422, "no-fix", "No algorithm produced a position"


@dataclass(frozen=True)
class LocateContext:
    camera: CameraIntrinsics
    camera_id: str | None
    R_wc: np.ndarray | None
    receiver_height_m: float | None
    sigmas: InputSigmas
    mode: str
    options: dict[str, bool | None]


def orientation_matrix(orientation: schemas.Orientation | None) -> np.ndarray | None:
    if orientation is None:
        return None
    if orientation.quaternion is not None:
        return rotations.R_from_quaternion(np.asarray(orientation.quaternion, dtype=float))
    e = orientation.euler_deg
    assert e is not None
    return rotations.R_from_euler_deg(e.yaw, e.pitch, e.roll)


def input_sigmas(s: schemas.Sigmas | None) -> InputSigmas:
    base = InputSigmas()
    if s is None:
        return base
    changes: dict[str, float] = {}
    if s.pixel_px is not None:
        changes["pixel_px"] = s.pixel_px
    if s.axis_px is not None:
        changes["axis_px"] = s.axis_px
    if s.tilt_deg is not None:
        changes["tilt_rad"] = math.radians(s.tilt_deg)
    if s.yaw_deg is not None:
        changes["yaw_rad"] = math.radians(s.yaw_deg)
    if s.rss_rel is not None:
        changes["rss_rel"] = s.rss_rel
    if s.receiver_height_m is not None:
        changes["receiver_height_m"] = s.receiver_height_m
    return replace(base, **changes)


def beacon_options(options: schemas.LocateOptions | None) -> dict[str, bool | None]:
    """Explicit overrides of beacon-linear's improvements; None leaves the mode's choice."""
    if options is None:
        return {"scale_with_height": None, "imu_derotation": None}
    return {
        "scale_with_height": options.scale_with_height,
        "imu_derotation": options.imu_derotation,
    }


def observation_model(obs: schemas.ObservationIn) -> Observation:
    ellipse = None
    if obs.ellipse is not None:
        ellipse = Ellipse(
            center=np.asarray(obs.ellipse.center_px, dtype=float),
            major_px=obs.ellipse.major_px,
            minor_px=obs.ellipse.minor_px,
            angle_rad=math.radians(obs.ellipse.angle_deg),
        )
    return Observation(
        center_px=np.asarray(obs.center_px, dtype=float),
        ellipse=ellipse,
        beacon_px=None if obs.beacon_px is None else np.asarray(obs.beacon_px, dtype=float),
        rss=obs.rss,
        center_sigma_px=obs.center_sigma_px,
    )


def _camera(
    body: schemas.LocateCommon, stored: StoredCamera | None
) -> tuple[CameraIntrinsics, str | None]:
    if body.camera is not None:
        cam = body.camera
        return camera_intrinsics(**cam.model_dump(mode="json")), cam.camera_id
    assert stored is not None  # the body names a stored profile (schemas.LocateCommon)
    return stored.intrinsics, stored.camera_id


def _position(p: np.ndarray, building_id: str) -> dict[str, Any]:
    return {
        "x": float(p[0]),
        "y": float(p[1]),
        "z": float(p[2]),
        "frame": f"building:{building_id}",
        "unit": "m",
    }


def _accuracy(est: PoseEstimate) -> dict[str, Any]:
    if est.covariance is None:
        return {"horizontal_m": None, "vertical_m": None, "confidence": 0.95}
    cov = np.asarray(est.covariance, dtype=float)
    try:
        horizontal: float | None = solvers.horizontal_radius(cov, 0.95)
    except ValueError:  # variances beyond float range: no accuracy rather than an error
        horizontal = None
    # 1.96 sigma holds 95 % of a 1-D Gaussian.
    vertical = 1.959964 * math.sqrt(max(float(cov[2, 2]), 0.0))
    return {"horizontal_m": horizontal, "vertical_m": vertical, "confidence": 0.95}


def _heading_deg(est: PoseEstimate) -> float | None:
    if est.heading_rad is None or not math.isfinite(est.heading_rad):
        return None
    return math.degrees(est.heading_rad) % 360.0


def _estimate_view(est: PoseEstimate, lamp: CachedLamp, building_id: str) -> dict[str, Any]:
    position = est.position
    assert position is not None
    flags = list(est.quality_flags)
    cov = None if est.covariance is None else np.asarray(est.covariance, dtype=float)
    if cov is not None and not np.isfinite(cov).all():
        # A degenerate Jacobian (e.g. at a singular geometry): say so rather than guess.
        cov = None
        est = replace(est, covariance=None)
        flags.append("covariance-unavailable")
    return {
        "algorithm": est.algorithm,
        "mode": est.mode,
        "lamp_id": lamp.lamp_id,
        "position": _position(position, building_id),
        "accuracy": _accuracy(est),
        "covariance": None if cov is None else {"order": ["x", "y", "z"], "matrix": cov.tolist()},
        "heading_deg": _heading_deg(est),
        "orientation": None
        if est.R_wc is None
        else {"quaternion": [float(q) for q in rotations.quaternion_from_R(est.R_wc)]},
        "inputs_used": list(est.inputs_used),
        "quality_flags": flags,
        "lamp_ids": [lamp.lamp_id],
    }


def _rank(view: dict[str, Any]) -> float:
    h = view["accuracy"]["horizontal_m"]
    return h if h is not None else math.inf


def locate(
    session: Session,
    cache: LampCache,
    settings: Settings,
    body: schemas.LocateRequest,
    *,
    request_id: str,
    started: float,
    extra_timing: dict[str, float] | None = None,
    features: dict[str, Any] | None = None,
    locate_inputs_epoch: int | None = None,
) -> dict[str, Any]:
    if len(body.observations) > settings.max_observations:
        raise ValidationFailed(
            f"At most {settings.max_observations} observations per request.",
            errors=[{"loc": ["body", "observations"], "msg": "too many", "type": "too_long"}],
        )
    # The lamps and the stored camera profile (unless the body has its own) in one round trip;
    # through an outage from this worker's last confirmed reads, flagged stale.
    snap, stored = load_for_locate(
        session, cache, body.building_id, body.camera_id, locate_inputs_epoch
    )
    camera, camera_id = _camera(body, stored)
    ctx = LocateContext(
        camera=camera,
        camera_id=camera_id,
        R_wc=orientation_matrix(body.orientation),
        receiver_height_m=body.receiver_height_m,
        sigmas=input_sigmas(body.sigmas),
        mode=body.mode,
        options=beacon_options(body.options),
    )
    tol = Tolerances(settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance)
    identified: list[tuple[schemas.ObservationIn, CachedLamp]] = []
    request_flags: list[str] = []
    for obs in body.observations:
        lamp = identify(snap, obs, tol, body.level)
        if any(lamp.lamp_id == seen.lamp_id for _, seen in identified):
            raise ValidationFailed(f"Lamp '{lamp.lamp_id}' is observed twice in one request.")
        identified.append((obs, lamp))
        if signal_disagrees(snap, lamp, obs, tol):
            request_flags.append(f"signal-mismatch:{lamp.lamp_id}")

    solve_started = time.perf_counter()
    views, failed = _solve_all(body.algorithm, identified, snap, ctx)
    solve_ms = (time.perf_counter() - solve_started) * 1e3

    if not views:
        reasons = "; ".join(f"{f['algorithm']}: {f['reason']}" for f in failed)
        raise NoFix(f"No estimate could be made ({reasons}).", failed=failed)
    # auto's choice leads; with several lamps, the one whose own choice states the best accuracy.
    firsts = [v for v in views if v.get("first_for_lamp")]
    best = min(firsts or views, key=_rank)
    for v in views:
        v.pop("first_for_lamp", None)
    best_lamp = next(lamp for _, lamp in identified if lamp.lamp_id == best["lamp_ids"][0])
    timing = dict(extra_timing or {})
    timing["solve"] = solve_ms
    timing["total"] = (time.perf_counter() - started) * 1e3
    return {
        "position": best["position"],
        "geo": georef.geo_for(session, snap, best["position"]),
        "level": {"ordinal": best_lamp.level_ordinal, "short_name": best_lamp.level_short_name},
        "heading_deg": best["heading_deg"],
        "bearing_deg": georef.bearing_for(session, snap, best["heading_deg"]),
        "orientation": best["orientation"],
        "accuracy": best["accuracy"],
        "covariance": best["covariance"],
        "algorithm": best["algorithm"],
        # The mode asked for; each estimate says which variant of its method ran.
        "mode": body.mode,
        "estimates": views if body.algorithm == "all" else [],
        "failed": failed,
        "lamps": [
            {
                "lamp_id": lamp.lamp_id,
                "center_px": list(obs.center_px),
                "decode_score": obs.decode_score,
            }
            for obs, lamp in identified
        ],
        "features": features,
        "quality_flags": [*request_flags, *best["quality_flags"]],
        "timing_ms": timing,
        "lamp_db_version": snap.lamp_db_version,
        "request_id": request_id,
    }


def _calibration(
    snap: BuildingSnapshot,
    lamp: CachedLamp,
    ctx: LocateContext,
    obs: Observation | None = None,
) -> tuple[ChenCalibration | None, str | None]:
    """The newest Chen calibration of this lamp with this camera; in best mode, else one made
    with this camera on another lamp (preferring one of the same diameter, i.e. lamp model),
    and that other lamp's id (None for the lamp's own calibration or none).

    Borrowing is sound because best mode's beacon-linear uses only what the calibration
    measured of the camera (optical centre, effective focal length) together with this lamp's
    surveyed position and beacon; it needs this fix's own vertical distance, so it is only
    done when the receiver height or the lamp's imaged size gives it.
    """
    if ctx.camera_id is None:
        return None, None
    own = snap.calibrations.get((lamp.lamp_id, ctx.camera_id))
    if own is not None or ctx.mode == "paper" or ctx.options.get("scale_with_height") is False:
        return own, None
    sized = obs is not None and obs.ellipse is not None and lamp.model.diameter_m is not None
    if ctx.receiver_height_m is None and not sized:
        return None, None
    others = [
        (lamp_id, cal)
        for (lamp_id, camera_id), cal in snap.calibrations.items()
        if camera_id == ctx.camera_id and cal.ok and lamp_id in snap.lamps
    ]
    if not others:
        return None, None

    def same_model(item: tuple[str, ChenCalibration]) -> bool:
        return snap.lamps[item[0]].model.diameter_m == lamp.model.diameter_m

    lamp_id, cal = max(others, key=same_model)
    return cal, lamp_id


def _calibrated_context(ctx: LocateContext, calibration: ChenCalibration | None) -> LocateContext:
    """In best mode, a Chen calibration's optical centre and focal length replace the profile's
    for every algorithm: it is a measurement of this camera, the profile only its nominal."""
    if ctx.mode == "paper" or calibration is None or not calibration.ok:
        return ctx
    x0, y0 = (float(v) for v in calibration.optical_center)
    f = calibration.focal_eff_px
    cam = replace(ctx.camera, cx=x0, cy=y0)
    if f is not None and math.isfinite(f) and f > 0:
        cam = replace(cam, fx=f, fy=f * ctx.camera.fy / ctx.camera.fx)
    return replace(ctx, camera=cam)


def _with_rss_model_error(ctx: LocateContext, lamp: CachedLamp) -> LocateContext:
    """Add the lamp's RSS model error to the reading's: both widen an RSS range equally."""
    model = lamp.model.rss_model
    if model is None or not model.sigma_rel:
        return ctx
    rss_rel = math.hypot(ctx.sigmas.rss_rel, model.sigma_rel)
    return replace(ctx, sigmas=replace(ctx.sigmas, rss_rel=rss_rel))


def _with_centre_sigma(ctx: LocateContext, obs: Observation) -> LocateContext:
    """A centre less certain than the request's pixel sigma (a lamp cut by the frame's edge)
    widens it for the single-lamp algorithms, whose covariance has one pixel sigma."""
    own = obs.center_sigma_px
    if own is None or own <= ctx.sigmas.pixel_px:
        return ctx
    return replace(ctx, sigmas=replace(ctx.sigmas, pixel_px=float(own)))


def _undistorted(obs_in: schemas.ObservationIn, lamp: CachedLamp, ctx: LocateContext) -> Any:
    """The observation in the undistorted pinhole image the algorithms work on; a camera
    model that does not invert at its pixels is the request's error (422), not the solver's."""
    try:
        return undistort_observation(observation_model(obs_in), ctx.camera)
    except UndistortionError as exc:
        raise ValidationFailed(
            f"Lamp '{lamp.lamp_id}': {exc}.",
            errors=[{"loc": ["body", "observations"], "msg": str(exc), "type": "value_error"}],
        ) from None


def _solve_multi(
    algorithm: str,
    identified: list[tuple[schemas.ObservationIn, CachedLamp]],
    snap: BuildingSnapshot,
    ctx: LocateContext,
    failed: list[dict[str, str]],
) -> dict[str, Any] | None:
    """One pose from every identified lamp, when the policy says so for this request."""
    if not policy.frame_candidates(algorithm, ctx.mode, len(identified)):
        return None
    pairs = [(_undistorted(obs_in, lamp, ctx), lamp.model) for obs_in, lamp in identified]
    calibrations = [_calibration(snap, lamp, ctx)[0] for _, lamp in identified]
    multi_ctx = _calibrated_context(ctx, next((c for c in calibrations if c is not None), None))
    est = solvers.solve_multi(pairs, multi_ctx)
    names = [lamp.lamp_id for _, lamp in identified]
    if est.ok and est.position is not None and np.isfinite(est.position).all():
        view = _estimate_view(est, identified[0][1], snap.building_id)
        view.update(lamp_id=None, lamp_ids=names, first_for_lamp=True)
        return view
    failed.append(
        {"algorithm": "multi-lamp", "lamp_id": "+".join(names), "reason": est.reason or "failed"}
    )
    return None


def _solve_all(
    algorithm: str,
    identified: list[tuple[schemas.ObservationIn, CachedLamp]],
    snap: BuildingSnapshot,
    ctx: LocateContext,
) -> tuple[list[dict[str, Any]], list[dict[str, str]]]:
    views: list[dict[str, Any]] = []
    failed: list[dict[str, str]] = []
    missing_by_algorithm: dict[str, list[str]] = {}
    if algorithm in ("auto", "all", "multi-lamp"):
        multi = _solve_multi(algorithm, identified, snap, ctx, failed)
        if multi is not None:
            views.append(multi)
            if algorithm != "all":
                return views, failed
        elif algorithm == "multi-lamp":
            if not failed:
                raise InsufficientInputs(
                    "multi-lamp needs at least two identified lamps (and the orientation, or "
                    "three lamps not in a line).",
                    algorithm=algorithm,
                )
            return views, failed
    for obs_in, lamp in identified:
        # The algorithms work on the undistorted pinhole image.
        obs = _undistorted(obs_in, lamp, ctx)
        calibration, borrowed = _calibration(snap, lamp, ctx, obs)
        lamp_ctx = _with_rss_model_error(_calibrated_context(ctx, calibration), lamp)
        lamp_ctx = _with_centre_sigma(lamp_ctx, obs)
        candidates = policy.lamp_candidates(
            algorithm,
            ctx.mode,
            orientation=ctx.R_wc is not None,
            calibration=calibration is not None,
        )
        for name in candidates:
            missing = solvers.missing_inputs(name, obs, lamp.model, lamp_ctx, calibration)
            if missing:
                missing_by_algorithm.setdefault(name, []).extend(
                    f"{m} (lamp {lamp.lamp_id})" for m in missing
                )
                continue
            est = solvers.solve(name, obs, lamp.model, lamp_ctx, calibration)
            if est.ok and est.position is not None and np.isfinite(est.position).all():
                view = _estimate_view(est, lamp, snap.building_id)
                if borrowed and name == "beacon-linear":
                    view["quality_flags"].append(f"calibration-from-lamp:{borrowed}")
                view["first_for_lamp"] = not any(v["lamp_id"] == lamp.lamp_id for v in views)
                views.append(view)
                if algorithm == "auto":
                    break
            else:
                failed.append(
                    {"algorithm": name, "lamp_id": lamp.lamp_id, "reason": est.reason or "failed"}
                )
    if not views and not failed:
        if algorithm in ("auto", "all"):
            detail = "; ".join(f"{n} needs {', '.join(m)}" for n, m in missing_by_algorithm.items())
            raise InsufficientInputs(
                f"No algorithm has the inputs it needs: {detail}.",
                missing={n: m for n, m in missing_by_algorithm.items()},
            )
        raise InsufficientInputs(
            f"{algorithm} needs {', '.join(missing_by_algorithm.get(algorithm, []))}.",
            algorithm=algorithm,
            missing=missing_by_algorithm.get(algorithm, []),
        )
    return views, failed
