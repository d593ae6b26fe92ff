"""Fast region-of-interest search on a sparse sample of the frame
(docs/algorithms.md#region-of-interest-search).

This is Cheng et al.'s virtual grid (Cheng et al. 2024, section 3.2): the frame is divided into
``cell x cell`` blocks, a few pixels of each block are sampled, blocks whose samples are
brighter than a threshold are marked, neighbouring marked blocks are merged into regions, and
each region is padded by a margin. Differences from the paper, and why:

* Cheng samples three pixels of the middle row of a block; a stripe frame can put that row in
  a dark stripe for every block of a lamp. Here each block holds ``(cell/stride)^2`` samples,
  one per ``stride x stride`` sub-block, at a row *and* column offset that varies from sample
  to sample, so no stripe period -- along rows or columns -- can alias with the lattice. The
  samples come from a few strided views (``grey[a::s, b::s*m]``), i.e. sequential memory
  reads: about 1 ms for 33 MP, against 4 ms for a random gather and 14 ms for an area resize.
* the threshold is relative to the frame (median + a fraction of the brightest sample, with a
  noise floor), not a fixed grey level, so very dark real frames and bright rooms both work;
* marked blocks are dilated by one block before merging, which bridges the dark stripes (and
  an ITF quiet zone) between the bright stripes of one lamp; padded regions that overlap are
  merged so a lamp is never split between two ROIs.

Nothing here touches more than ``1/stride^2`` of the pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Roi", "RoiSearch", "find_rois", "sample_grid"]


@dataclass(frozen=True)
class Roi:
    """A padded, clipped region of the frame, half-open pixel bounds ``[u0, u1) x [v0, v1)``.

    ``peak`` is the brightest sample inside it; ``n_cells`` the marked grid cells it merges.
    """

    u0: int
    v0: int
    u1: int
    v1: int
    peak: int
    n_cells: int

    @property
    def slices(self) -> tuple[slice, slice]:
        """``(rows, cols)`` slices for indexing the grey frame (a view, no copy)."""
        return slice(self.v0, self.v1), slice(self.u0, self.u1)

    @property
    def width(self) -> int:
        return self.u1 - self.u0

    @property
    def height(self) -> int:
        return self.v1 - self.v0


@dataclass(frozen=True)
class RoiSearch:
    """Result of :func:`find_rois`: the ROIs and the levels that chose them."""

    rois: tuple[Roi, ...]
    threshold: float
    background: float
    peak: int
    stride: int
    cell: int


def _auto_stride(h: int, w: int) -> int:
    # ~0.3 M samples whatever the resolution: 11 px at 33 MP, 6 px at 12 MP, 2 px for VGA.
    return int(np.clip(round(np.sqrt(h * w / 300_000.0)), 2, 16))


def sample_grid(grey: np.ndarray, stride: int, *, groups: int = 8) -> np.ndarray:
    """Sample one pixel per ``stride x stride`` block with varying sub-block offsets.

    Parameters
    ----------
    grey : (H, W) uint8 array
    stride : int
        Block size in pixels.
    groups : int
        Number of sample columns sharing one (row, column) offset; offsets cycle through
        ``groups`` values that cover ``[0, stride)`` in both axes.

    Returns
    -------
    (H // stride, W // stride) uint8 array
        ``S[i, j]`` is a pixel of block ``(i, j)``.
    """
    h, w = grey.shape
    ni, nj = h // stride, w // stride
    out = np.empty((ni, nj), dtype=grey.dtype)
    if ni == 0 or nj == 0:
        return out
    for k in range(min(groups, nj)):
        # Offsets are a scrambled permutation of the group index, different for rows and
        # columns, so neighbouring sample columns look at different stripe phases.
        a = (k * 5 + 3) * stride // groups % stride
        b = (k * 3 + 1) * stride // groups % stride
        view = grey[a : a + ni * stride : stride, k * stride + b :: stride * groups]
        ncol = out[:, k::groups].shape[1]
        out[:, k::groups] = view[:ni, :ncol]
    return out


def find_rois(
    grey: np.ndarray,
    *,
    stride: int | None = None,
    cell: int | None = None,
    rel_threshold: float = 0.25,
    min_contrast: float = 24.0,
    margin_cells: int = 2,
    margin_frac: float = 0.25,
    max_rois: int = 64,
) -> RoiSearch:
    """Find candidate lamp regions from a sparse sample of ``grey`` (Cheng's virtual grid).

    Parameters
    ----------
    grey : (H, W) uint8 array
        The frame; only ``1/stride^2`` of it is read.
    stride : int, optional
        Sampling pitch in pixels (default: ~0.5 M samples for any frame size).
    cell : int, optional
        Grid block size in pixels (default ``4 * stride``).
    rel_threshold : float
        A block is bright when a sample exceeds ``background + rel_threshold * (peak -
        background)``; lamps dimmer than this fraction of the brightest one are ignored
        (reflections, halos).
    min_contrast : float
        Lower bound (grey levels) on ``threshold - background``, and on ``peak -
        background`` for anything to be found: a flat frame (all black, all white) has no ROI.
    margin_cells, margin_frac : int, float
        Padding of each merged region: ``margin_cells`` blocks plus ``margin_frac`` of its
        size on every side (docs/algorithms.md#region-of-interest-search: "padded by a margin").
    max_rois : int
        Keep the brightest ``max_rois`` regions.

    Returns
    -------
    RoiSearch
    """
    h, w = grey.shape
    if stride is None:
        stride = _auto_stride(h, w)
    stride = max(1, min(stride, h, w))
    if cell is None:
        cell = 4 * stride
    per = max(1, cell // stride)  # samples per cell side
    cell = per * stride
    samples = sample_grid(grey, stride)
    if samples.size == 0:
        return RoiSearch((), float("inf"), 0.0, 0, stride, cell)
    peak = int(samples.max())
    hist = cv2.calcHist([samples], [0], None, [256], [0, 256]).ravel()
    background = float(np.searchsorted(np.cumsum(hist), 0.5 * samples.size))  # median
    contrast = peak - background
    if contrast < min_contrast:
        return RoiSearch((), float("inf"), background, peak, stride, cell)
    thr = background + max(rel_threshold * contrast, min_contrast)

    # Cell = max over its samples; the ragged last row/column of cells is zero-padded.
    ni, nj = samples.shape
    ci, cj = -(-ni // per), -(-nj // per)
    if ci * per != ni or cj * per != nj:
        samples = np.pad(samples, ((0, ci * per - ni), (0, cj * per - nj)))
    # Max-pool with a top-left-anchored dilation: ~30x cheaper than a numpy axis reduction.
    pooled = cv2.dilate(samples, np.ones((per, per), np.uint8), anchor=(0, 0))
    cells = np.ascontiguousarray(pooled[::per, ::per])
    bright = (cells > thr).astype(np.uint8)
    if not bright.any():
        return RoiSearch((), thr, background, peak, stride, cell)
    # One-cell dilation bridges dark stripes between the bright ones of a lamp.
    grown = cv2.dilate(bright, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(grown, connectivity=8)
    boxes: list[list[int]] = []
    for i in range(1, n):
        x, y, bw, bh, _area = stats[i]
        member = (labels[y : y + bh, x : x + bw] == i) & (bright[y : y + bh, x : x + bw] > 0)
        if not member.any():
            continue
        pk = int(cells[y : y + bh, x : x + bw][member].max())
        ys, xs = np.nonzero(member)
        # Tight box of the marked (not dilated) cells, in pixels.
        u0, u1 = (x + xs.min()) * cell, (x + xs.max() + 1) * cell
        v0, v1 = (y + ys.min()) * cell, (y + ys.max() + 1) * cell
        # The unsampled strip (< stride px) at the right/bottom belongs to the last cells.
        if x + xs.max() + 1 >= cj:
            u1 = w
        if y + ys.max() + 1 >= ci:
            v1 = h
        pad_u = margin_cells * cell + int(margin_frac * (u1 - u0))
        pad_v = margin_cells * cell + int(margin_frac * (v1 - v0))
        boxes.append(
            [
                int(u0 - pad_u),
                int(v0 - pad_v),
                int(u1 + pad_u),
                int(v1 + pad_v),
                pk,
                int(member.sum()),
            ]
        )
    boxes = _merge_overlapping(boxes)
    boxes.sort(key=lambda b: -b[4])
    rois = tuple(
        Roi(max(0, b[0]), max(0, b[1]), min(w, b[2]), min(h, b[3]), int(b[4]), int(b[5]))
        for b in boxes[:max_rois]
    )
    return RoiSearch(rois, thr, background, peak, stride, cell)


def _merge_overlapping(boxes: list[list[int]]) -> list[list[int]]:
    """Union boxes that overlap until none do (few boxes: quadratic is fine)."""
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        out: list[list[int]] = []
        for b in boxes:
            for o in out:
                if b[0] < o[2] and o[0] < b[2] and b[1] < o[3] and o[1] < b[3]:
                    o[0], o[1] = min(o[0], b[0]), min(o[1], b[1])
                    o[2], o[3] = max(o[2], b[2]), max(o[3], b[3])
                    o[4], o[5] = max(o[4], b[4]), o[5] + b[5]
                    merged = True
                    break
            else:
                out.append(list(b))
        boxes = out
    return boxes
