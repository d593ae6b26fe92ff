"""``beacon-linear``: Chen et al., IEEE Access 2024 (docs/algorithms.md#papers), section II.C-D.

One ceiling lamp with a small non-flickering beacon at its rim. Three reference images calibrate
the optical centre ``O`` and a per-axis linear map from *corrected* lamp pixels to the receiver's
world position; a fix rotates the lamp pixel about ``O`` until the lamp-beacon direction is image
``+u`` (removing the heading) and applies the map.

Geometry in this project's conventions (why the map works). For a level camera looking up at
vertical distance ``H`` with focal length ``f`` and heading ``yaw``, the lamp's pixel is
``l' - O = (f / H) Rz(-yaw) (L - C)_xy``, and the lamp-to-beacon image direction is
``theta = phi_b - yaw`` where ``phi_b`` is the beacon's world azimuth. Rotating ``l' - O`` by
``-theta`` (eq. 7-12) gives ``l'' - O = (f / H) Rz(-phi_b) (L - C)_xy``: the image a camera with
heading ``phi_b`` would take. With the beacon along world +x (``phi_b = 0``) this is
``u'' - x0 = f (Lx - Cx) / H``, hence ``Cx = k1 u'' + B1`` with ``k1 = -H / f`` and
``B1 = Lx + x0 H / f`` (same for y): exactly eq. 17-18, and exact for noise-free level inputs.

The map is only valid at the calibrated vertical distance, for a level camera, and for a beacon
along world +-x. The project's improvements, each an option of :func:`beacon_linear`, lift that:

``scale_with_height``
    ``C_xy = L_xy - (H / f_eff) Rz(phi_b) (l'' - O)`` with ``H`` from the receiver height, or from
    the lamp's imaged size ``H = f_eff D / d``; ``f_eff`` and ``O`` come from the calibration,
    ``L`` from the survey. One calibration then serves every height and any beacon azimuth.
``imu_derotation``
    Lamp and beacon pixels (and the ellipse, when given) are mapped through the homography of
    the IMU's roll and pitch, ``K_O R_t K_O^-1`` with ``K_O = [[f_eff, 0, x0], [0, f_eff, y0],
    [0, 0, 1]]``, into the image of a level camera at the same place and heading, before the
    map. With an ellipse the de-rotated outline is an exact circle whose centre is the projected
    lamp centre, so the ellipse-centre bias of tilted views disappears too.

Square pixels are assumed (as by the paper: eq. 7-12 rotate in pixel units).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ._util import SolveError, beacon_offset3, positive, rotation, unit3, vec2, vec3, wrap_angle
from .conic import _cone
from .projection import ellipse_from_conic
from .rotations import rotvec_to_R, tilt_matrix
from .types import (
    CameraIntrinsics,
    ChenCalibration,
    ChenReference,
    Ellipse,
    FloatArray,
    InputSigmas,
    Lamp,
    Observation,
    PoseEstimate,
)
from .uncertainty import Solved, with_covariance

ALGORITHM = "beacon-linear"
# Below this pixel separation a coordinate difference is noise, not geometry.
MIN_PIXEL_SEPARATION = 1.0


def _correct(
    xl: float, yl: float, xb: float, yb: float, x0: float, y0: float
) -> tuple[float, float, float]:
    """Chen eq. 7-12: rotate the lamp pixel about ``O`` so the beacon lies along image +u.

    Returns ``(x'', y'', theta)``. ``atan2`` replaces the printed ``arctan`` (which loses the
    quadrant: every heading in a half-turn would map to the same one).
    """
    dxb, dyb = xb - xl, yb - yl
    if math.hypot(dxb, dyb) < 1e-9:
        raise SolveError("beacon coincides with the lamp centre")
    alpha = math.atan2(yl - y0, xl - x0)  # eq. 7
    theta = math.atan2(dyb, dxb)  # eq. 8
    beta = alpha - theta  # eq. 9
    r = math.hypot(xl - x0, yl - y0)  # eq. 12
    return x0 + r * math.cos(beta), y0 + r * math.sin(beta), theta  # eq. 10-11


def optical_center_candidates(
    l2: ArrayLike, l3: ArrayLike
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Chen eq. 2-3 and 5-6: the two apices ``O1, O2`` of the isosceles right triangle on l2-l3.

    Reference 3 is reference 2 turned 90 deg about the optical axis, so the optical centre sees
    the two lamp centres at equal distance and at a right angle.
    """
    x2, y2 = vec2(l2, "reference 2 lamp centre")
    x3, y3 = vec2(l3, "reference 3 lamp centre")
    mx, my = 0.5 * (x2 + x3), 0.5 * (y2 + y3)
    o1 = (mx + (y3 - my), my + (mx - x3))  # eq. 2-3
    o2 = (mx - (y3 - my), my - (mx - x3))  # eq. 5-6
    return o1, o2


