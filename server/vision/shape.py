"""Lamp outline inside one ROI: gap closing, outer contour, sub-pixel ellipse, beacon
(docs/algorithms.md#lamp-shape-and-beacon; Cheng et al. 2024 section 3.2, Chen et al. 2024:
docs/algorithms.md#papers).

All work happens on a small *oriented* copy of the ROI, ``a``, in which the stripes run along
rows (the rolling axis is vertical); the pipeline transposes column-striped ROIs and maps the
results back. Steps per ROI:

1. levels: background (low percentile of the ROI) and bright reference (high percentile);
   a mask at ``background + seg_frac * (bright - background)``;
2. compact blobs of that mask that may be the constantly lit **beacon** are held out;
3. the dark stripes are closed with a vertical line kernel whose length is the longest dark gap
   measured in the mask itself (or the caller's ``max_gap_px``) -- only along the rolling axis,
   so the outline does not grow sideways;
4. each outer contour is a lamp candidate, filled (dark LED gaps inside a real lamp do not
   matter); an outer contour with another blob inside one of its holes is a halo ring or a
   double contour and is dropped as ``"nested"`` (``RETR_CCOMP`` gives the holes);
5. **sub-pixel edges**: in every row whose stripe is *on* (mean level >= 60 % of the lamp's), the
   left and right crossings of half that row's own plateau (``bg + 0.5 (plateau - bg)``) are
   interpolated linearly. Using the row's own level makes the crossing independent of the
   stripe brightness, and horizontal crossings are never stripe edges (stripes run along rows);
   the top and bottom of a lamp that end in a dark stripe are simply not used;
6. a robust direct least-squares ellipse (:mod:`.ellipse`) on those points.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from scipy import ndimage

from ._util import quantiles
from .ellipse import EllipseFit, fit_ellipse

__all__ = ["LampShape", "RoiLevels", "roi_levels", "segment_roi"]


@dataclass(frozen=True)
class RoiLevels:
    background: float
    bright: float
    threshold: float


@dataclass(frozen=True, eq=False)
class LampShape:
    """One lamp candidate in oriented ROI coordinates (``x`` along rows, ``y`` down rows).

    Attributes
    ----------
    ellipse : EllipseFit or None
        Sub-pixel outline fit (local coordinates of ``a``).
    bbox : tuple of int
        ``(x0, y0, x1, y1)`` half-open bounds of the closed component in ``a``.
    area_px : int
        Pixels of the closed component.
    on_level : float
        Robust bright level of the lamp (median of its bright rows' plateaus).
    peak_level : float
        99th percentile of the lamp's raw pixels.
    background : float
    beacon : tuple of float or None
        Beacon centroid ``(x, y)`` in local coordinates, intensity-weighted.
    beacon_diameter_px : float or None
    beacon_rows : tuple of int or None
        Rows ``[y0, y1)`` the beacon spans (for the constantly-lit check by the signal stage).
    touches : tuple of str
        ROI sides the component touches: subset of ``("left", "right", "top", "bottom")``.
    flags : tuple of str
    mask : numpy.ndarray
        Filled outer contour of the closed blob (``uint8``, the shape of ``bbox``).
    """

    ellipse: EllipseFit | None
    bbox: tuple[int, int, int, int]
    area_px: int
    on_level: float
    peak_level: float
    background: float
    beacon: tuple[float, float] | None = None
    beacon_diameter_px: float | None = None
    beacon_rows: tuple[int, int] | None = None
    touches: tuple[str, ...] = ()
    flags: tuple[str, ...] = ()
    mask: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.uint8), repr=False)


def roi_levels(a: np.ndarray, *, seg_frac: float = 0.2, min_contrast: float = 12.0) -> RoiLevels:
    """Background, bright reference and segmentation threshold of an ROI (uint8)."""
    # A 1-in-4 subsample gives the same percentiles at a quarter of the cost.
    sub = a[::2, ::2] if a.size > 40_000 else a
    hist = cv2.calcHist([sub], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / max(1.0, hist.sum())
    background = float(np.searchsorted(cdf, 0.25))
    bright = float(np.searchsorted(cdf, 0.995))
    thr = background + max(seg_frac * (bright - background), min_contrast / 2.0)
    return RoiLevels(background, bright, thr)


def _runs(b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts, lengths and values of the runs of a 1-D boolean array."""
    if b.size == 0:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool)
    change = np.flatnonzero(np.diff(b.astype(np.int8))) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [b.size]]))
    return starts, lengths, b[starts]


