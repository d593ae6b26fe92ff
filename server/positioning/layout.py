"""Symmetries of a lamp layout: other lamps that one camera pose cannot tell from the ones seen.

Ceilings are laid out on grids. Turning or shifting a grid by one of its own symmetries maps
lamps onto lamps, and a camera moved by the same motion sees the moved lamps exactly where it
saw the first ones: every pixel agrees, and the fit's chi-square cannot choose between them.
Lamps in one plane allow more: a copy of them scaled by ``s`` in that plane (a grid square and
the diamond through its neighbours' centres, ``s = sqrt(2)``) looks the same from a camera
``s`` times as far below, when only their centres are measured. Only the lamps' signals (or
their outlines' size) can choose. :func:`rigid_rivals` finds those other assignments, so that
association can compare their signal evidence before it trusts geometry to name a lamp whose
reading was unsure.

The motions sought are the camera's: turns about the vertical, horizontal shifts and, for
lamps at one height, a change of scale within :data:`SCALES` (a camera image is never
mirrored).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["SCALES", "rigid_rivals"]

#: Scales of a coplanar copy considered: a camera at half to twice its distance from the
#: ceiling (farther is below the floor or out of reach of the lamps' light).
SCALES = (0.5, 2.0)


def _anchor_pair(seen: np.ndarray) -> tuple[int, int]:
    """The two seen lamps furthest apart horizontally: the best-conditioned motion."""
    d = np.linalg.norm(seen[:, None, :2] - seen[None, :, :2], axis=-1)
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return int(i), int(j)


def _pairs(
    layout: np.ndarray, tree: cKDTree, span: float, scales: tuple[float, float], tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Layout lamp pairs (c, d), both orders, whose horizontal distance is ``span`` times a
    scale in range."""
    lo, hi = scales[0] * span - tol, scales[1] * span + tol
    pairs = tree.query_pairs(hi, output_type="ndarray")
    if pairs.size == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    far = np.linalg.norm(layout[pairs[:, 0], :2] - layout[pairs[:, 1], :2], axis=1) >= lo
    pairs = pairs[far]
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def rigid_rivals(seen: np.ndarray, layout: np.ndarray, tol: float = 0.05) -> list[np.ndarray]:
    """Other sets of layout lamps that a turned, shifted (and, for lamps at one height,
    farther or nearer) camera would see exactly as ``seen``.

    Parameters
    ----------
    seen : (k, 3) array
        World positions of the lamps assigned to a frame's detections (k >= 2), in metres.
    layout : (n, 3) array
        World positions of every lamp of the building.
    tol : float
        How close (metres) a moved lamp must land on a layout lamp, horizontally and in
        height: a survey's error, well below any lamp spacing.

    Returns
    -------
    list of (k,) int arrays
        For each motion other than the identity that maps every seen lamp onto a distinct
        layout lamp: the layout index of each seen lamp's image. Empty when the seen lamps
        pin the pose (no symmetry of the layout keeps them on lamps).
    """
    seen = np.asarray(seen, dtype=float)
    layout = np.asarray(layout, dtype=float)
    if len(seen) < 2 or len(layout) < 2:
        return []
    a, b = _anchor_pair(seen)
    ab = seen[b, :2] - seen[a, :2]
    span = float(np.hypot(*ab))
    coplanar = float(np.ptp(seen[:, 2])) <= tol
    tree = cKDTree(layout[:, :2])
    c, d = _pairs(layout, tree, span, SCALES if coplanar else (1.0, 1.0), tol)
    if c.size == 0:
        return []
    cd = layout[d, :2] - layout[c, :2]
    scale = np.hypot(cd[:, 0], cd[:, 1]) / span
    theta = np.arctan2(cd[:, 1], cd[:, 0]) - np.arctan2(ab[1], ab[0])
    cos, sin = scale * np.cos(theta), scale * np.sin(theta)
    rel = seen[None, :, :2] - seen[a, :2]  # (1, k, 2) about the anchor
    moved = (
        np.stack(
            [
                cos[:, None] * rel[..., 0] - sin[:, None] * rel[..., 1],
                sin[:, None] * rel[..., 0] + cos[:, None] * rel[..., 1],
            ],
            axis=-1,
        )
        + layout[c, None, :2]
    )
    dist, images = tree.query(moved.reshape(-1, 2))
    dist, images = dist.reshape(moved.shape[:2]), images.reshape(moved.shape[:2])
    # Heights move with the camera only as a whole: each image lamp at its seen lamp's height
    # (shifted by the anchor's for a rigid motion; a scaled copy keeps its one height).
    dz = layout[images, 2] - seen[None, :, 2]
    dz -= dz[:, [a]]
    ok = np.all(dist <= tol, axis=1) & np.all(np.abs(dz) <= tol, axis=1)
    rivals: dict[tuple[int, ...], np.ndarray] = {}
    for row in images[ok]:
        if len(set(row.tolist())) == len(seen):
            rivals.setdefault(tuple(row.tolist()), row)
    own = tuple(tree.query(seen[:, :2])[1].tolist())
    return [r for key, r in rivals.items() if key != own]
