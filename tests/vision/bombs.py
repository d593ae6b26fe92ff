"""Hostile JPEGs that pass every header check (issue 13): scan bombs and marker floods."""

from __future__ import annotations

from functools import cache

import cv2
import numpy as np


@cache
def progressive_jpeg(height: int, width: int, colour: bool = False) -> bytes:
    """A standard progressive JPEG (libjpeg's script: 6 scans grey, 10 colour) of a smooth
    image, so that its last scan is a few bytes."""
    y, x = np.mgrid[0:height, 0:width]
    img = ((x // 8 + y // 8) % 2 * 40 + 100).astype(np.uint8)
    src = cv2.merge([img, img[::-1], img]) if colour else img
    ok, buf = cv2.imencode(".jpg", src, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    assert ok
    return buf.tobytes()


@cache
def scan_bomb(height: int = 3000, width: int = 4000, repeats: int = 3000) -> bytes:
    """A progressive JPEG whose last scan (the bytes from the last SOS to EOI) is repeated
    ``repeats`` more times: a small file, each scan a pass over every block."""
    data = progressive_jpeg(height, width)
    last, eoi = data.rfind(b"\xff\xda"), data.rfind(b"\xff\xd9")
    return data[:eoi] + data[last:eoi] * repeats + data[eoi:]