def _failed_calibration(reason: str, h: float = math.nan) -> ChenCalibration:
    nan2 = np.full(2, np.nan)
    return ChenCalibration(
        optical_center=nan2,
        k=nan2.copy(),
        b=nan2.copy(),
        vertical_distance_m=h,
        ok=False,
        reason=reason,
    )


def calibrate_chen(
    references: Sequence[ChenReference],
    camera: CameraIntrinsics,
    lamp: Lamp,
    *,
    optical_center: ArrayLike | None = None,
    candidate_rule: str = "nearest-centre",
) -> ChenCalibration:
    """Chen et al.'s optical-centre and scale calibration (section II.C, eq. 2-16).

    Parameters
    ----------
    references : sequence of 3 ChenReference
        In the paper's order: 1 and 2 at known receiver positions, 3 at 2's position turned 90 deg
        about the optical axis (either sense).
    camera : CameraIntrinsics
        Gives the image size (for the candidate choice) and the nominal principal point the
        result's offset is reported against.
    lamp : Lamp
        The lamp the references saw; its height sets ``vertical_distance_m``.
    optical_center : array_like, optional
        Use this optical centre instead of eq. 2-6 (e.g. the nominal ``(cx, cy)``: the paper's
        "before calibration" baseline).
    candidate_rule : {"nearest-centre", "beacon-sense"}
        ``nearest-centre`` (the paper): of eq. 2-3 and 5-6 keep the apex nearer the image centre
        ``((width-1)/2, (height-1)/2)``. ``beacon-sense``: keep the apex about which l2 -> l3 turns
        the same way as the beacon direction b2-l2 -> b3-l3 (correct even when the lamp images
        are near the centre and the wrong apex happens to be nearer).

    Returns
    -------
    ChenCalibration
        ``ok=False`` with a reason for degenerate references (never raises for bad data).
        ``residuals`` (pixels, metres or degrees as named): ``turn_angle_error_deg`` (beacon
        turn between refs 2 and 3 minus 90 deg), ``ref3_beacon_px`` (beacon 3 predicted by
        turning beacon 2 about O), ``ref3_position_m`` (ref 3's fix vs its known position),
        ``isosceles_px`` and ``apex_angle_error_deg`` (triangle check, non-zero only with a given
        ``optical_center``), ``k_ratio`` (``|k1|/|k2| - 1``), ``receiver_z_spread_m``,
        ``ref2_ref3_separation_m``, ``principal_point_offset_px``, ``focal_eff_x_px``,
        ``focal_eff_y_px`` and ``rotation_sense_mismatch`` (1 when the chosen apex contradicts
        the beacons).
    """
    try:
        return _calibrate(references, camera, lamp, optical_center, candidate_rule)
    except SolveError as e:
        return _failed_calibration(str(e))


