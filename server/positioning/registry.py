"""Algorithm names, the inputs each needs, and a uniform dispatcher for the service's ``auto``.

Input vocabulary (what :func:`available_inputs` reports):

``center``          the lamp's pixel centre (``Observation.center_px``)
``ellipse``         the fitted lamp outline (``Observation.ellipse``)
``diameter``        the lamp's surveyed diameter (``Lamp.diameter_m``)
``beacon``          the beacon's pixel (``Observation.beacon_px``)
``beacon_offset``   the beacon's surveyed offset (``Lamp.beacon_offset``)
``calibration``     a usable Chen calibration for this camera and lamp
``orientation``     the IMU orientation ``R_wc``
``rss``             a photodiode reading (``Observation.rss``)
``rss_model``       the lamp's fitted RSS model (``Lamp.rss_model``)
``receiver_height`` the camera's known world z
``several_lamps``   two or more identified lamps in one frame (:func:`available_inputs_multi`)
``lamp_triangle``   three or more lamp centres / beacons in the frame, not on one line

Single-lamp algorithms run through :func:`solve` (one observation, one lamp). ``multi-lamp``
takes every identified lamp of a frame at once and runs through :func:`solve_multi`; it is only
a candidate when :func:`available_inputs_multi` reports ``several_lamps``. The order in which
a request tries them is :mod:`.policy`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .chen import beacon_linear
from .cheng import ellipse_pinhole
from .conic import conic_pose
from .fusion import fused_range
from .hou import rss_aoa
from .multi import multi_lamp
from .rotations import tilt_angle
from .types import CameraIntrinsics, ChenCalibration, InputSigmas, Lamp, Observation, PoseEstimate

SINGLE_LAMP_ALGORITHMS: frozenset[str] = frozenset(
    {"beacon-linear", "ellipse-pinhole", "rss-aoa", "conic-pose", "fused-range"}
)
MULTI_LAMP_ALGORITHMS: frozenset[str] = frozenset({"multi-lamp"})
ALGORITHMS: frozenset[str] = SINGLE_LAMP_ALGORITHMS | MULTI_LAMP_ALGORITHMS
# The project's own methods (docs/algorithms.md#paper-mode-and-best-mode): no paper mode, not
# part of a paper-mode run.
PROJECT_OWN: frozenset[str] = frozenset({"conic-pose", "fused-range", "multi-lamp"})

INPUTS: frozenset[str] = frozenset(
    {
        "center",
        "ellipse",
        "diameter",
        "beacon",
        "beacon_offset",
        "calibration",
        "orientation",
        "rss",
        "rss_model",
        "receiver_height",
        "several_lamps",
        "lamp_triangle",
    }
)


@dataclass(frozen=True)
class Requirements:
    """What an algorithm needs: all of ``required`` and at least one set of ``any_of``."""

    algorithm: str
    required: frozenset[str]
    any_of: tuple[frozenset[str], ...] = ()
    optional: frozenset[str] = field(default_factory=frozenset)
    determines_heading: str = "no"  # "beacon", "imu", "image" or "no"
    paper: str = ""
    description: str = ""


_REQ = {
    "beacon-linear": Requirements(
        "beacon-linear",
        frozenset({"center", "beacon", "calibration"}),
        optional=frozenset(
            {"beacon_offset", "orientation", "receiver_height", "ellipse", "diameter"}
        ),
        determines_heading="beacon",
        paper="Chen et al., IEEE Access 2024, eq. 7-18",
        description="linear pixel-to-world map after beacon-based rotation correction; "
        "orientation de-rotates tilt, receiver height or ellipse+diameter rescale the map",
    ),
    "ellipse-pinhole": Requirements(
        "ellipse-pinhole",
        frozenset({"ellipse", "diameter", "orientation"}),
        determines_heading="imu",
        paper="Cheng et al., Photonics 2024, eq. 8-12",
        description="distance from the mean ellipse axis, pinhole back-projection of its centre",
    ),
    "rss-aoa": Requirements(
        "rss-aoa",
        frozenset({"center", "orientation", "rss", "rss_model"}),
        determines_heading="imu",
        paper="Hou et al., IEEE Photonics J. 2016, eq. 6, 14-18",
        description="bearing from the image, distance from the photodiode's RSS",
    ),
    "conic-pose": Requirements(
        "conic-pose",
        frozenset({"ellipse", "diameter"}),
        any_of=(frozenset({"orientation"}), frozenset({"beacon", "beacon_offset"})),
        optional=frozenset({"beacon", "beacon_offset", "orientation"}),
        determines_heading="beacon",
        paper="project's own (docs/algorithms.md#conic-pose)",
        description="exact disc pose from the projected conic; IMU tilt, heading from the "
        "beacon when present (IMU yaw otherwise); 6-DoF from the beacon without an IMU",
    ),
    "fused-range": Requirements(
        "fused-range",
        frozenset({"ellipse", "diameter", "orientation", "rss", "rss_model"}),
        optional=frozenset({"beacon", "beacon_offset", "center"}),
        determines_heading="beacon",
        paper="project's own (docs/algorithms.md#fused-range); RSS model of Hou et al. eq. 6",
        description="conic-pose bearing with the size-based and the RSS-based range fused by "
        "inverse variance; the RSS is dropped when the two disagree by more than 4 sigma",
    ),
    "multi-lamp": Requirements(
        "multi-lamp",
        frozenset({"center", "several_lamps"}),
        any_of=(frozenset({"orientation"}), frozenset({"lamp_triangle"})),
        optional=frozenset(
            {"ellipse", "diameter", "beacon", "beacon_offset", "orientation", "rss", "rss_model"}
        ),
        determines_heading="image",
        paper="project's own (docs/algorithms.md#multi-lamp)",
        description="one 6-DoF pose from every lamp of the frame: weighted Levenberg-Marquardt "
        "on centres / exact outlines, beacons, RSS and the IMU prior, from a closed-form start "
        "(ray intersection with an IMU, P3P without); outlier lamps rejected; call solve_multi",
    ),
}


def requirements(name: str) -> Requirements:
    """The :class:`Requirements` of an algorithm; ``KeyError`` for an unknown name."""
    try:
        return _REQ[name]
    except KeyError:
        raise KeyError(f"unknown algorithm {name!r}; known: {sorted(ALGORITHMS)}") from None


def missing_inputs(name: str, available: frozenset[str] | set[str]) -> tuple[str, ...]:
    """Inputs ``name`` lacks given ``available`` (empty when it can run)."""
    req = requirements(name)
    miss = sorted(req.required - set(available))
    if req.any_of and not any(s <= set(available) for s in req.any_of):
        miss.append(" or ".join("+".join(sorted(s)) for s in req.any_of))
    return tuple(miss)


def available_inputs(
    obs: Observation,
    lamp: Lamp,
    *,
    calibration: ChenCalibration | None = None,
    R_wc: ArrayLike | None = None,
    receiver_height: float | None = None,
) -> frozenset[str]:
    """The input names present in these dataclasses."""
    have = set()
    if obs.center_px is not None:
        have.add("center")
    if obs.ellipse is not None:
        have.add("ellipse")
    if lamp.diameter_m is not None and lamp.diameter_m > 0:
        have.add("diameter")
    if obs.beacon_px is not None:
        have.add("beacon")
    if lamp.beacon_offset is not None:
        have.add("beacon_offset")
    if calibration is not None and calibration.ok:
        have.add("calibration")
    if R_wc is not None:
        have.add("orientation")
    if obs.rss is not None:
        have.add("rss")
    if lamp.rss_model is not None:
        have.add("rss_model")
    if receiver_height is not None:
        have.add("receiver_height")
    return frozenset(have)


def available_inputs_multi(
    pairs: Sequence[tuple[Observation, Lamp]],
    *,
    R_wc: ArrayLike | None = None,
) -> frozenset[str]:
    """Inputs of a whole frame: the union over its lamps, plus ``several_lamps`` (two or more)
    and ``lamp_triangle`` (three or more centres and beacons not on one line).

    ``center`` is reported only when every lamp has a centre or an ellipse.
    """
    have: set[str] = set()
    points = []
    all_centres = True
    for obs, lamp in pairs:
        one = available_inputs(obs, lamp, R_wc=R_wc)
        have |= one - {"center"}
        if obs.center_px is None and obs.ellipse is None:
            all_centres = False
        else:
            points.append(np.asarray(lamp.position, dtype=float).reshape(3))
        if "beacon" in one and "beacon_offset" in one:
            b = np.asarray(lamp.beacon_offset, dtype=float).reshape(-1)
            b = np.array([b[0], b[1], 0.0]) if b.size == 2 else b
            points.append(np.asarray(lamp.position, dtype=float).reshape(3) + b)
    if pairs and all_centres:
        have.add("center")
    if len(pairs) >= 2:
        have.add("several_lamps")
    if len(points) >= 3:
        X = np.array(points)
        if np.isfinite(X).all():
            sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
            if sv[1] > 1e-3 * sv[0]:
                have.add("lamp_triangle")
    return frozenset(have)


def solve(
    name: str,
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    *,
    R_wc: ArrayLike | None = None,
    calibration: ChenCalibration | None = None,
    receiver_height: float | None = None,
    sigmas: InputSigmas | None = None,
    mode: str = "best",
    scale_with_height: bool | None = None,
    imu_derotation: bool | None = None,
) -> PoseEstimate:
    """Run algorithm ``name`` with whatever applies of the given inputs.

    ``mode="paper"`` runs the paper-faithful variant; ``"best"`` (default) switches on the
    project's improvements where the method has them (beacon-linear: height scaling, and IMU
    de-rotation when ``R_wc`` is given; rss-aoa: exact photodiode offset). ellipse-pinhole is
    paper-only, conic-pose and fused-range best-only; ``multi-lamp`` needs
    :func:`solve_multi` (this returns an ``insufficient inputs`` failure for it).
    ``scale_with_height`` and ``imu_derotation`` override the mode's choice for beacon-linear,
    one improvement at a time. Missing inputs give a failed estimate whose reason starts with
    ``insufficient inputs``; a geometry the method cannot handle one whose reason starts with
    ``degenerate geometry`` (never an exception).
    """
    if name not in ALGORITHMS:
        return PoseEstimate.failure(name, f"unknown algorithm {name!r}", mode)
    if mode not in ("paper", "best"):
        return PoseEstimate.failure(name, f"unknown mode {mode!r}", mode)
    if name in MULTI_LAMP_ALGORITHMS:
        return PoseEstimate.failure(
            name,
            "insufficient inputs: several_lamps (multi-lamp solves all lamps of a frame at "
            "once: call solve_multi)",
            mode,
        )
    have = available_inputs(
        obs, lamp, calibration=calibration, R_wc=R_wc, receiver_height=receiver_height
    )
    miss = missing_inputs(name, have)
    if miss:
        return PoseEstimate.failure(name, f"insufficient inputs: {', '.join(miss)}", mode)
    try:
        return _run(
            name,
            obs,
            lamp,
            camera,
            R_wc,
            calibration,
            receiver_height,
            sigmas,
            mode,
            scale_with_height,
            imu_derotation,
        )
    except DEGENERATE as exc:
        return degenerate(name, exc, mode)


# What a solver meets at a degenerate geometry the input checks let through (an outline a
# 1e-100 px wide, a lamp exactly edge-on, a tilt of exactly 90 degrees): a failed estimate,
# like any other input the method cannot use, rather than an error of the service.
DEGENERATE = (ArithmeticError, ValueError, np.linalg.LinAlgError)


def degenerate(name: str, exc: Exception, mode: str) -> PoseEstimate:
    """The failed estimate of a solver stopped by ``exc`` (one of :data:`DEGENERATE`)."""
    return PoseEstimate.failure(name, f"degenerate geometry ({type(exc).__name__}: {exc})", mode)


def _run(
    name: str,
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    calibration: ChenCalibration | None,
    receiver_height: float | None,
    sigmas: InputSigmas | None,
    mode: str,
    scale_with_height: bool | None,
    imu_derotation: bool | None,
) -> PoseEstimate:
    best = mode == "best"
    if name == "beacon-linear":
        assert calibration is not None
        scale = best if scale_with_height is None else scale_with_height
        if imu_derotation is None:
            # De-rotating by a tilt not much above the IMU's own noise adds more error than it
            # removes (a phone held level within 0.2 deg, an IMU good to 0.5 deg; measured on
            # chen2024: always de-rotating doubles the mean error). In best mode, only
            # de-rotate a tilt the IMU clearly measures: above 3 sigma.
            tilt_sigma = (sigmas or InputSigmas()).tilt_rad
            derotate = best and R_wc is not None and tilt_angle(R_wc) > 3.0 * tilt_sigma
        else:
            derotate = imu_derotation
        return beacon_linear(
            obs,
            lamp,
            calibration,
            camera=camera,
            R_wc=R_wc,
            receiver_height=receiver_height if scale else None,
            scale_with_height=scale,
            imu_derotation=derotate and R_wc is not None,
            sigmas=sigmas,
        )
    if name == "ellipse-pinhole":
        return ellipse_pinhole(obs, lamp, camera, R_wc, sigmas=sigmas)
    if name == "rss-aoa":
        return rss_aoa(obs, lamp, camera, R_wc, mode=mode, sigmas=sigmas)
    if name == "fused-range":
        return fused_range(obs, lamp, camera, R_wc, sigmas=sigmas)
    return conic_pose(obs, lamp, camera, R_wc, sigmas=sigmas)


def solve_multi(
    pairs: Sequence[tuple[Observation, Lamp]],
    camera: CameraIntrinsics,
    *,
    R_wc: ArrayLike | None = None,
    sigmas: InputSigmas | None = None,
    mode: str = "best",
    reject_outliers: bool = True,
    use_rss: bool = True,
) -> PoseEstimate:
    """Run ``multi-lamp`` on every identified lamp of one frame.

    ``pairs`` are ``(Observation, Lamp)`` for each lamp, in any order (diagnostics name them by
    their index). Like conic-pose, multi-lamp is the project's own method and has no paper
    variant: ``mode`` is validated and otherwise ignored (a paper-mode caller should skip
    :data:`PROJECT_OWN`). Missing inputs give a failed estimate whose reason starts with
    ``insufficient inputs``. See :func:`.multi.multi_lamp` for the rest.
    """
    name = "multi-lamp"
    if mode not in ("paper", "best"):
        return PoseEstimate.failure(name, f"unknown mode {mode!r}", mode)
    pairs = list(pairs)
    miss = missing_inputs(name, available_inputs_multi(pairs, R_wc=R_wc))
    if miss:
        return PoseEstimate.failure(name, f"insufficient inputs: {', '.join(miss)}", "best")
    try:
        return multi_lamp(
            pairs,
            camera,
            R_wc,
            sigmas=sigmas,
            reject_outliers=reject_outliers,
            use_rss=use_rss,
        )
    except DEGENERATE as exc:
        return degenerate(name, exc, "best")
