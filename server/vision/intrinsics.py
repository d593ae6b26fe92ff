"""Camera intrinsics from views of a planar calibration board (OpenCV's Zhang calibration).

A *chessboard* is named by its inner corners (``columns`` x ``rows``) and its square size; a
*ChArUco* board by its squares (``columns`` x ``rows``), square and marker sizes and the ArUco
dictionary, and may be seen partly. Detection runs on a copy reduced to at most
``DETECT_MAX_SIDE`` pixels (cheap on 12 MP frames; OpenCV's sector-based detector) and the
corners are then refined at full resolution (``cornerSubPix``).

A calibration is only as good as its views, so :func:`calibrate_intrinsics` refuses (``ok`` is
false, ``reasons`` says why) when:

* fewer than ``min_views`` images show the board;
* the boards together cover too little of the image (the union of the boards' outlines,
  ``coverage``): the distortion and principal point are then extrapolated;
* the board is never tilted enough (``max_tilt_deg``): fronto-parallel views cannot separate
  the focal length from the board's distance (Zhang's degenerate case);
* every tilted view leans the same way (``tilt_direction_spread_deg``): one focal length is
  then poorly determined;
* the RMS reprojection error exceeds ``max_rms_px`` (a wrong board size is the usual cause).

OpenCV only; no web or database imports.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

__all__ = [
    "DETECT_MAX_SIDE",
    "BoardSpec",
    "IntrinsicsResult",
    "Requirements",
    "ViewReport",
    "calibrate_from_detections",
    "calibrate_intrinsics",
    "detect_board",
]

DETECT_MAX_SIDE = 1280
# Tilt above which a view counts as tilted when judging the variety of tilt directions.
_TILTED_DEG = 10.0
_COVERAGE_GRID = 256  # the coverage mask's long side, pixels

Pattern = Literal["chessboard", "charuco"]


@dataclass(frozen=True)
class BoardSpec:
    """The calibration target (module docstring)."""

    pattern: Pattern
    columns: int
    rows: int
    square_size_m: float
    marker_size_m: float | None = None
    dictionary: str = "DICT_5X5_100"

    def object_corners(self) -> np.ndarray:
        """Chessboard inner corners in the board plane, metres, OpenCV's order."""
        grid = np.mgrid[0 : self.columns, 0 : self.rows].T.reshape(-1, 2)
        obj = np.zeros((self.columns * self.rows, 3), np.float32)
        obj[:, :2] = grid * self.square_size_m
        return obj

    def charuco_board(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            (self.columns, self.rows),
            self.square_size_m,
            float(self.marker_size_m or 0.7 * self.square_size_m),
            dictionary,
        )


@dataclass(frozen=True)
class Requirements:
    """What a set of views must offer before a calibration is accepted."""

    min_views: int = 5
    min_coverage: float = 0.3
    min_max_tilt_deg: float = 15.0
    min_tilt_direction_spread_deg: float = 30.0
    max_rms_px: float = 2.0


@dataclass(frozen=True)
class ViewReport:
    index: int
    found: bool
    corners: int = 0
    rms_px: float | None = None
    tilt_deg: float | None = None
    tilt_direction_deg: float | None = None
    reason: str | None = None


@dataclass(frozen=True)
class IntrinsicsResult:
    ok: bool
    image_size: tuple[int, int]
    views: tuple[ViewReport, ...]
    reasons: tuple[str, ...] = ()
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    distortion: tuple[float, ...] = ()
    rms_px: float | None = None
    coverage: float = 0.0
    max_tilt_deg: float | None = None
    tilt_direction_spread_deg: float | None = None
    stddev: dict[str, float] = field(default_factory=dict)

    @property
    def views_used(self) -> int:
        return sum(1 for v in self.views if v.found)


def _reduced(grey: np.ndarray) -> tuple[np.ndarray, float]:
    h, w = grey.shape[:2]
    scale = min(1.0, DETECT_MAX_SIDE / max(h, w))
    if scale >= 1.0:
        return grey, 1.0
    small = cv2.resize(grey, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    return small, scale


def _refine(grey: np.ndarray, corners: np.ndarray, spacing_px: float) -> np.ndarray:
    half = int(max(2, min(15, round(0.25 * spacing_px))))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 60, 1e-4)
    pts = corners.reshape(-1, 1, 2).astype(np.float32)
    return cv2.cornerSubPix(grey, pts, (half, half), (-1, -1), criteria).reshape(-1, 2)


