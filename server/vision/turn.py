"""Frames stored turned by 90 degrees, seen in the sensor grid
(docs/conventions.md#frames-stored-turned-by-90-degrees).

A phone held in portrait stores its frame turned; the rolling shutter still reads sensor
rows, so the pipeline runs on the frame turned back, where rows are read in shutter order (an
ITF packet read backwards is another code). Which way it was turned is not in the pixels:
clockwise storage (the portrait phone's) is tried first, then the other.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Literal

import numpy as np

__all__ = ["Turn", "sensor_views"]

#: The turn that brings the stored frame back to the sensor grid.
Turn = Literal["ccw", "cw"]


def sensor_views(grey: np.ndarray, turned: bool) -> Iterator[tuple[Turn | None, np.ndarray]]:
    """The candidate sensor-grid views of a stored frame, most likely first.

    Parameters
    ----------
    grey : (H, W) array
        The stored frame.
    turned : bool
        Whether its size is the camera's turned by 90 degrees.

    Yields
    ------
    turn : {"ccw", "cw"} or None
        ``"ccw"``: the stored frame turned back counter-clockwise (it was stored clockwise);
        ``None`` for a frame stored in the sensor grid.
    view : (W, H) or (H, W) array
        A strided view (``np.rot90``), never a copy: ``cv2.rotate`` of a 33 MP frame costs
        60-80 ms, more than the whole pipeline, which reads only a sparse sample and the
        lamp ROIs of it.
    """
    if not turned:
        yield None, grey
        return
    yield "ccw", np.rot90(grey, 1)
    yield "cw", np.rot90(grey, -1)