def _calibrate(
    references: Sequence[ChenReference],
    camera: CameraIntrinsics,
    lamp: Lamp,
    optical_center: ArrayLike | None,
    candidate_rule: str,
) -> ChenCalibration:
    if candidate_rule not in ("nearest-centre", "beacon-sense"):
        raise SolveError(f"unknown candidate rule {candidate_rule!r}")
    if len(references) != 3:
        raise SolveError(f"need exactly 3 reference observations, got {len(references)}")
    _, _, Lz = vec3(lamp.position, "lamp position")
    ls = [vec2(r.center_px, f"reference {i + 1} lamp centre") for i, r in enumerate(references)]
    bs = [vec2(r.beacon_px, f"reference {i + 1} beacon") for i, r in enumerate(references)]
    ps = [
        vec3(r.receiver_position, f"reference {i + 1} position") for i, r in enumerate(references)
    ]
    for i in range(3):
        if math.dist(ls[i], bs[i]) < 1e-9:
            raise SolveError(f"reference {i + 1}: beacon coincides with the lamp centre")
    (x2, y2), (x3, y3) = ls[1], ls[2]
    if math.dist(ls[1], ls[2]) < MIN_PIXEL_SEPARATION:
        raise SolveError(
            "references 2 and 3 lamp centres coincide: the lamp is at the optical centre or "
            "reference 3 is not turned; the optical centre cannot be found"
        )
    # beacon turn from ref 2 to ref 3 (should be +-90 deg)
    th2 = math.atan2(bs[1][1] - y2, bs[1][0] - x2)
    th3 = math.atan2(bs[2][1] - y3, bs[2][0] - x3)
    turn = wrap_angle(th3 - th2)

    def sense(o: tuple[float, float]) -> float:
        # signed angle l2 -> l3 seen from o
        a2 = math.atan2(y2 - o[1], x2 - o[0])
        a3 = math.atan2(y3 - o[1], x3 - o[0])
        return wrap_angle(a3 - a2)

    if optical_center is None:
        o1, o2 = optical_center_candidates(ls[1], ls[2])
        ic = (0.5 * (camera.width - 1), 0.5 * (camera.height - 1))
        if candidate_rule == "nearest-centre":
            oc = o1 if math.dist(o1, ic) <= math.dist(o2, ic) else o2
        else:
            oc = o1 if sense(o1) * turn > 0 else o2
    else:
        oc = vec2(optical_center, "optical_center")
    x0, y0 = oc
    mismatch = 1.0 if sense(oc) * turn < 0 else 0.0

    # eq. 7-12 on references 1 and 2, then eq. 13-16
    c1 = _correct(*ls[0], *bs[0], x0, y0)
    c2 = _correct(*ls[1], *bs[1], x0, y0)
    dxp, dyp = c1[0] - c2[0], c1[1] - c2[1]
    if abs(dxp) < MIN_PIXEL_SEPARATION:
        raise SolveError(
            "references 1 and 2 give the same corrected pixel x: k1 (eq. 13) is undefined; "
            "take the references further apart in x"
        )
    if abs(dyp) < MIN_PIXEL_SEPARATION:
        raise SolveError(
            "references 1 and 2 give the same corrected pixel y: k2 (eq. 15) is undefined; "
            "take the references further apart in y"
        )
    (X1, Y1, Z1), (X2, Y2, Z2), (X3, Y3, Z3) = ps
    if abs(X1 - X2) < 1e-6 or abs(Y1 - Y2) < 1e-6:
        raise SolveError("reference receivers 1 and 2 must differ in both x and y")
    k1 = (X1 - X2) / dxp  # eq. 13
    B1 = X1 - k1 * c1[0]  # eq. 14
    k2 = (Y1 - Y2) / dyp  # eq. 15
    B2 = Y1 - k2 * c1[1]  # eq. 16
    H = Lz - 0.5 * (Z1 + Z2)
    if not H > 0:
        return _failed_calibration("lamp is not above the reference receivers", H)

    # rotation-invariant effective focal length: |l''1 - l''2| = f |C1 - C2| / H
    focal = H * math.hypot(dxp, dyp) / math.hypot(X1 - X2, Y1 - Y2)
    # residuals
    rot = sense(oc)
    cr, sr = math.cos(rot), math.sin(rot)
    bx, by = bs[1][0] - x0, bs[1][1] - y0
    b3p = (x0 + cr * bx - sr * by, y0 + sr * bx + cr * by)
    c3 = _correct(*ls[2], *bs[2], x0, y0)
    fx3, fy3 = k1 * c3[0] + B1, k2 * c3[1] + B2
    r2 = math.dist(oc, ls[1])
    r3 = math.dist(oc, ls[2])
    residuals = {
        "turn_angle_error_deg": math.degrees(abs(turn) - 0.5 * math.pi),
        "ref3_beacon_px": math.dist(b3p, bs[2]),
        "ref3_position_m": math.hypot(fx3 - X3, fy3 - Y3),
        "isosceles_px": abs(r2 - r3),
        "apex_angle_error_deg": math.degrees(abs(rot) - 0.5 * math.pi),
        "k_ratio": abs(k1) / abs(k2) - 1.0,
        "receiver_z_spread_m": max(Z1, Z2, Z3) - min(Z1, Z2, Z3),
        "ref2_ref3_separation_m": math.dist(ps[1], ps[2]),
        "principal_point_offset_px": math.hypot(x0 - camera.cx, y0 - camera.cy),
        "focal_eff_x_px": H / abs(k1),
        "focal_eff_y_px": H / abs(k2),
        "rotation_sense_mismatch": mismatch,
    }
    phi_b = 0.0
    if lamp.beacon_offset is not None:
        bo = beacon_offset3(lamp)
        phi_b = math.atan2(bo[1], bo[0])
    return ChenCalibration(
        optical_center=np.array([x0, y0]),
        k=np.array([k1, k2]),
        b=np.array([B1, B2]),
        vertical_distance_m=H,
        residuals=residuals,
        focal_eff_px=focal,
        principal_point_offset_px=np.array([x0 - camera.cx, y0 - camera.cy]),
        beacon_azimuth_rad=phi_b,
    )