def detect_board(grey: np.ndarray, spec: BoardSpec) -> tuple[np.ndarray, np.ndarray] | None:
    """``(object points (N, 3), image points (N, 2))`` of the board in ``grey``, or None."""
    if spec.pattern == "charuco":
        return _detect_charuco(grey, spec)
    small, scale = _reduced(grey)
    # The sector-based detector: robust to blur and distortion, and it gives up quickly
    # (0.2-0.4 s on a reduced frame) where the classic quad detector takes seconds.
    found, corners = cv2.findChessboardCornersSB(
        small, (spec.columns, spec.rows), flags=cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found or corners is None:
        return None
    pts = corners.reshape(-1, 2).astype(np.float64)
    if scale != 1.0:
        # Pixel centres: full = (small + 0.5) / scale - 0.5.
        pts = (pts + 0.5) / scale - 0.5
    grid = pts.reshape(spec.rows, spec.columns, 2)
    steps = np.concatenate(
        [
            np.linalg.norm(np.diff(grid, axis=1), axis=2).ravel(),
            np.linalg.norm(np.diff(grid, axis=0), axis=2).ravel(),
        ]
    )
    refined = _refine(grey, pts, float(steps.min()) if steps.size else 8.0)
    return spec.object_corners(), refined.astype(np.float64)


def _detect_charuco(grey: np.ndarray, spec: BoardSpec) -> tuple[np.ndarray, np.ndarray] | None:
    board = spec.charuco_board()
    small, scale = _reduced(grey)
    detector = cv2.aruco.CharucoDetector(board)
    corners, ids, _, _ = detector.detectBoard(small)
    if corners is None or ids is None or len(ids) < 6:
        return None
    pts = corners.reshape(-1, 2).astype(np.float64)
    if scale != 1.0:
        pts = (pts + 0.5) / scale - 0.5
    spacing = min(grey.shape) / (2.0 * max(spec.columns, spec.rows))
    if len(pts) > 1:
        d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
        d[d == 0] = np.inf
        spacing = float(np.min(d))
    refined = _refine(grey, pts, spacing)
    obj = np.asarray(board.getChessboardCorners(), dtype=np.float64)[ids.ravel().astype(np.intp)]
    # Corners on one line cannot give a homography.
    centred = obj[:, :2] - obj[:, :2].mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] < 1e-9:
        return None
    return obj, refined


def _coverage(image_size: tuple[int, int], views: Sequence[np.ndarray]) -> float:
    w, h = image_size
    scale = _COVERAGE_GRID / max(w, h)
    mask = np.zeros((max(1, round(h * scale)), max(1, round(w * scale))), np.uint8)
    for pts in views:
        hull = cv2.convexHull((pts * scale).astype(np.float32)).astype(np.int32)
        cv2.fillConvexPoly(mask, hull, 1)
    return float(mask.mean())


_DISTORTION_FLAGS = {
    0: cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    4: cv2.CALIB_FIX_K3,
    5: 0,
    8: cv2.CALIB_RATIONAL_MODEL,
}


def calibrate_intrinsics(
    images: Sequence[np.ndarray],
    spec: BoardSpec,
    *,
    distortion_coefficients: int = 5,
    fix_aspect_ratio: bool = False,
    requirements: Requirements | None = None,
) -> IntrinsicsResult:
    """Detect the board in grey views of one size, then :func:`calibrate_from_detections`."""
    if not images:
        raise ValueError("no images")
    h, w = images[0].shape[:2]
    if any(img.shape[:2] != (h, w) for img in images):
        raise ValueError("all images must have the same size")
    return calibrate_from_detections(
        [detect_board(img, spec) for img in images],
        (int(w), int(h)),
        distortion_coefficients=distortion_coefficients,
        fix_aspect_ratio=fix_aspect_ratio,
        requirements=requirements,
    )


