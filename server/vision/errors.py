"""Typed refusals of the frame decoder (docs/algorithms.md#decoding-uploads).

The vision package raises these only from :func:`server.vision.decode.decode_grey` and
:func:`server.vision.decode.probe`, i.e. before any pixel work starts. Lamp extraction itself
never raises for a bad frame: an empty :class:`~server.vision.pipeline.FrameFeatures` is its
"no lamp" answer.

Each class carries ``http_status`` and ``slug`` as *hints* for the API layer (413, 415 or 422
problems); the vision package itself knows nothing about HTTP.
"""

from __future__ import annotations

__all__ = [
    "ImageError",
    "ImageTooLarge",
    "NotAnImage",
    "TooManyPixels",
    "TooManyScans",
    "TruncatedImage",
    "UnsupportedImageType",
    "VisionError",
]


class VisionError(Exception):
    """Base of every error raised by :mod:`server.vision`."""


class ImageError(VisionError, ValueError):
    """The uploaded bytes cannot be turned into a grey frame."""

    http_status: int = 422
    slug: str = "undecodable-frame"


class NotAnImage(ImageError):
    """The bytes are not a JPEG, PNG or WebP image (nor any other image format we recognise),
    or a recognised container is corrupt."""


class TruncatedImage(ImageError):
    """A recognised image whose data ends early (missing JPEG EOI, PNG IEND, short RIFF)."""


class UnsupportedImageType(ImageError):
    """A recognised image format that the service does not accept (GIF, BMP, TIFF, HEIC, ...),
    or an unsupported variant (e.g. arithmetic-coded or 12-bit JPEG)."""

    http_status = 415
    slug = "unsupported-media-type"

    def __init__(self, message: str, *, image_type: str | None = None) -> None:
        super().__init__(message)
        self.image_type = image_type


class ImageTooLarge(ImageError):
    """More bytes than the byte limit; refused before any parsing."""

    http_status = 413
    slug = "payload-too-large"

    def __init__(self, size: int, limit: int) -> None:
        super().__init__(f"image is {size} bytes, the limit is {limit} bytes")
        self.size = size
        self.limit = limit


class TooManyPixels(ImageError):
    """The header declares more pixels than the pixel limit (decompression-bomb guard);
    refused from the header alone, before the pixel data is decoded."""

    http_status = 413
    slug = "payload-too-large"

    def __init__(self, width: int, height: int, limit: int) -> None:
        super().__init__(
            f"image declares {width}x{height} = {width * height} pixels, the limit is {limit}"
        )
        self.width = width
        self.height = height
        self.limit = limit


class TooManyScans(ImageError):
    """A JPEG with more scans than the scan limit (scan-bomb guard): each scan costs a pass
    over the image whatever its size in bytes, so the scans are counted, and refused, before
    any is decoded. Re-encoding the frame (baseline, or a standard progressive script) helps."""

    def __init__(self, limit: int) -> None:
        super().__init__(
            f"the JPEG has more than {limit} scans (a standard progressive JPEG has about 10); "
            "re-encode it"
        )
        self.limit = limit
