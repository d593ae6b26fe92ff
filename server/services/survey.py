"""``GET /v1/buildings/{building_id}/survey:check``: what in a lamp survey will hurt positioning.

Each finding is an issue ``{kind, severity, lamp_ids, level, detail, data}``; ``error`` means
fixes will fail or be wrong, ``warning`` that they may, ``info`` what is merely unavailable.

* ``pwm-ambiguous`` -- two PWM lamps a measurement can match both of: their frequency windows
  (``± pwm_frequency_tolerance_rel``) and duty windows (``± pwm_duty_tolerance``) overlap, the
  tolerances identification uses (``server.services.identify``). An error on one level; a
  warning across levels (a locate request's ``level`` separates them).
  ``pwm-ambiguous-without-duty`` -- only the frequency windows overlap: the lamps are told
  apart only when the phone measures the duty.
* ``itf-duplicate-code`` -- one ITF code on several lamps (error on one level, else warning).
* ``itf-packet-too-long`` -- a frame cannot hold one packet
  (docs/conventions.md#itf-packet-layout): the packet lasts ``units / unit_hz`` with
  ``units = quiet + 4 + (wide + 2) + digits (2 wide + 3)``, the lamp spans ``f D / h`` rows of
  ``row_time_s`` each for a camera ``h`` below it (``h`` = lamp height above its level's floor
  minus ``receiver_height_m``), per registered camera with a row time.
  ``itf-unit-shorter-than-exposure`` -- a unit shorter than half the exposure blurs elements.
* ``pwm-period-too-short`` (period under two rows: aliased) and ``pwm-too-few-periods`` (the
  lamp shows fewer than two periods) per camera.
* ``missing-parameters`` -- algorithms a lamp's record does not allow (the positioning
  policy's candidates and the registry's requirements, assuming the phone sends every
  feature): no diameter means no ``ellipse-pinhole``/``conic-pose``/``fused-range``, no beacon
  or Chen calibration no ``beacon-linear``, no RSS model no ``rss-aoa``/``fused-range``.
* ``camera-uncalibrated`` -- a registered camera whose intrinsics never came from a
  checkerboard calibration (``POST /v1/cameras/{id}/intrinsics:calibrate``).
* ``outside-footprint`` -- a lamp beyond the bounding box of its level's other lamps by more
  than the margin (default: the larger of 3 m and twice the level's median lamp spacing), a
  typical slip of a surveyed coordinate; ``below-floor`` -- a lamp under its level's floor.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from sqlalchemy.orm import Session

from server.db.models import Building, CameraProfile, Lamp
from server.db.repositories import CalibrationRepository, LampRepository, SurveyRepository
from server.positioning import policy, registry
from server.settings import Settings

# Inputs a phone can send with every observation (features, IMU, photodiode); a beacon
# pixel only when the lamp has a beacon.
PHONE_INPUTS = frozenset({"center", "ellipse", "orientation", "rss", "receiver_height"})
_LAMP_WORDS = {
    "beacon": "beacon",
    "diameter": "diameter_m",
    "beacon_offset": "beacon",
    "calibration": "a Chen calibration (POST /v1/calibrations)",
    "rss_model": "rss_model",
}
_SEVERITY_ORDER = {"error": 0, "warning": 1, "info": 2}
MIN_FOOTPRINT_MARGIN_M = 3.0
MAX_ISSUES_PER_KIND = 500


@dataclass(frozen=True)
class CheckParameters:
    receiver_height_m: float = 1.0
    footprint_margin_m: float | None = None


def itf_packet_units(digits: int, wide_ratio: int, quiet_units: int) -> int:
    """Units of one ITF packet: quiet, start, digit pairs, stop
    (docs/conventions.md#itf-packet-layout)."""
    return quiet_units + 4 + (wide_ratio + 2) + digits * (2 * wide_ratio + 3)


def _issue(
    kind: str,
    severity: str,
    lamps: Sequence[Lamp],
    detail: str,
    level: int | None = None,
    **data: Any,
) -> dict[str, Any]:
    return {
        "kind": kind,
        "severity": severity,
        "lamp_ids": [lamp.lamp_id for lamp in lamps],
        "level": level,
        "detail": detail,
        "data": data,
    }


def _pwm_pairs(frequencies: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``i < j`` of ascending ``frequencies`` whose windows
    ``[f (1 - t), f (1 + t)]`` overlap: ``f_j (1 - t) <= f_i (1 + t)``, the lower ends sorted,
    so each ``i`` pairs with a run of ``j`` found by one binary search."""
    n = len(frequencies)
    ends = np.searchsorted(frequencies * (1.0 - t), frequencies * (1.0 + t), side="right")
    counts = np.maximum(ends - np.arange(n) - 1, 0)
    first = np.repeat(np.arange(n), counts)
    # Within each i's run, j = i + 1, i + 2, ...: the offset from the run's start.
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    second = first + 1 + (np.arange(int(counts.sum())) - starts)
    return first, second


@dataclass(frozen=True)
class PwmFindings:
    """The PWM pairs a check lists, and how many more it only counts.

    Attributes
    ----------
    issues : the pairs the check's list can hold: of each kind, the first
        ``MAX_ISSUES_PER_KIND`` in the check's order (severity, kind, lamp ids).
    unlisted : ``(kind, severity) -> pairs`` past those, counted but never built.
    """

    issues: list[dict[str, Any]]
    unlisted: dict[tuple[str, str], int]


def _pwm_issues(lamps: Sequence[Lamp], settings: Settings) -> PwmFindings:
    """Pairs of PWM lamps one reading could be (``pwm-ambiguous``), or that only the duty
    tells apart (``pwm-ambiguous-without-duty``).

    The lamps' values are read once (an ORM attribute costs a descriptor call), the pairs are
    found by binary search, and only the pairs the check can list are built into issues (one
    frequency on 100 lamps is 4 950 pairs, of which 500 are listed)."""
    t, dt = settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance
    pwm = sorted(
        (
            (float(lamp.pwm_frequency_hz), lamp.pwm_duty, lamp.lamp_id, lamp.level.ordinal)
            for lamp in lamps
            if lamp.modulation_scheme == "pwm" and lamp.pwm_frequency_hz
        ),
        key=lambda row: row[0],
    )
    first, second = _pwm_pairs(np.array([row[0] for row in pwm], dtype=float), t)
    by_kind: dict[str, list[tuple[int, str, str, int, int]]] = defaultdict(list)
    for i, j in zip(first.tolist(), second.tolist(), strict=True):
        _, da, ia, la = pwm[i]
        _, db, ib, lb = pwm[j]
        close = da is None or db is None or abs(da - db) <= 2.0 * dt
        kind = "pwm-ambiguous" if close else "pwm-ambiguous-without-duty"
        severity = (
            ("error" if close else "warning") if la == lb else ("warning" if close else "info")
        )
        by_kind[kind].append((_SEVERITY_ORDER[severity], ia, ib, i, j))
    listed: list[tuple[int, int]] = []
    unlisted: dict[tuple[str, str], int] = defaultdict(int)
    severities = list(_SEVERITY_ORDER)
    for pairs in by_kind.values():
        pairs.sort()
        listed.extend((i, j) for *_, i, j in pairs[:MAX_ISSUES_PER_KIND])
    for kind, pairs in by_kind.items():
        for order, *_ in pairs[MAX_ISSUES_PER_KIND:]:
            unlisted[kind, severities[order]] += 1
    return PwmFindings([_pwm_issue(pwm[i], pwm[j], t, dt) for i, j in listed], dict(unlisted))


def _pwm_issue(
    a: tuple[float, float | None, str, int],
    b: tuple[float, float | None, str, int],
    t: float,
    dt: float,
) -> dict[str, Any]:
    fa, da, ia, la = a
    fb, db, ib, lb = b
    level = la if la == lb else None
    where = f"on level {level}" if level is not None else "on different levels"
    data = {"frequency_hz": [fa, fb], "duty": [da, db]}
    if da is None or db is None or abs(da - db) <= 2.0 * dt:
        return {
            "kind": "pwm-ambiguous",
            "severity": "error" if level is not None else "warning",
            "lamp_ids": [ia, ib],
            "level": level,
            "detail": f"{ia} ({fa:g} Hz, duty {da}) and {ib} ({fb:g} Hz, duty {db}) {where} "
            f"are within the decode tolerances of one reading (±{100 * t:g} % frequency, "
            f"±{dt:g} duty): a phone cannot tell them apart",
            "data": data,
        }
    return {
        "kind": "pwm-ambiguous-without-duty",
        "severity": "warning" if level is not None else "info",
        "lamp_ids": [ia, ib],
        "level": level,
        "detail": f"{ia} ({fa:g} Hz) and {ib} ({fb:g} Hz) {where} differ by less than the "
        f"frequency tolerance (±{100 * t:g} %): only the measured duty tells them apart, which "
        "a frame does not (LED drivers bias the duty by 0.1-0.2), so a frame needs another "
        "lamp in view to name either",
        "data": data,
    }


def _itf_duplicates(lamps: Sequence[Lamp]) -> list[dict[str, Any]]:
    by_code: dict[str, list[Lamp]] = defaultdict(list)
    for lamp in lamps:
        if lamp.modulation_scheme == "itf" and lamp.itf_code:
            by_code[lamp.itf_code].append(lamp)
    out = []
    for code, group in sorted(by_code.items()):
        if len(group) < 2:
            continue
        by_level: dict[int, list[Lamp]] = defaultdict(list)
        for lamp in group:
            by_level[lamp.level.ordinal].append(lamp)
        for level, same in sorted(by_level.items()):
            if len(same) > 1:
                names = ", ".join(lamp.lamp_id for lamp in same)
                out.append(
                    _issue(
                        "itf-duplicate-code",
                        "error",
                        same,
                        f"ITF code {code} is sent by {names} on level {level}",
                        level,
                        code=code,
                    )
                )
        if len(by_level) > 1:
            names = ", ".join(lamp.lamp_id for lamp in group)
            out.append(
                _issue(
                    "itf-duplicate-code",
                    "warning",
                    group,
                    f"ITF code {code} is sent by {names} on levels "
                    f"{sorted(by_level)}: a locate request must name its level",
                    None,
                    code=code,
                )
            )
    return out


def _camera_issues(lamp: Lamp, cam: CameraProfile, params: CheckParameters) -> list[dict[str, Any]]:
    """Rolling-shutter checks of one lamp seen by one camera from the typical distance."""
    if cam.row_time_s is None or not lamp.diameter_m:
        return []
    distance = lamp.z - (lamp.level.elevation_m + params.receiver_height_m)
    if distance <= 0.05:
        return []
    f_rows = cam.fy if cam.rolling_axis == "rows" else cam.fx
    rows = f_rows * lamp.diameter_m / distance
    span_s = rows * cam.row_time_s
    level = lamp.level.ordinal
    common = {
        "camera_id": cam.camera_id,
        "distance_m": distance,
        "lamp_rows": rows,
        "lamp_span_s": span_s,
    }
    out = []
    if lamp.modulation_scheme == "itf" and lamp.itf_code and lamp.itf_unit_hz:
        w = lamp.itf_wide_ratio or 3
        q = lamp.itf_quiet_units or 10
        units = itf_packet_units(len(lamp.itf_code), w, q)
        packet_s = units / lamp.itf_unit_hz
        if span_s < packet_s:
            out.append(
                _issue(
                    "itf-packet-too-long",
                    "warning",
                    (lamp,),
                    f"{lamp.lamp_id} spans {rows:.0f} rows ({1e3 * span_s:.3g} ms) of camera "
                    f"{cam.camera_id} from {distance:.2f} m, shorter than one packet of "
                    f"{units} units at {lamp.itf_unit_hz:g} Hz ({1e3 * packet_s:.3g} ms): raise "
                    f"unit_hz to at least {units / span_s:.0f} or use a shorter code",
                    level,
                    packet_units=units,
                    packet_s=packet_s,
                    packets_visible=span_s / packet_s,
                    max_distance_m=f_rows * lamp.diameter_m * cam.row_time_s / packet_s,
                    min_unit_hz=units / span_s,
                    **common,
                )
            )
        unit_s = 1.0 / lamp.itf_unit_hz
        if cam.exposure_s is not None and unit_s <= 0.5 * cam.exposure_s:
            out.append(
                _issue(
                    "itf-unit-shorter-than-exposure",
                    "warning",
                    (lamp,),
                    f"{lamp.lamp_id}'s unit ({1e6 * unit_s:.3g} µs) is not longer than half "
                    f"of camera {cam.camera_id}'s exposure ({1e6 * cam.exposure_s:.3g} µs): "
                    "element widths blur",
                    level,
                    unit_s=unit_s,
                    exposure_s=cam.exposure_s,
                    camera_id=cam.camera_id,
                )
            )
    if lamp.modulation_scheme == "pwm" and lamp.pwm_frequency_hz:
        period_rows = 1.0 / (lamp.pwm_frequency_hz * cam.row_time_s)
        periods = span_s * lamp.pwm_frequency_hz
        if period_rows < 2.0:
            out.append(
                _issue(
                    "pwm-period-too-short",
                    "error",
                    (lamp,),
                    f"{lamp.lamp_id}'s {lamp.pwm_frequency_hz:g} Hz period is "
                    f"{period_rows:.2f} rows of camera {cam.camera_id}: under two rows the "
                    "stripes alias",
                    level,
                    period_rows=period_rows,
                    **common,
                )
            )
        elif periods < 2.0:
            out.append(
                _issue(
                    "pwm-too-few-periods",
                    "warning",
                    (lamp,),
                    f"{lamp.lamp_id} shows {periods:.2f} periods of {lamp.pwm_frequency_hz:g} "
                    f"Hz to camera {cam.camera_id} from {distance:.2f} m; frequency and duty "
                    "need at least two",
                    level,
                    periods_visible=periods,
                    **common,
                )
            )
    return out


def _algorithms(lamp: Lamp, calibrated: set[str]) -> tuple[dict[str, Any], dict[str, list[str]]]:
    have = set(PHONE_INPUTS)
    if lamp.diameter_m:
        have.add("diameter")
    if lamp.beacon_dx is not None and lamp.beacon_dy is not None:
        have |= {"beacon", "beacon_offset"}
    if lamp.rss_model:
        have.add("rss_model")
    if calibrated:
        have.add("calibration")
    missing: dict[str, list[str]] = {}
    available = []
    # Every single-lamp algorithm auto can try (the lamp's own calibration state decides the
    # order); a survey has no frame, so multi-lamp is not among them.
    for name in policy.candidates("all", "best", have):
        lacks = registry.missing_inputs(name, have)
        if lacks:
            missing[name] = [
                " or ".join("+".join(_LAMP_WORDS.get(n, n) for n in alt.split("+"))
                            for alt in item.split(" or "))
                for item in lacks
            ]  # fmt: skip
        else:
            available.append(name)
    return {"lamp_id": lamp.lamp_id, "available": available, "missing": missing}, missing


def _missing_issues(
    lamps: Sequence[Lamp], calibrated: dict[str, set[str]]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    per_lamp = []
    groups: dict[tuple[str, tuple[str, ...]], list[Lamp]] = defaultdict(list)
    for lamp in lamps:
        view, missing = _algorithms(lamp, calibrated.get(lamp.lamp_id, set()))
        per_lamp.append(view)
        for name, words in missing.items():
            groups[(name, tuple(words))].append(lamp)
    issues = []
    for (name, needs), group in sorted(groups.items()):
        issues.append(
            _issue(
                "missing-parameters",
                "info",
                group,
                f"{name} is unavailable for {len(group)} lamp(s): "
                f"{', '.join(lamp.lamp_id for lamp in group[:10])}"
                f"{' …' if len(group) > 10 else ''}; each needs {', '.join(needs)}",
                None,
                algorithm=name,
                needs=list(needs),
            )
        )
    return issues, per_lamp


def _leave_one_out_bounds(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point, the bounding box of all the *other* points (n >= 2), in O(n log n)."""
    n = len(xy)
    order = np.argsort(xy, axis=0)
    rows = np.arange(xy.shape[1])
    lo = np.broadcast_to(xy[order[0], rows], xy.shape).copy()
    hi = np.broadcast_to(xy[order[-1], rows], xy.shape).copy()
    for axis in rows:
        lo[order[0, axis], axis] = xy[order[1, axis], axis]
        hi[order[n - 1, axis], axis] = xy[order[n - 2, axis], axis]
    return lo, hi


def _footprint_issues(lamps: Sequence[Lamp], params: CheckParameters) -> list[dict[str, Any]]:
    by_level: dict[int, list[Lamp]] = defaultdict(list)
    for lamp in lamps:
        by_level[lamp.level.ordinal].append(lamp)
    out = []
    for level, group in sorted(by_level.items()):
        for lamp in group:
            if lamp.z < lamp.level.elevation_m:
                out.append(
                    _issue(
                        "below-floor",
                        "error",
                        (lamp,),
                        f"{lamp.lamp_id} is at z = {lamp.z:g} m, below level {level}'s floor "
                        f"({lamp.level.elevation_m:g} m)",
                        level,
                        z=lamp.z,
                        elevation_m=lamp.level.elevation_m,
                    )
                )
        if len(group) < 4:
            continue
        xy = np.array([[lamp.x, lamp.y] for lamp in group])
        margin = params.footprint_margin_m
        if margin is None:
            spacing, _ = cKDTree(xy).query(xy, k=2)
            margin = max(MIN_FOOTPRINT_MARGIN_M, 2.0 * float(np.median(spacing[:, 1])))
        lo, hi = _leave_one_out_bounds(xy)
        for i, lamp in enumerate(group):
            outside = float(max(0.0, *(lo[i] - xy[i]), *(xy[i] - hi[i])))
            if outside > margin:
                out.append(
                    _issue(
                        "outside-footprint",
                        "warning",
                        (lamp,),
                        f"{lamp.lamp_id} at ({lamp.x:g}, {lamp.y:g}) is {outside:.1f} m beyond "
                        f"the bounding box of level {level}'s other lamps (margin "
                        f"{margin:.1f} m): check its surveyed position",
                        level,
                        distance_m=outside,
                        margin_m=margin,
                        bbox={
                            "x": [float(lo[i, 0]), float(hi[i, 0])],
                            "y": [float(lo[i, 1]), float(hi[i, 1])],
                        },
                    )
                )
    return out


def listed(
    issues: list[dict[str, Any]], unlisted: dict[tuple[str, str], int]
) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """The check's list (sorted, capped by :func:`_capped`) and its counts by severity, of
    ``issues`` and the ``unlisted`` ones only counted (``(kind, severity) -> n``)."""
    issues.sort(key=lambda i: (_SEVERITY_ORDER[i["severity"]], i["kind"], i["lamp_ids"]))
    counts = {s: sum(1 for i in issues if i["severity"] == s) for s in _SEVERITY_ORDER}
    for (_, severity), n in unlisted.items():
        counts[severity] += n
    return _capped(issues, unlisted), counts


def _capped(
    issues: list[dict[str, Any]], unlisted: dict[tuple[str, str], int]
) -> list[dict[str, Any]]:
    """At most ``MAX_ISSUES_PER_KIND`` of a kind (one lamp frequency on 100 lamps is 4950
    pairs); a last issue of that kind says how many were left out (``counts`` has them all)."""
    seen: dict[str, int] = defaultdict(int)
    out = []
    for issue in issues:
        seen[issue["kind"]] += 1
        if seen[issue["kind"]] <= MAX_ISSUES_PER_KIND:
            out.append(issue)
    for (kind, _), n in unlisted.items():
        seen[kind] += n
    for kind, n in seen.items():
        if n > MAX_ISSUES_PER_KIND:
            out.append(
                {
                    "kind": kind,
                    "severity": "info",
                    "lamp_ids": [],
                    "level": None,
                    "detail": f"{n - MAX_ISSUES_PER_KIND} more {kind} issues are not listed",
                    "data": {"omitted": n - MAX_ISSUES_PER_KIND},
                }
            )
    return out


def check_survey(
    session: Session, building: Building, settings: Settings, params: CheckParameters
) -> dict[str, Any]:
    lamps = LampRepository(session).all_for_building(building.id)
    all_cameras = SurveyRepository(session).all_cameras()
    cameras = [c for c in all_cameras if c.row_time_s is not None]
    calibrated: dict[str, set[str]] = defaultdict(set)
    for lamp_id, camera_id, _ in CalibrationRepository(session).for_building(building.id):
        calibrated[lamp_id].add(camera_id)

    pwm = _pwm_issues(lamps, settings)
    issues = pwm.issues + _itf_duplicates(lamps)
    for cam in all_cameras:
        if cam.intrinsics_calibration is None:
            issues.append(
                _issue(
                    "camera-uncalibrated",
                    "info",
                    (),
                    f"camera {cam.camera_id}'s intrinsics are nominal: calibrate them with "
                    f"POST /v1/cameras/{cam.camera_id}/intrinsics:calibrate",
                    None,
                    camera_id=cam.camera_id,
                )
            )
    for lamp in lamps:
        for cam in cameras:
            issues.extend(_camera_issues(lamp, cam, params))
    issues.extend(_footprint_issues(lamps, params))
    missing, per_lamp = _missing_issues(lamps, calibrated)
    issues.extend(missing)
    issues, counts = listed(issues, pwm.unlisted)
    return {
        "building_id": building.building_id,
        "lamp_db_version": building.lamp_db_version,
        "lamps": len(lamps),
        "cameras": [c.camera_id for c in cameras],
        "parameters": {
            "receiver_height_m": params.receiver_height_m,
            "footprint_margin_m": params.footprint_margin_m,
            "pwm_frequency_tolerance_rel": settings.pwm_frequency_tolerance_rel,
            "pwm_duty_tolerance": settings.pwm_duty_tolerance,
        },
        "ok": counts["error"] == 0,
        "counts": counts,
        "issues": issues,
        "algorithms": per_lamp,
    }
