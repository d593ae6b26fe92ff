"""Tracks: open, advance by an epoch, read (filtered and smoothed), delete.

The filter's whole state lives in the ``tracks`` row and every epoch's smoother nodes in
``track_epochs``, so any replica continues any track. An epoch names its ``sequence``; the
state is stored with a compare-and-set on the previous one, so of two posts of the same
sequence one wins and the other is answered 409 (stale), as is any sequence that is not the
next. Results are the response models; nothing here speaks HTTP.
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from server.api import schemas as api_schemas
from server.db.base import utcnow
from server.db.track_models import TrackEpochRecord, TrackRecord
from server.db.track_repositories import TrackRepository
from server.errors import ClientGone, Conflict, NotFound, OneLampError
from server.positioning.projection import UndistortionError, undistort_observation
from server.positioning.rotations import euler_from_R
from server.positioning.tracking import (
    BarometerReading,
    ImuBatch,
    LampMeasurement,
    MeasurementOutcome,
    Node,
    StepEvent,
    TrackEstimate,
    TrackFilter,
    rts_smooth,
)
from server.positioning.tracking.ekf import estimate_of, pad_state, pad_transition
from server.positioning.types import CameraIntrinsics
from server.services import fixlog
from server.services import frames as frame_path
from server.services.abandon import ClientPresent, abandon_if_gone, always_present
from server.services.cache import BuildingSnapshot, LampCache
from server.services.fixlog import device_hash, device_hashes
from server.services.identify import Tolerances, identify, load_for_locate
from server.services.locate import input_sigmas, observation_model, orientation_matrix
from server.settings import Settings
from server.tracks import schemas

# Epochs read back for a trajectory (a 2 Hz track of 5.5 hours).
MAX_EPOCHS_READ = 40_000
# Camera height above its level's floor that a level's height band is centred on (a phone
# held in front, 1.0-1.6 m): the barometer's level is the one whose floor is nearest z - this.
HAND_HEIGHT_M = 1.3
# The ``path`` label of onelamp_abandoned_requests_total for epochs:frames.
TRACK_FRAMES_PATH = "track-frame"


class StaleSequence(Conflict):
    status, slug, title = 409, "stale-sequence", "The epoch's sequence number is not the next"


class EpochOutOfOrder(OneLampError):
    status, slug, title = 422, "epoch-out-of-order", "Time stamps go back before the track's"


@dataclass(frozen=True)
class _Context:
    snap: BuildingSnapshot
    camera: CameraIntrinsics
    tolerances: Tolerances


def _retention(session: Session, settings: Settings, building_pk: int) -> timedelta:
    """The building's fix-log retention, which its tracks follow (docs/tracking.md#retention)."""
    days = fixlog.retention_days(session, building_pk, settings.fix_log_default_retention_days)
    return timedelta(days=days)


def _expiry(settings: Settings, retention: timedelta) -> timedelta:
    # A track idle for longer than the retention would keep a position past it.
    return min(timedelta(seconds=settings.track_idle_expiry_s), retention)


def _live(
    session: Session, settings: Settings, repo: TrackRepository, track_id: str
) -> tuple[TrackRecord, timedelta]:
    """The track and its building's retention; 404 when it is gone, expired or idle for
    longer than the retention (which the building may have shortened since)."""
    row = repo.get(track_id)
    now = utcnow()
    if row is None or row.expires_at < now:
        raise NotFound(f"Track '{track_id}' does not exist or has expired.")
    retention = _retention(session, settings, row.building_pk)
    if row.updated_at < now - retention:
        raise NotFound(f"Track '{track_id}' does not exist or has expired.")
    return row, retention


def _context(
    session: Session, cache: LampCache, settings: Settings, building_id: str, camera_id: str
) -> _Context:
    snap, cam = load_for_locate(session, cache, building_id, camera_id)
    if cam is None:
        raise NotFound(f"Camera profile '{camera_id}' does not exist.")
    tol = Tolerances(settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance)
    return _Context(snap=snap, camera=cam.intrinsics, tolerances=tol)