# An imaged outline as _fix reads it: centre u, v, full major and minor axes (px), angle (rad).
# Plain floats, not an Ellipse: the covariance's differences rebuild it for every step.
Outline = tuple[float, float, float, float, float]


def _outline(e: Ellipse | None) -> Outline | None:
    if e is None:
        return None
    return float(e.center[0]), float(e.center[1]), e.major_px, e.minor_px, e.angle_rad


def _derotate_point(
    u: float, v: float, Rt: tuple[float, ...], x0: float, y0: float, f: float
) -> tuple[float, float]:
    # pixel of the same ray in a level camera with the same heading: p ~ K_O R_t K_O^-1 p
    a, b = (u - x0) / f, (v - y0) / f
    X = Rt[0] * a + Rt[1] * b + Rt[2]
    Y = Rt[3] * a + Rt[4] * b + Rt[5]
    Z = Rt[6] * a + Rt[7] * b + Rt[8]
    if not Z > 1e-9:
        raise SolveError("lamp is not above the camera's horizon after de-rotation")
    return x0 + f * X / Z, y0 + f * Y / Z


def _derotate_ellipse(
    e: Outline, Rt: np.ndarray, x0: float, y0: float, f: float
) -> tuple[float, float, float]:
    """Centre and mean full diameter of the ellipse as a level camera would see it.

    The outline's cone ``Q`` (normalised coordinates about ``O``) becomes ``R_t Q R_t^T`` for
    the level camera's rays ``x_l = R_t x_c``; noise-free it is a circle.
    """
    q00, q01, q02, q11, q12, q22 = _cone(*e, (f, f, x0, y0))
    Q = np.array([[q00, q01, q02], [q01, q11, q12], [q02, q12, q22]])
    try:
        ev = ellipse_from_conic(Rt @ Q @ Rt.T)
    except ValueError:
        raise SolveError("de-rotated lamp outline is not an ellipse") from None
    return (
        x0 + f * float(ev.center[0]),
        y0 + f * float(ev.center[1]),
        0.5 * f * (ev.major_px + ev.minor_px),
    )


def _fix(
    lu: float,
    lv: float,
    bu: float,
    bv: float,
    cal: ChenCalibration,
    L: tuple[float, float, float],
    phi_b: float,
    f: float,
    Rt: np.ndarray | None,
    ell: Outline | None,
    diameter: float | None,
    rx_height: float | None,
    scale: bool,
) -> tuple[float, float, float, float, float]:
    """The fix proper: ``(x, y, z, heading, H)``; :class:`SolveError` on failure."""
    x0, y0 = float(cal.optical_center[0]), float(cal.optical_center[1])
    d_img = None
    if Rt is not None:
        rt = tuple(Rt.ravel().tolist())
        if ell is not None:
            lu, lv, d_img = _derotate_ellipse(ell, Rt, x0, y0, f)
        else:
            lu, lv = _derotate_point(lu, lv, rt, x0, y0, f)
        bu, bv = _derotate_point(bu, bv, rt, x0, y0, f)
    elif ell is not None:
        d_img = 0.5 * (ell[2] + ell[3])
    xc, yc, theta = _correct(lu, lv, bu, bv, x0, y0)
    heading = wrap_angle(phi_b - theta)
    if not scale:
        # paper: eq. 17-18 at the calibrated vertical distance
        x = float(cal.k[0]) * xc + float(cal.b[0])
        y = float(cal.k[1]) * yc + float(cal.b[1])
        H = cal.vertical_distance_m
        return x, y, L[2] - H, heading, H
    if rx_height is not None:
        H = L[2] - rx_height
    elif d_img is not None and diameter is not None:
        if not d_img > 0:
            raise SolveError("imaged lamp diameter must be positive")
        H = f * diameter / d_img
    else:
        H = cal.vertical_distance_m
    if not H > 0:
        raise SolveError("lamp is not above the receiver")
    # C_xy = L_xy - (H / f) Rz(phi_b) (l'' - O)
    s = H / f
    cp, sp = math.cos(phi_b), math.sin(phi_b)
    dx, dy = xc - x0, yc - y0
    x = L[0] - s * (cp * dx - sp * dy)
    y = L[1] - s * (sp * dx + cp * dy)
    return x, y, L[2] - H, heading, H


