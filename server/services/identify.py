"""Lamp snapshots for the locate path, and identification of an observed lamp.

An observation names its lamp by ``lamp_id`` or by a decoded signal. A PWM signal matches the
lamps whose registered frequency (and duty, when measured) lie within the tolerance; an ITF
code matches exactly. More than one match is answered 409 and never guessed.
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy.orm import Session

from server.api import schemas
from server.buildings.domain import cached_lamp
from server.cameras.domain import camera_intrinsics
from server.db.repositories import BuildingRepository, CalibrationRepository, LampRepository
from server.errors import AmbiguousLamp, NotFound, UnknownLamp
from server.services import resilience
from server.services.cache import BuildingSnapshot, CachedLamp, LampCache, StoredCamera
from server.services.convert import calibration_from_record


def load_for_locate(
    session: Session,
    cache: LampCache,
    building_id: str,
    camera_id: str | None,
    locate_inputs_epoch: int | None = None,
) -> tuple[BuildingSnapshot, StoredCamera | None]:
    """The building's lamps and camera profile ``camera_id`` (None: none wanted), in one
    round trip that also reads the building's ``lamp_db_version``.

    The lamps come from the cache when that version still holds. When the read fails because
    the database does not answer, the cached snapshot and this worker's last read of the
    camera are used if both were confirmed within the outage grace (the cache's
    ``max_stale_s``), and the request is flagged ``stale-lamp-db``; otherwise the error
    propagates (503).

    With ``locate_inputs_epoch`` (the change count read with the caller's key) the read is
    skipped when this worker made it at that same count: nothing it returns can have changed
    since, and on a hot path it was the one round trip left besides the key's.
    """
    epoch = locate_inputs_epoch
    found = None if epoch is None else cache.remembered_inputs(epoch, building_id, camera_id)
    try:
        if found is None:
            found = BuildingRepository(session).version_and_camera(building_id, camera_id)
            if epoch is not None and found is not None:
                cache.remember_inputs(epoch, building_id, camera_id, found)
    except Exception as exc:
        if not resilience.is_db_down(exc):
            raise
        snap = cache.recent(building_id)
        camera = resilience.recent_camera(camera_id) if camera_id is not None else None
        if snap is None or (camera_id is not None and camera is None):
            raise
        resilience.reset_session(session)
        resilience.flag_degraded(resilience.STALE_FLAG)
        return snap, camera
    if found is None:
        raise NotFound(f"Building '{building_id}' does not exist.")
    building_pk, version, camera_columns = found
    camera = None
    if camera_id is not None:
        if camera_columns is None:
            raise NotFound(f"Camera profile '{camera_id}' does not exist.")
        camera = resilience.confirm_camera(
            StoredCamera(
                camera_intrinsics(**camera_columns),
                camera_id,
                camera_columns["rolling_axis"],
                camera_columns["row_time_s"],
                camera_columns["exposure_s"],
            )
        )
    snap = cache.get(building_id, version)
    if snap is None:
        snap = _read_snapshot(session, cache, building_id, building_pk, version)
    return snap, camera


def _read_snapshot(
    session: Session, cache: LampCache, building_id: str, building_pk: int, version: str
) -> BuildingSnapshot:
    lamps = {}
    levels: dict[int, str] = {}
    for row in LampRepository(session).all_for_building(building_pk):
        lamps[row.lamp_id] = cached_lamp(row)
        levels[row.level.ordinal] = row.level.short_name
    calibrations = {
        (lamp_id, camera_id): calibration_from_record(cal)
        for lamp_id, camera_id, cal in CalibrationRepository(session).for_building(building_pk)
    }
    snap = BuildingSnapshot(
        building_pk=building_pk,
        building_id=building_id,
        lamp_db_version=version,
        lamps=lamps,
        calibrations=calibrations,
        levels=levels,
    )
    cache.put(snap)
    return snap


@dataclass(frozen=True)
class Tolerances:
    frequency_rel: float
    duty_abs: float


def pwm_candidates(
    snap: BuildingSnapshot, frequency_hz: float, duty: float | None, tol: Tolerances
) -> list[CachedLamp]:
    """The PWM lamps a measured (frequency, duty) could be.

    Frequency decides first: rolling-shutter stripes give it to a fraction of a percent. The
    duty, which blur and bright LED chips bias by 0.1-0.2 on real frames, only separates
    lamps whose frequencies are both in tolerance; if it matches none of those, they all stay
    candidates (and the caller answers 409 rather than guess).
    """
    by_frequency = [
        lamp
        for lamp in snap.lamps.values()
        if lamp.scheme == "pwm"
        and lamp.pwm_frequency_hz is not None
        and abs(frequency_hz - lamp.pwm_frequency_hz) <= tol.frequency_rel * lamp.pwm_frequency_hz
    ]
    if len(by_frequency) <= 1 or duty is None:
        return by_frequency
    by_duty = [
        lamp
        for lamp in by_frequency
        if lamp.pwm_duty is None or abs(duty - lamp.pwm_duty) <= tol.duty_abs
    ]
    return by_duty or by_frequency


def identify(
    snap: BuildingSnapshot,
    obs: schemas.ObservationIn,
    tol: Tolerances,
    level: int | None = None,
) -> CachedLamp:
    """The lamp an observation shows, or UnknownLamp / AmbiguousLamp."""
    if obs.lamp_id is not None:
        lamp = snap.lamps.get(obs.lamp_id)
        if lamp is None:
            raise UnknownLamp(f"Lamp '{obs.lamp_id}' is not in building '{snap.building_id}'.")
        # lamp_id is authoritative; a signal that disagrees is reported by the caller
        # (see signal_disagrees), not refused: the phone may have misdecoded it.
        return lamp
    assert obs.signal is not None
    sig = obs.signal
    if isinstance(sig, schemas.PwmSignal):
        matches = pwm_candidates(snap, sig.frequency_hz, sig.duty, tol)
        described = f"PWM {sig.frequency_hz:g} Hz" + (
            f", duty {sig.duty:g}" if sig.duty is not None else ""
        )
    else:
        matches = [
            lamp
            for lamp in snap.lamps.values()
            if lamp.scheme == "itf" and lamp.itf_code == sig.code
        ]
        described = f"ITF code {sig.code}"
    if level is not None and len(matches) > 1:
        matches = [lamp for lamp in matches if lamp.level_ordinal == level] or matches
    if not matches:
        raise UnknownLamp(f"No lamp in building '{snap.building_id}' sends {described}.")
    if len(matches) > 1:
        names = sorted(lamp.lamp_id for lamp in matches)
        raise AmbiguousLamp(
            f"{described} matches {len(matches)} lamps ({', '.join(names)}); "
            "send lamp_id, a level, or a more precise measurement.",
            candidates=names,
        )
    return matches[0]


def signal_disagrees(
    snap: BuildingSnapshot, lamp: CachedLamp, obs: schemas.ObservationIn, tol: Tolerances
) -> bool:
    """Whether the observation's signal, on its own, would not name ``lamp`` among its
    candidates: the rule :func:`identify` applies (PWM frequency first, the duty only to
    separate lamps whose frequencies both match), so a frame's echoed features, which carry
    both the lamp id and the decoded signal, never disagree with themselves."""
    sig = obs.signal
    if sig is None:
        return False
    if isinstance(sig, schemas.ItfSignal):
        return not (lamp.scheme == "itf" and lamp.itf_code == sig.code)
    candidates = pwm_candidates(snap, sig.frequency_hz, sig.duty, tol)
    return all(c.lamp_id != lamp.lamp_id for c in candidates)