def _position(p: np.ndarray, building_id: str) -> schemas.Position:
    return schemas.Position(
        x=float(p[0]), y=float(p[1]), z=float(p[2]), frame=f"building:{building_id}"
    )


def _state(est: TrackEstimate | None, building_id: str, level: Any) -> schemas.TrackState | None:
    if est is None:
        return None
    return schemas.TrackState(
        t=est.t,
        position=_position(est.position, building_id),
        velocity={"x": float(est.velocity[0]), "y": float(est.velocity[1])},
        speed_m_s=float(np.hypot(*est.velocity)),
        heading_deg=math.degrees(est.heading) % 360.0,
        heading_sigma_deg=math.degrees(est.heading_sigma),
        level=level,
        accuracy=schemas.Accuracy(horizontal_m=est.horizontal_radius_95),
        covariance=schemas.Covariance(order=["x", "y", "z"], matrix=est.covariance.tolist()),
        step_length_m=est.step_length,
    )


def _level(
    snap: BuildingSnapshot, ordinal: int | None, name: str | None = None
) -> schemas.Level | None:
    if ordinal is None:
        return None
    return schemas.Level(ordinal=ordinal, short_name=name or snap.levels.get(ordinal))


def _view(row: TrackRecord, building_id: str, state: schemas.TrackState | None) -> schemas.TrackOut:
    return schemas.TrackOut(
        track_id=row.id,
        building_id=building_id,
        camera_id=row.camera_id,
        sequence=row.sequence,
        created_at=row.created_at,
        expires_at=row.expires_at,
        state=state,
    )


def open_track(
    session: Session,
    cache: LampCache,
    settings: Settings,
    body: schemas.TrackCreate,
    key_id: str | None,
) -> schemas.TrackOut:
    """Create a track (the building and the camera profile must exist)."""
    ctx = _context(session, cache, settings, body.building_id, body.camera_id)
    repo = TrackRepository(session)
    now = utcnow()
    retention = _retention(session, settings, ctx.snap.building_pk)
    repo.purge_expired(now)
    repo.purge_idle_before(ctx.snap.building_pk, now - retention)
    row = repo.add(
        TrackRecord(
            id=uuid.uuid4().hex,
            building_pk=ctx.snap.building_pk,
            building_id=body.building_id,
            camera_id=body.camera_id,
            device_hash=device_hash(body.device_id) if body.device_id else None,
            key_id=key_id,
            sequence=0,
            state=TrackFilter().to_dict(),
            level_ordinal=None,
            created_at=now,
            updated_at=now,
            expires_at=now + _expiry(settings, retention),
        )
    )
    return _view(row, body.building_id, None)


def _measurement(
    ctx: _Context, obs: schemas.TrackObservation, level: int | None
) -> tuple[LampMeasurement | None, MeasurementOutcome | None, int | None]:
    """The filter's input from one observation, or the outcome saying why there is none."""
    try:
        lamp = identify(ctx.snap, obs, ctx.tolerances, level)
    except OneLampError as exc:
        return None, MeasurementOutcome("lamp", obs.t, False, obs.lamp_id, f"{exc.slug}"), None
    try:
        seen = undistort_observation(observation_model(obs), ctx.camera)
    except UndistortionError:
        reason = "undistortion-failed"
        return None, MeasurementOutcome("lamp", obs.t, False, lamp.lamp_id, reason), None
    R = orientation_matrix(obs.orientation)
    assert R is not None
    yaw, pitch, roll = euler_from_R(R)
    ell = seen.ellipse
    m = LampMeasurement(
        t=obs.t,
        lamp_id=lamp.lamp_id,
        lamp_position=np.asarray(lamp.model.position, dtype=float),
        lamp_normal=np.asarray(lamp.model.normal, dtype=float),
        diameter_m=lamp.model.diameter_m,
        center_px=np.asarray(seen.center_px, dtype=float),
        mean_axis_px=None if ell is None else 0.5 * (ell.major_px + ell.minor_px),
        yaw=yaw,
        pitch=pitch,
        roll=roll,
        camera=ctx.camera,
        sigmas=input_sigmas(obs.sigmas),
        lamp_sigma_m=lamp.model.position_sigma_m or None,
    )
    return m, None, lamp.level_ordinal