def calibrate_from_detections(
    detections: Sequence[tuple[np.ndarray, np.ndarray] | None],
    image_size: tuple[int, int],
    *,
    distortion_coefficients: int = 5,
    fix_aspect_ratio: bool = False,
    requirements: Requirements | None = None,
) -> IntrinsicsResult:
    """Calibrate from per-view :func:`detect_board` results (None: board not found), so a
    caller can decode, detect and drop one large frame at a time.

    ``image_size`` is ``(width, height)``; ``distortion_coefficients`` is 0 (pinhole),
    4 (k1 k2 p1 p2), 5 (+ k3) or 8 (rational). Refusals: module docstring.
    """
    req = requirements or Requirements()
    if distortion_coefficients not in _DISTORTION_FLAGS:
        raise ValueError("distortion_coefficients must be 0, 4, 5 or 8")
    w, h = image_size
    size = (int(w), int(h))
    reports: list[ViewReport] = []
    obj_pts: list[np.ndarray] = []
    img_pts: list[np.ndarray] = []
    used: list[int] = []
    for i, found in enumerate(detections):
        if found is None:
            reports.append(ViewReport(i, False, reason="board not found"))
            continue
        obj, pts = found
        reports.append(ViewReport(i, True, corners=len(pts)))
        obj_pts.append(obj.astype(np.float32))
        img_pts.append(pts.astype(np.float32))
        used.append(i)

    coverage = _coverage(size, img_pts) if img_pts else 0.0
    reasons: list[str] = []
    if len(used) < req.min_views:
        reasons.append(
            f"only {len(used)} of {len(detections)} images show the board; at least "
            f"{req.min_views} are needed"
        )
    if coverage < req.min_coverage:
        reasons.append(
            f"the boards cover {100 * coverage:.0f} % of the image; at least "
            f"{100 * req.min_coverage:.0f} % is needed: move the board into the corners and "
            "along the edges of the frame"
        )
    if len(used) < max(3, req.min_views):
        return IntrinsicsResult(False, size, tuple(reports), tuple(reasons), coverage=coverage)

    flags = _DISTORTION_FLAGS[distortion_coefficients]
    if fix_aspect_ratio:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    K0 = np.array([[max(w, h), 0, (w - 1) / 2], [0, max(w, h), (h - 1) / 2], [0, 0, 1]], float)
    try:
        rms, K, dist, rvecs, _tvecs, std_in, _, per_view = cv2.calibrateCameraExtended(
            obj_pts,
            img_pts,
            size,
            K0,
            None,  # type: ignore[call-overload]  # OpenCV allocates the coefficients
            flags=flags,
            criteria=criteria,
        )
    except cv2.error as exc:
        reasons.append(f"the calibration did not converge ({str(exc).strip().splitlines()[-1]})")
        return IntrinsicsResult(False, size, tuple(reports), tuple(reasons), coverage=coverage)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(dist)) and math.isfinite(rms)):
        reasons.append("the calibration did not converge (non-finite result)")
        return IntrinsicsResult(False, size, tuple(reports), tuple(reasons), coverage=coverage)

    tilts: list[tuple[float, float]] = []
    for k, i in enumerate(used):
        R, _ = cv2.Rodrigues(rvecs[k])
        n = R[:, 2]
        tilt = math.degrees(math.acos(min(1.0, abs(float(n[2])))))
        direction = math.degrees(math.atan2(float(n[1]), float(n[0]))) % 180.0
        tilts.append((tilt, direction))
        reports[i] = ViewReport(
            i,
            True,
            corners=len(img_pts[k]),
            rms_px=float(np.ravel(per_view)[k]),
            tilt_deg=tilt,
            tilt_direction_deg=direction if tilt >= _TILTED_DEG else None,
        )
    max_tilt = max(t for t, _ in tilts)
    tilted = [d for t, d in tilts if t >= _TILTED_DEG]
    spread = 0.0
    for a in tilted:
        for b in tilted:
            diff = abs(a - b) % 180.0
            spread = max(spread, min(diff, 180.0 - diff))
    if max_tilt < req.min_max_tilt_deg:
        reasons.append(
            f"the board is tilted at most {max_tilt:.0f} degrees; at least "
            f"{req.min_max_tilt_deg:.0f} is needed (tilt it towards and away from the camera)"
        )
    elif spread < req.min_tilt_direction_spread_deg:
        reasons.append(
            f"every tilted view leans the same way (directions within {spread:.0f} degrees); "
            f"tilt the board about a second axis too (at least "
            f"{req.min_tilt_direction_spread_deg:.0f} degrees apart)"
        )
    if rms > req.max_rms_px:
        reasons.append(
            f"the RMS reprojection error is {rms:.2f} px (limit {req.max_rms_px:g} px): check "
            "the board's size and square size, and drop blurred views"
        )
    n_coef = distortion_coefficients
    coeffs = tuple(float(c) for c in np.ravel(dist)[:n_coef]) if n_coef else ()
    std = np.ravel(std_in)
    return IntrinsicsResult(
        ok=not reasons,
        image_size=size,
        views=tuple(reports),
        reasons=tuple(reasons),
        fx=float(K[0, 0]),
        fy=float(K[1, 1]),
        cx=float(K[0, 2]),
        cy=float(K[1, 2]),
        distortion=coeffs,
        rms_px=float(rms),
        coverage=coverage,
        max_tilt_deg=max_tilt,
        tilt_direction_spread_deg=spread,
        stddev={name: float(v) for name, v in zip(("fx", "fy", "cx", "cy"), std[:4], strict=True)},
    )