def beacon_linear(
    obs: Observation,
    lamp: Lamp,
    calibration: ChenCalibration,
    *,
    camera: CameraIntrinsics | None = None,
    R_wc: ArrayLike | None = None,
    receiver_height: float | None = None,
    scale_with_height: bool = False,
    imu_derotation: bool = False,
    sigmas: InputSigmas | None = None,
) -> PoseEstimate:
    """Chen et al.'s single-lamp-with-beacon fix (eq. 7-18), paper-faithful by default.

    Parameters
    ----------
    obs : Observation
        ``center_px`` (lamp centre) and ``beacon_px`` are required; ``ellipse`` is used for the
        height when ``scale_with_height`` has no ``receiver_height``, and as the exact lamp
        centre under ``imu_derotation``.
    lamp : Lamp
        Position (its z gives the fix's z); ``beacon_offset`` gives the heading reference
        (assumed along +x when missing); ``diameter_m`` for the size-based height.
    calibration : ChenCalibration
        From :func:`calibrate_chen`.
    camera : CameraIntrinsics, optional
        Focal length fallback when the calibration has no ``focal_eff_px``.
    R_wc : array_like, optional
        IMU orientation; only its roll and pitch are used (``imu_derotation``).
    receiver_height : float, optional
        World z of the camera, metres (``scale_with_height``).
    scale_with_height, imu_derotation : bool
        The project's improvements (module docstring). Both False reproduces the paper.
    sigmas : InputSigmas, optional
        When given, the covariance is propagated (pixel noise on lamp and beacon, tilt -- the
        paper mode's level assumption --, lamp survey, receiver height).

    Returns
    -------
    PoseEstimate
        Position of the camera, heading from the beacon (``phi_b - theta``). ``mode`` is
        ``"paper"`` or ``"best"``.
    """
    mode = "best" if (scale_with_height or imu_derotation) else "paper"
    try:
        (est, fun, x0, sig), lamp_cov = _beacon_linear(
            obs,
            lamp,
            calibration,
            camera,
            R_wc,
            receiver_height,
            scale_with_height,
            imu_derotation,
            sigmas,
            mode,
        )
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e), mode)
    if fun is None or x0 is None or sig is None:
        return est
    return with_covariance(est, fun, x0, sig, lamp_cov)