def _imu(body: schemas.EpochIn) -> ImuBatch | None:
    if body.imu is None:
        return None
    return ImuBatch(
        np.asarray(body.imu.t, dtype=float),
        np.asarray(body.imu.accel, dtype=float),
        np.asarray(body.imu.gyro, dtype=float),
    )


def _steps(body: schemas.EpochIn) -> list[StepEvent]:
    return [
        StepEvent(
            t=s.t,
            heading=None if s.heading_deg is None else math.radians(s.heading_deg),
            heading_sigma=math.radians(s.heading_sigma_deg),
            length_m=s.length_m,
            length_sigma_m=s.length_sigma_m,
        )
        for s in body.steps
    ]


def _barometer(body: schemas.EpochIn) -> list[BarometerReading]:
    return [BarometerReading(b.t, b.pressure_pa, b.sigma_pa) for b in body.barometer]


def level_at_height(z: float, elevations: dict[int, float], current: int | None) -> int | None:
    """The level a camera at height ``z`` is on: the floor nearest ``z - HAND_HEIGHT_M``;
    ``current`` when the building's levels do not have distinct elevations (the default 0)."""
    if len(set(elevations.values())) < 2:
        return current
    return min(elevations, key=lambda o: abs(z - HAND_HEIGHT_M - elevations[o]))


def _frames(body: schemas.EpochIn) -> list[schemas.FrameIn]:
    return body.frames if isinstance(body, schemas.FramedEpochIn) else []


def _frame_observations(
    session: Session,
    cache: LampCache,
    settings: Settings,
    row: TrackRecord,
    frames: list[schemas.FrameIn],
    images: Sequence[bytes],
    client_present: ClientPresent,
) -> tuple[list[schemas.TrackObservation], list[MeasurementOutcome]]:
    """Each frame through the frame path of ``/v1/locate/frame``
    (docs/algorithms.md#frame-pipeline): the lamps it identified become observations at its
    time and orientation, a frame without one an outcome with the problem's slug. A client
    that left (``client_present``, asked by the frame path at its stages) ends the epoch."""
    out: list[schemas.TrackObservation] = []
    failed: list[MeasurementOutcome] = []
    for frame, image in zip(frames, images, strict=True):
        pose = frame.model_dump(mode="json", exclude_none=True, include={"orientation", "sigmas"})
        meta = api_schemas.FrameMeta.model_validate(
            {
                **frame.model_dump(mode="json", exclude_none=True, exclude={"t"}),
                "building_id": row.building_id,
                "camera_id": row.camera_id,
                "level": row.level_ordinal,
            }
        )
        try:
            seen = frame_path.frame_features(
                session,
                cache,
                settings,
                meta,
                image,
                client_present=client_present,
                path=TRACK_FRAMES_PATH,
            )
        except ClientGone:
            raise
        except OneLampError as exc:
            failed.append(MeasurementOutcome("frame", frame.t, False, reason=exc.slug))
            continue
        out += [
            schemas.TrackObservation.model_validate({**obs, **pose, "t": frame.t})
            for obs in seen.observations
        ]
    return out, failed


def _check_order(filt: TrackFilter, body: schemas.EpochIn) -> None:
    stamps = [o.t for o in body.observations] + [s.t for s in body.steps]
    stamps += [f.t for f in _frames(body)] + [b.t for b in body.barometer]
    if body.imu is not None:
        stamps.append(body.imu.t[0])
    if filt.t is not None and stamps and min(stamps) < filt.t:
        raise EpochOutOfOrder(
            f"A time stamp ({min(stamps):g} s) is before the track's last ({filt.t:g} s)."
        )