def _longest_gap(mask: np.ndarray) -> int:
    """Longest dark run between bright runs along the rows of the mask's busiest columns."""
    col_fill = cv2.reduce(mask, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()
    if col_fill.max() == 0:
        return 0
    cols = np.flatnonzero(col_fill >= 0.6 * col_fill.max())
    # The band of busy columns (a slice: no gather), lit rows = any pixel set in the band.
    band = mask[:, int(cols[0]) : int(cols[-1]) + 1]
    rows_lit = cv2.reduce(band, 1, cv2.REDUCE_MAX).ravel() > 0
    starts, lengths, vals = _runs(rows_lit)
    if vals.size < 3:
        return 0
    interior = ~vals[1:-1]
    gaps = lengths[1:-1][interior]
    lit_starts, lit_lengths = starts[vals], lengths[vals]
    extent = int(lit_starts[-1] + lit_lengths[-1] - lit_starts[0])
    # Cap: a gap longer than ~40 % of the lit extent separates two lamps, not two stripes.
    gaps = gaps[gaps <= max(3, 0.4 * extent)]
    return int(gaps.max()) if gaps.size else 0


@dataclass(frozen=True, eq=False)
class _Blob:
    """A raw (unclosed) bright blob: its outer contour and bounding box."""

    contour: np.ndarray
    x: int
    y: int
    w: int
    h: int
    area: float


def _beacon_candidates(blobs: list[_Blob], total_area: int, min_area: int) -> list[_Blob]:
    """Compact, small raw blobs (a round, constantly lit beacon looks like this)."""
    out = []
    for b in blobs:
        if b.area < max(min_area // 4, 6) or b.area > 0.12 * total_area:
            continue
        if b.h < 4 or b.w < 4 or not 0.6 <= b.h / b.w <= 1.67:
            continue
        if b.area < 0.55 * (np.pi / 4.0) * b.w * b.h:
            continue
        out.append(b)
    return out


def _edge_points(
    a: np.ndarray,
    comp: np.ndarray,
    background: float,
    *,
    gap: int = 0,
    on_frac: float = 0.6,
    search: int = 4,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Sub-pixel left/right half-level crossings on the bright rows of one component.

    A row is used when its plateau (mean of the inner half of its segment) is at least
    ``on_frac`` of the brightest plateau within about one stripe period (``2 gap + 3`` rows):
    a local test, because real lamps are brighter in the middle than at the rim. On each used
    row the crossing of ``bg + 0.5 (plateau - bg)`` is searched from ``search`` px outside the
    mask boundary inward to the row's middle; the first upward crossing is interpolated.

    Returns the x and y of the points and the lamp's on level.
    """
    _h, w = comp.shape
    rows = np.flatnonzero(comp.any(axis=1))
    if rows.size == 0:
        return np.zeros(0), np.zeros(0), 0.0
    sub = comp[rows] > 0
    left = sub.argmax(axis=1)
    right = w - 1 - sub[:, ::-1].argmax(axis=1)
    width = right - left + 1
    # Row plateau: mean of the inner half of the row's segment (integral image: no loop).
    ii = cv2.integral(a)
    lo = left + width // 4
    hi = np.maximum(lo, right - width // 4) + 1
    total = (ii[rows + 1, hi] - ii[rows + 1, lo]) - (ii[rows, hi] - ii[rows, lo])
    plateau = total / (hi - lo)
    good = width >= 4
    if not good.any():
        return np.zeros(0), np.zeros(0), 0.0
    upper = plateau[good]
    on_level = quantiles(upper[upper >= quantiles(upper, (0.5,))[0]], (0.5,))[0]
    local = ndimage.maximum_filter1d(np.where(good, plateau, 0.0), 2 * gap + 3, mode="nearest")
    use = good & (plateau - background >= on_frac * (local - background))
    use &= plateau - background >= 0.15 * (on_level - background)
    if not use.any():
        return np.zeros(0), np.zeros(0), on_level
    rows, left, right, plateau = rows[use], left[use], right[use], plateau[use]
    half = background + 0.5 * (plateau - background)
    mid = (left + right) // 2
    xs_out, ys_out = [], []
    for anchor, step in ((left, 1), (right, -1)):
        # A short window first (sharp edges sit within a few px of the mask boundary); only
        # rows without a crossing there (soft real-lamp edges) get the scan to the middle.
        x, r = _first_crossings(a, rows, anchor, step, mid, half, search, search + 16)
        missing = np.setdiff1d(np.arange(rows.size), r, assume_unique=True)
        if missing.size:
            span = int(np.abs(mid[missing] - anchor[missing]).max()) + search + 1
            x2, r2 = _first_crossings(
                a, rows[missing], anchor[missing], step, mid[missing], half[missing], search, span
            )
            x, r = np.concatenate([x, x2]), np.concatenate([r, missing[r2]])
        xs_out.append(x)
        ys_out.append(rows[r].astype(np.float64))
    return np.concatenate(xs_out), np.concatenate(ys_out), on_level


def _first_crossings(
    a: np.ndarray,
    rows: np.ndarray,
    anchor: np.ndarray,
    step: int,
    mid: np.ndarray,
    half: np.ndarray,
    search: int,
    span: int,
) -> tuple[np.ndarray, np.ndarray]:
    """First upward crossing of ``half`` scanning from ``anchor - step*search`` inward.

    Returns the interpolated x and the indices (into ``rows``) of the rows that have one.
    """
    w = a.shape[1]
    idx = (anchor - step * search)[:, None] + step * np.arange(span)[None, :]
    valid = (idx >= 0) & (idx < w) & ((idx - mid[:, None]) * step <= 0)
    vals = a[rows[:, None], np.clip(idx, 0, w - 1)].astype(np.float64)
    above = vals >= half[:, None]
    trans = above[:, 1:] & ~above[:, :-1] & valid[:, 1:] & valid[:, :-1]
    r = np.flatnonzero(trans.any(axis=1))
    b = trans[r].argmax(axis=1)
    v0, v1 = vals[r, b], vals[r, b + 1]
    frac = (half[r] - v0) / np.maximum(v1 - v0, 1e-9)
    i0 = idx[r, b]
    x = i0 + step * frac
    # A crossing touching the ROI border may be a cut: not an outline point.
    inside = (np.minimum(i0, i0 + step) > 0) & (np.maximum(i0, i0 + step) < w - 1)
    return x[inside], r[inside]


def segment_roi(
    a: np.ndarray,
    *,
    max_gap_px: int | None = None,
    min_area: int = 40,
    seg_frac: float = 0.2,
) -> tuple[list[LampShape], RoiLevels, list[tuple[tuple[int, int, int, int], str]]]:
    """Find the lamps in one oriented ROI (stripes along rows).

    Parameters
    ----------
    a : (h, w) uint8 array
        The ROI, oriented so that the rolling axis is vertical.
    max_gap_px : int, optional
        Longest dark gap between bright stripes of one lamp, in rows (from the registered
        signals and the row time); by default measured in the ROI.
    min_area : int
        Closed blobs smaller than this are noise and are dropped without a record.
    seg_frac : float
        Segmentation threshold as a fraction of the ROI's bright-minus-background contrast.

    Returns
    -------
    shapes : list of LampShape
    levels : RoiLevels
    rejected : list of (bbox, reason)
        Blobs of lamp size that were not kept (``"nested"``).
    """
    levels = roi_levels(a, seg_frac=seg_frac)
    rejected: list[tuple[tuple[int, int, int, int], str]] = []
    if levels.bright - levels.background < 12.0:
        return [], levels, rejected
    _, raw = cv2.threshold(a, levels.threshold, 1, cv2.THRESH_BINARY)
    total = cv2.countNonZero(raw)
    if total < min_area:
        return [], levels, rejected
    # Contours, not connectedComponentsWithStats: ~10x cheaper on these masks.
    raw_contours, _ = cv2.findContours(raw, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    blobs = []
    for c in raw_contours:
        x, y, w, h = cv2.boundingRect(c)
        # contourArea of the pixel-centre polygon misses about half the boundary pixels.
        blobs.append(_Blob(c, x, y, w, h, cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) + 1))
    beacons = _beacon_candidates(blobs, total, min_area)
    core = raw
    if beacons:
        core = raw.copy()
        cv2.drawContours(core, [b.contour for b in beacons], -1, 0, thickness=-1)
    gap = _longest_gap(core) if max_gap_px is None else int(max_gap_px)
    if gap > 0:
        kernel = np.ones((gap + 2, 1), np.uint8)
        closed = cv2.morphologyEx(core, cv2.MORPH_CLOSE, kernel)
    else:
        closed = core
    # Outer contours with their holes (two-level hierarchy): a blob inside the hole of
    # another blob is a lamp inside a halo ring or a double contour.
    contours, hier = cv2.findContours(closed, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hier is None:
        return [], levels, rejected
    hier = hier[0]
    tops = [i for i in range(len(contours)) if hier[i][3] < 0]
    boxes = {i: cv2.boundingRect(contours[i]) for i in tops}
    areas = {i: cv2.contourArea(contours[i]) for i in tops}
    tops = [i for i in tops if areas[i] + 0.5 * cv2.arcLength(contours[i], True) >= min_area]
    shapes: list[LampShape] = []
    h_a, w_a = a.shape
    for i in tops:
        x, y, w, h = boxes[i]
        nested = False
        child = hier[i][2]
        while child >= 0 and not nested:
            for j in tops:
                if j == i:
                    continue
                xj, yj, wj, hj = boxes[j]
                pt = (xj + wj / 2.0, yj + hj / 2.0)
                if cv2.pointPolygonTest(contours[child], pt, False) > 0:
                    nested = True
                    break
            child = hier[child][0]
        if nested:
            rejected.append(((x, y, x + w, y + h), "nested"))
            continue
        # The lamp blob: its outer contour filled (holes such as dark LED gaps included).
        comp = np.zeros((h, w), np.uint8)
        cv2.drawContours(comp, contours, i, 1, thickness=-1, offset=(-x, -y))
        crop = a[y : y + h, x : x + w]
        xs, ys, on_level = _edge_points(crop, comp, levels.background, gap=gap)
        ell = fit_ellipse(xs, ys) if xs.size >= 6 else None
        flags: list[str] = []
        if ell is not None:
            ell = ell.shifted(x, y)
            # An ellipse much larger than its blob means the points did not constrain it.
            if ell.major_px > 3.0 * max(w, h) + 10 or ell.minor_px < 0.2 * min(w, h):
                ell = None
        if ell is None:
            flags.append("no-ellipse")
        elif ell.rms_px > max(1.0, 0.04 * ell.minor_px):
            flags.append("irregular-outline")
        touches = tuple(
            side
            for side, hit in (
                ("left", x == 0),
                ("top", y == 0),
                ("right", x + w == w_a),
                ("bottom", y + h == h_a),
            )
            if hit
        )
        # 99th percentile of the lamp's pixels from a masked histogram (no gather).
        hist = cv2.calcHist([crop], [0], comp, [256], [0, 256]).ravel()
        n_in = float(hist.sum())
        peak = float(np.searchsorted(np.cumsum(hist), 0.99 * n_in)) if n_in else 0.0
        shapes.append(
            LampShape(
                ell,
                (x, y, x + w, y + h),
                int(cv2.countNonZero(comp)),
                on_level,
                peak,
                levels.background,
                touches=touches,
                flags=tuple(flags),
                mask=comp,
            )
        )
    # Beacons: held-out compact blobs outside a lamp ellipse and near its rim.
    if beacons and shapes:
        shapes = _attach_beacons(a, raw, shapes, beacons, levels)
    return shapes, levels, rejected


def _attach_beacons(
    a: np.ndarray,
    raw: np.ndarray,
    shapes: list[LampShape],
    beacons: list[_Blob],
    levels: RoiLevels,
) -> list[LampShape]:
    """Give each lamp the largest candidate outside its ellipse, within one radius of its rim
    and not touching the ROI border (the constantly-lit check needs the signal and is done by
    the pipeline)."""
    out = []
    taken: set[int] = set()
    h_a, w_a = raw.shape
    for s in shapes:
        e = s.ellipse
        if e is None:
            out.append(s)
            continue
        best: tuple[float, int] | None = None
        t = np.radians(e.angle_deg)
        for k, b in enumerate(beacons):
            if k in taken or max(b.w, b.h) > 0.5 * e.minor_px:
                continue
            if b.x == 0 or b.y == 0 or b.x + b.w >= w_a or b.y + b.h >= h_a:
                continue  # cut by the ROI (and so maybe by the frame): its centre is biased
            du, dv = b.x + b.w / 2.0 - e.center[0], b.y + b.h / 2.0 - e.center[1]
            p = (du * np.cos(t) + dv * np.sin(t)) / (e.major_px / 2.0)
            q = (-du * np.sin(t) + dv * np.cos(t)) / (e.minor_px / 2.0)
            if not 1.0 < float(np.hypot(p, q)) < 2.0:
                continue
            if best is None or b.area > best[0]:
                best = (b.area, k)
        if best is None:
            out.append(s)
            continue
        b = beacons[best[1]]
        sl = (slice(b.y, b.y + b.h), slice(b.x, b.x + b.w))
        mask = np.zeros((b.h, b.w), np.uint8)
        cv2.drawContours(mask, [b.contour], -1, 1, thickness=-1, offset=(-b.x, -b.y))
        wgt = mask * np.maximum(a[sl].astype(np.float64) - levels.background, 0.0)
        tot = wgt.sum()
        if tot <= 0:
            out.append(s)
            continue
        gy, gx = np.mgrid[b.y : b.y + b.h, b.x : b.x + b.w]
        taken.add(best[1])
        out.append(
            replace(
                s,
                beacon=(float((wgt * gx).sum() / tot), float((wgt * gy).sum() / tot)),
                beacon_diameter_px=float(np.sqrt(4.0 * mask.sum() / np.pi)),
                beacon_rows=(b.y, b.y + b.h),
            )
        )
    return out