def _beacon_linear(
    obs: Observation,
    lamp: Lamp,
    cal: ChenCalibration,
    camera: CameraIntrinsics | None,
    R_wc: ArrayLike | None,
    receiver_height: float | None,
    scale: bool,
    derotate: bool,
    sigmas: InputSigmas | None,
    mode: str,
) -> tuple[Solved, FloatArray | None]:
    """The fix, its flat-input solve and, apart, the covariance the lamp's survey adds."""
    if not cal.ok:
        raise SolveError(f"calibration is not usable: {cal.reason}")
    lu, lv = vec2(obs.center_px, "center_px")
    bu, bv = vec2(obs.beacon_px, "beacon_px")
    L = vec3(lamp.position, "lamp position")
    if unit3(lamp.normal, "lamp normal")[2] > -0.999:
        raise SolveError("beacon-linear needs a ceiling lamp facing straight down")
    phi_b = 0.0
    used = ["center_px", "beacon_px", "calibration"]
    flags: list[str] = []
    if lamp.beacon_offset is not None:
        bo = beacon_offset3(lamp)
        phi_b = math.atan2(bo[1], bo[0])
    if mode == "paper":
        if abs(math.sin(phi_b - cal.beacon_azimuth_rad)) > 1e-6:
            flags.append("beacon-azimuth-differs-from-calibration")
        if abs(math.sin(phi_b)) > 1e-6:
            flags.append("beacon-not-along-x")  # eq. 17-18 map each axis on its own
    f = cal.focal_eff_px
    if f is None and camera is not None:
        f = math.sqrt(camera.fx * camera.fy)
    if (scale or derotate) and f is None:
        raise SolveError("need the calibration's effective focal length or a camera profile")
    if f is not None:
        f = positive(f, "effective focal length")
    Rt = None
    R = None
    if derotate:
        R = rotation(R_wc)
        Rt = tilt_matrix(R)
        used.append("orientation.tilt")
    elif R_wc is not None:
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(np.asarray(R_wc)[2, 2])))))
        if tilt > 2.0:
            flags.append("tilt-ignored")
    ell = _outline(obs.ellipse) if (scale or derotate) else None
    if derotate and ell is not None:
        used.append("ellipse")
    diameter = lamp.diameter_m
    rxh = None
    if scale:
        if receiver_height is not None:
            rxh = float(receiver_height)
            used.append("receiver_height")
        elif ell is not None and diameter is not None:
            diameter = positive(diameter, "lamp diameter")
            if "ellipse" not in used:
                used.append("ellipse")
            used.append("diameter")
        else:
            flags.append("height-from-calibration")
        used.append("lamp_position")
    if camera is not None and abs(camera.fx - camera.fy) > 1e-3 * camera.fx:
        flags.append("non-square-pixels")

    x, y, z, heading, H = _fix(
        lu, lv, bu, bv, cal, L, phi_b, f or 1.0, Rt, ell, diameter, rxh, scale
    )
    if not all(map(math.isfinite, (x, y, z, heading))):
        raise SolveError("non-finite result")
    est = PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array([x, y, z]),
        heading_rad=heading,
        inputs_used=tuple(used),
        mode=mode,
        quality_flags=tuple(flags),
        diagnostics={"vertical_distance_m": H},
    )
    if sigmas is None:
        return (est, None, None, None), None

    # Input vector: lamp u, v, beacon u, v, tilt x, y (world-frame increments of R, or a tilt
    # of the assumed-level camera in paper mode), lamp x, y, z, receiver height,
    # ellipse u, v, major, minor, angle.
    # An input _fix does not read here keeps a zero sigma, so it is skipped rather than
    # solved for twice: the lamp pixel when the de-rotated outline gives the centre, and the
    # outline's centre and angle when only its axes (the imaged diameter) are used.
    e0 = ell
    outline_centre = derotate and e0 is not None
    x_in = [lu, lv, bu, bv, 0.0, 0.0, *L, rxh if rxh is not None else 0.0]
    # without a focal length the level assumption's pixel effect cannot be modelled
    s_in = [0.0 if outline_centre else sigmas.pixel_px] * 2 + [sigmas.pixel_px] * 2
    s_in += [sigmas.tilt_rad if f is not None else 0.0] * 2
    # The fix moves one to one with the lamp in x, y (when scaling) and z (unless a receiver
    # height ties H to the lamp's z): those survey errors add to the covariance directly.
    sl = sigmas.lamp_position_m
    lamp_cov = np.diag([sl**2 if scale else 0.0] * 2 + [sl**2 if rxh is None else 0.0])
    s_in += [0.0, 0.0, 0.0 if rxh is None else sl]
    s_in += [sigmas.receiver_height_m if rxh is not None else 0.0]
    if e0 is not None:
        x_in += list(e0)
        s_in += [sigmas.pixel_px if derotate else 0.0] * 2 + [sigmas.axis_px] * 2
        s_in += [sigmas.ellipse_angle_rad if derotate else 0.0]
    focal = f or 1.0
    x0c, y0c = float(cal.optical_center[0]), float(cal.optical_center[1])

    def fun(p: np.ndarray) -> np.ndarray:
        q = p.tolist()  # Python floats: the scalar arithmetic below is several times faster
        plu, plv, pbu, pbv = q[0], q[1], q[2], q[3]
        rt = None
        # Most differences leave the tilt at zero: the identity needs no rotation.
        d = None if q[4] == q[5] == 0.0 else rotvec_to_R((q[4], q[5], 0.0))
        if R is not None:
            rt = tilt_matrix(R if d is None else d @ R)
        elif d is not None:
            # paper mode: the camera is assumed level; a real tilt moves both pixels
            di = tuple(d.T.ravel().tolist())
            plu, plv = _derotate_point(plu, plv, di, x0c, y0c, focal)
            pbu, pbv = _derotate_point(pbu, pbv, di, x0c, y0c, focal)
        pe = None if e0 is None else (q[10], q[11], q[12], q[13], q[14])
        res = _fix(
            plu,
            plv,
            pbu,
            pbv,
            cal,
            (q[6], q[7], q[8]),
            phi_b,
            focal,
            rt,
            pe,
            diameter,
            q[9] if rxh is not None else None,
            scale,
        )
        return np.array(res[:3])

    return (est, fun, np.array(x_in), np.array(s_in)), lamp_cov