def _node_dict(n: Node) -> dict[str, Any]:
    return {
        "t": n.t, "F": n.F.tolist(), "x_pred": n.x_pred.tolist(), "P_pred": n.P_pred.tolist(),
        "x": n.x.tolist(), "P": n.P.tolist(), "walking": n.walking, "reset": n.reset,
    }  # fmt: skip


def _node(d: dict[str, Any]) -> Node:
    arr = {k: np.asarray(d[k], dtype=float) for k in ("F", "x_pred", "P_pred", "x", "P")}
    # A node stored before the barometer's state: b_h unset (it is independent of the rest).
    arr["x_pred"], arr["P_pred"] = pad_state(arr["x_pred"], arr["P_pred"])
    arr["x"], arr["P"] = pad_state(arr["x"], arr["P"])
    arr["F"] = pad_transition(arr["F"])
    return Node(t=float(d["t"]), walking=bool(d["walking"]), reset=bool(d["reset"]), **arr)


def _outcome(o: MeasurementOutcome) -> schemas.MeasurementOut:
    return schemas.MeasurementOut(
        kind=o.kind,  # type: ignore[arg-type]
        t=o.t,
        used=o.used,
        lamp_id=o.lamp_id,
        reason=o.reason,
        mahalanobis_d2=o.mahalanobis_d2,
        gate_d2=o.gate_d2,
    )


def post_epoch(
    session: Session,
    cache: LampCache,
    settings: Settings,
    track_id: str,
    body: schemas.EpochIn,
    images: Sequence[bytes] = (),
    client_present: ClientPresent = always_present,
) -> schemas.EpochOut:
    """Apply one epoch and answer the filtered state at its last stamp.

    An epoch with frames (:class:`~server.tracks.schemas.FramedEpochIn`) brings ``images``,
    one per ``frames`` entry; they are read only once the sequence and the stamps are checked.
    A client that left (``client_present``, :mod:`server.services.abandon`) gets
    ``ClientGone`` instead of its remaining frames, and before the filter, so the track does
    not advance past a sequence whose answer nobody read.
    """
    repo = TrackRepository(session)
    row, retention = _live(session, settings, repo, track_id)
    if body.sequence != row.sequence + 1:
        raise StaleSequence(
            f"Track '{track_id}' is at sequence {row.sequence}; send {row.sequence + 1}."
        )
    building_id = row.building_id
    ctx = _context(session, cache, settings, building_id, row.camera_id)
    filt = TrackFilter.from_dict(row.state)
    _check_order(filt, body)
    frames = _frames(body)
    seen, early = _frame_observations(session, cache, settings, row, frames, images, client_present)
    if frames:
        abandon_if_gone(client_present, TRACK_FRAMES_PATH, "before-filter")
    lamps, level = [], row.level_ordinal
    for obs in sorted([*body.observations, *seen], key=lambda o: o.t):
        m, outcome, lamp_level = _measurement(ctx, obs, level)
        if m is not None:
            lamps.append(m)
            level = lamp_level if level is None else level
        if outcome is not None:
            early.append(outcome)
    res = filt.process(_imu(body), _steps(body), lamps, barometer=_barometer(body))
    outcomes = early + list(res.outcomes)
    level, name = _epoch_level(ctx, repo, row, lamps, res.outcomes, res.estimate)
    now = utcnow()
    state = _state(res.estimate, building_id, _level(ctx.snap, level, name))
    values = {
        "sequence": body.sequence,
        "state": filt.to_dict(),
        "level_ordinal": level,
        "updated_at": now,
        "expires_at": now + _expiry(settings, retention),
    }
    if not repo.advance(track_id, row.sequence, values):
        raise StaleSequence(f"Another epoch {body.sequence} of track '{track_id}' came first.")
    repo.purge_epochs_before(track_id, now - retention)
    repo.add_epoch(
        TrackEpochRecord(
            track_id=track_id,
            sequence=body.sequence,
            t_end=filt.t,
            nodes=[_node_dict(n) for n in res.nodes],
            outcomes=[_outcome(o).model_dump() for o in outcomes],
            estimate=None if state is None else state.model_dump(),
            created_at=now,
        )
    )
    return schemas.EpochOut(
        track_id=track_id,
        sequence=body.sequence,
        state=state,
        measurements=[_outcome(o) for o in outcomes],
    )


