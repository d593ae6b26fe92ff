"""Symmetries of a lamp layout: other lamps that one camera pose cannot tell from the ones seen.

Ceilings are laid out on grids. Turning or shifting a grid by one of its own symmetries maps
lamps onto lamps, and a camera moved by the same motion sees the moved lamps exactly where it
saw the first ones: every pixel agrees, and the fit's chi-square cannot choose between them.
Only the lamps' signals can (docs/algorithms.md#identification). :func:`rigid_rivals` finds
those other assignments, so that association can compare their signal evidence before it
trusts geometry to name a lamp whose reading was unsure.

The motions sought are the camera's: turns about the vertical and horizontal shifts (a
camera image is never mirrored, and the ceiling's height is fixed).
"""

from __future__ import annotations

import numpy as np

__all__ = ["rigid_rivals"]


def _turn(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _anchor_pair(seen: np.ndarray) -> tuple[int, int]:
    """The two seen lamps furthest apart horizontally: the best-conditioned turn."""
    d = np.linalg.norm(seen[:, None, :2] - seen[None, :, :2], axis=-1)
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return int(i), int(j)


def _images(
    seen: np.ndarray, layout: np.ndarray, turn: np.ndarray, shift: np.ndarray, tol: float
) -> np.ndarray | None:
    """Index of the layout lamp each seen lamp moves onto, or None when one lands on none."""
    moved = seen[:, :2] @ turn.T + shift
    d = np.linalg.norm(moved[:, None, :] - layout[None, :, :2], axis=-1)
    d[np.abs(seen[:, None, 2] - layout[None, :, 2]) > tol] = np.inf
    nearest = np.argmin(d, axis=1)
    if not np.all(d[np.arange(len(seen)), nearest] <= tol):
        return None
    return nearest


def rigid_rivals(seen: np.ndarray, layout: np.ndarray, tol: float = 0.05) -> list[np.ndarray]:
    """Other sets of layout lamps that a turned and shifted camera would see as ``seen``.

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
    if len(seen) < 2:
        return []
    a, b = _anchor_pair(seen)
    ab = seen[b, :2] - seen[a, :2]
    span = float(np.hypot(*ab))
    pair = np.linalg.norm(layout[:, None, :2] - layout[None, :, :2], axis=-1)
    same_height = (np.abs(layout[:, None, 2] - seen[a, 2]) <= tol) & (
        np.abs(layout[None, :, 2] - seen[b, 2]) <= tol
    )
    rivals: dict[tuple[int, ...], np.ndarray] = {}
    for c, d in zip(*np.nonzero(same_height & (np.abs(pair - span) <= tol)), strict=True):
        cd = layout[d, :2] - layout[c, :2]
        turn = _turn(float(np.arctan2(cd[1], cd[0]) - np.arctan2(ab[1], ab[0])))
        shift = layout[c, :2] - turn @ seen[a, :2]
        images = _images(seen, layout, turn, shift, tol)
        moved = images is not None and len(set(images.tolist())) == len(seen)
        if moved and images is not None:
            rivals[tuple(images.tolist())] = images
    itself = _images(seen, layout, np.eye(2), np.zeros(2), tol)
    same = () if itself is None else tuple(itself.tolist())
    return [r for key, r in rivals.items() if key != same]