def _lamp_level(ctx: _Context, lamp_id: str) -> int:
    return ctx.snap.lamps[lamp_id].level_ordinal


def _epoch_level(
    ctx: _Context,
    repo: TrackRepository,
    row: TrackRecord,
    lamps: Sequence[LampMeasurement],
    outcomes: Sequence[MeasurementOutcome],
    estimate: TrackEstimate | None,
) -> tuple[int | None, str | None]:
    """The level of the last lamp used; without one, where the barometer puts the height
    (the levels' elevations); else the track's. With the level's short name when it was read
    (a level without lamps is not in the snapshot)."""
    used_levels = [
        _lamp_level(ctx, m.lamp_id)
        for m in lamps
        if any(o.used and o.lamp_id == m.lamp_id and o.t == m.t for o in outcomes)
    ]
    if used_levels:
        return used_levels[-1], None
    if estimate is not None and any(o.kind == "barometer" and o.used for o in outcomes):
        levels = repo.levels(ctx.snap.building_pk)
        elevations = {o: e for o, (e, _) in levels.items()}
        ordinal = level_at_height(float(estimate.position[2]), elevations, row.level_ordinal)
        return ordinal, levels[ordinal][1] if ordinal in levels else None
    return row.level_ordinal, None


def get_track(
    session: Session, cache: LampCache, settings: Settings, track_id: str
) -> schemas.TrackDetail:
    """The track, its current state and its trajectory, filtered and smoothed."""
    repo = TrackRepository(session)
    row, retention = _live(session, settings, repo, track_id)
    building_id = row.building_id
    ctx = _context(session, cache, settings, building_id, row.camera_id)
    since = utcnow() - retention
    nodes = [_node(d) for e in repo.epochs(track_id, MAX_EPOCHS_READ, since) for d in e.nodes]
    smoothed = rts_smooth(nodes)

    def point(t: float, x: np.ndarray, P: np.ndarray) -> schemas.TrajectoryPoint:
        est = estimate_of(t, x, P)
        return schemas.TrajectoryPoint(
            t=t,
            position=_position(est.position, building_id),
            horizontal_m=est.horizontal_radius_95,
        )

    filt = TrackFilter.from_dict(row.state)
    name = None
    if row.level_ordinal is not None and row.level_ordinal not in ctx.snap.levels:
        # A level the barometer put the track on may have no lamps (not in the snapshot).
        name = repo.levels(ctx.snap.building_pk).get(row.level_ordinal, (0.0, ""))[1] or None
    level = _level(ctx.snap, row.level_ordinal, name)
    view = _view(row, building_id, _state(filt.estimate(), building_id, level))
    return schemas.TrackDetail(
        **view.model_dump(),
        filtered=[point(n.t, n.x, n.P) for n in nodes],
        smoothed=[point(n.t, x, P) for n, (x, P) in zip(nodes, smoothed, strict=True)],
    )


def delete_track(session: Session, track_id: str) -> None:
    """Delete a track and its epochs (404 when there is none)."""
    if not TrackRepository(session).delete(track_id):
        raise NotFound(f"Track '{track_id}' does not exist.")


def erase_device(session: Session, device_id: str, building_ids: Collection[str] | None) -> int:
    """Delete every track opened with ``device_id`` (in ``building_ids`` when given, a
    building-scoped key's reach), under either pseudonym a track may carry: the keyed one, or
    the plain SHA-256 of tracks opened before pseudonyms were keyed (as the fix log's rows,
    :func:`server.services.fixlog.device_hashes`); how many (docs/api.md#privacy-and-fix-log)."""
    return TrackRepository(session).delete_device(device_hashes(device_id), building_ids)


__all__ = [
    "EpochOutOfOrder",
    "StaleSequence",
    "delete_track",
    "erase_device",
    "get_track",
    "open_track",
    "post_epoch",
]
