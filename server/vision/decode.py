"""Upload bytes -> one grey ``uint8`` channel (docs/algorithms.md#decoding-uploads).

Order of checks, cheapest first, so that hostile uploads cost (almost) nothing:

1. byte limit (:class:`~server.vision.errors.ImageTooLarge`) -- before reading anything;
2. magic bytes: JPEG, PNG, WebP are accepted; other recognised image formats are
   :class:`~server.vision.errors.UnsupportedImageType`; anything else is
   :class:`~server.vision.errors.NotAnImage`;
3. the header is parsed here (JPEG ``SOFn``, PNG ``IHDR``, WebP ``VP8``/``VP8L``/``VP8X``), so the
   pixel limit (:class:`~server.vision.errors.TooManyPixels`) is enforced *before* the
   decoder allocates anything -- a 20000x20000 "decompression bomb" header is refused in
   microseconds;
4. truncation: OpenCV silently fills a truncated JPEG with grey, so the stream must hold an
   ``EOI`` marker after its scans (PNG: an ``IEND`` chunk; WebP: the RIFF size)
   (:class:`~server.vision.errors.TruncatedImage`); the walk to a JPEG's EOI counts its scans,
   refused past ``max_scans`` (:class:`~server.vision.errors.TooManyScans`): every scan is a
   pass over the whole image, so a small file repeating one scan thousands of times would
   otherwise cost seconds of decoding. The walk itself costs a vectorised pass over the bytes
   plus one step per marker segment, and the segments are capped (``MAX_JPEG_SEGMENTS``);
5. decode straight to grey, which for JPEG means the luma plane only: full-size JPEGs go
   through libjpeg-turbo's TurboJPEG API (``simplejpeg``), everything else through
   ``cv2.imdecode``.

Why two JPEG decoders: on the 33 MP Luxapose JPEGs ``simplejpeg`` gives the same pixels as
``cv2.imdecode(..., IMREAD_GRAYSCALE)`` (bit-identical, both ``JDCT_ISLOW``) in about 0.75 of
its time (64 ms against 82-85 ms, process CPU time; ``tests/benchmarks/bench_frame.py``
measures it side by side), and the decode is most of the frame path's cost. OpenCV stays for
PNG, WebP, DCT-scaled previews and EXIF rotation, which ``simplejpeg`` does not offer, and as
the fallback for JPEG variants TurboJPEG refuses.

Reduced-resolution decode (``reduce=2/4/8``) uses libjpeg's DCT scaling for JPEG: at 1/8 it
costs about 0.66 of a full TurboJPEG decode on the same frames (33 ms against 50), since the
entropy decoding, which no scaling avoids, is most of a decode. The frame pipeline needs full
resolution inside the lamp ROIs, and a search on a strided sample of the full frame costs about
2 ms (see :mod:`.roi`), so a preview decode *plus* a full decode, or even a cropped one, costs
more than the full decode alone (docs/algorithms.md#region-of-interest-search gives the
numbers); ``reduce`` is offered for callers that want a preview.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import simplejpeg

from .errors import (
    ImageTooLarge,
    NotAnImage,
    TooManyPixels,
    TooManyScans,
    TruncatedImage,
    UnsupportedImageType,
)

__all__ = [
    "DEFAULT_MAX_BYTES",
    "DEFAULT_MAX_PIXELS",
    "DEFAULT_MAX_SCANS",
    "MAX_JPEG_SEGMENTS",
    "ImageInfo",
    "decode_grey",
    "probe",
]

#: 40 MiB: a 50 MP phone JPEG at high quality is ~25 MB.
DEFAULT_MAX_BYTES = 40 * 1024 * 1024
#: 64 MP: room for 50 MP sensors (the Lumia 1020's 7712x4352 is 33.6 MP).
DEFAULT_MAX_PIXELS = 64_000_000
#: Scans of one JPEG. libjpeg's progressive script has 10 (6 for grey), other encoders' about
#: as many, a baseline JPEG one per component at most. Each scan is a pass over the image, so
#: 16 scans cost about twice a normal progressive decode of the same size (33 MP: 0.9 s
#: against 0.43 s, grey).
DEFAULT_MAX_SCANS = 16
#: Marker segments of one JPEG (header tables, APPn, between-scan tables): real files have
#: tens, and each costs a step of a Python loop here, so millions of empty ones are refused.
MAX_JPEG_SEGMENTS = 4096

# Fill bytes before a marker.
_FILL = re.compile(rb"\xff+")

_REDUCE_FLAGS = {
    1: cv2.IMREAD_GRAYSCALE,
    2: cv2.IMREAD_REDUCED_GRAYSCALE_2,
    4: cv2.IMREAD_REDUCED_GRAYSCALE_4,
    8: cv2.IMREAD_REDUCED_GRAYSCALE_8,
}

# SOFn markers: every C0-CF except DHT (C4), JPG (C8) and DAC (CC).
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
_JPEG_SOF_NAMES = {
    0xC0: "baseline",
    0xC1: "extended",
    0xC2: "progressive",
    0xC3: "lossless",
}

# Recognised but refused formats: (magic prefix, offset, name).
_OTHER_FORMATS: tuple[tuple[bytes, int, str], ...] = (
    (b"GIF87a", 0, "gif"),
    (b"GIF89a", 0, "gif"),
    (b"BM", 0, "bmp"),
    (b"II*\x00", 0, "tiff"),
    (b"MM\x00*", 0, "tiff"),
    (b"\x00\x00\x00\x0cjP  \r\n\x87\n", 0, "jpeg2000"),
    (b"\xff\x4f\xff\x51", 0, "jpeg2000"),
    (b"\xff\x0a", 0, "jpegxl"),
    (b"\x00\x00\x00\x0cJXL \r\n\x87\n", 0, "jpegxl"),
    (b"8BPS", 0, "psd"),
    (b"v/1\x01", 0, "openexr"),
    (b"qoif", 0, "qoi"),
    (b"#?RADIANCE", 0, "hdr"),
    (b"P5\n", 0, "pgm"),
    (b"P6\n", 0, "ppm"),
)
_ISOBMFF_BRANDS = {
    b"heic": "heic",
    b"heix": "heic",
    b"hevc": "heic",
    b"heim": "heic",
    b"heis": "heic",
    b"mif1": "heif",
    b"msf1": "heif",
    b"avif": "avif",
    b"avis": "avif",
}


@dataclass(frozen=True)
class ImageInfo:
    """What the header says, read without decoding pixels.

    Attributes
    ----------
    format : str
        ``"jpeg"``, ``"png"`` or ``"webp"``.
    width, height : int
        Stored size in pixels (before any EXIF orientation).
    variant : str
        JPEG: ``"baseline"``, ``"progressive"``, ...; PNG: ``"png"``; WebP: ``"lossy"``,
        ``"lossless"`` or ``"extended"``.
    scans : int
        JPEG: the number of scans (SOS markers) before the end-of-image marker; 0 otherwise.
    """

    format: str
    width: int
    height: int
    variant: str = ""
    scans: int = 0

    @property
    def pixels(self) -> int:
        return self.width * self.height


def _as_bytes(data: bytes | bytearray | memoryview | np.ndarray) -> bytes | bytearray | memoryview:
    if isinstance(data, np.ndarray):
        if data.dtype != np.uint8 or data.ndim != 1:
            raise NotAnImage("expected the encoded file as a 1-D uint8 buffer")
        return memoryview(data.data)
    if isinstance(data, bytes | bytearray | memoryview):
        return data
    raise TypeError(f"expected bytes, got {type(data).__name__}")


def _sniff(buf: bytes | bytearray | memoryview) -> str:
    head = bytes(buf[:32])
    if head.startswith(b"\xff\xd8\xff"):
        return "jpeg"
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "png"
    if head.startswith(b"RIFF") and head[8:12] == b"WEBP":
        return "webp"
    for magic, offset, name in _OTHER_FORMATS:
        if head[offset : offset + len(magic)] == magic:
            raise UnsupportedImageType(
                f"{name} images are not accepted (send JPEG, PNG or WebP)", image_type=name
            )
    if head[4:8] == b"ftyp" and head[8:12] in _ISOBMFF_BRANDS:
        name = _ISOBMFF_BRANDS[head[8:12]]
        raise UnsupportedImageType(
            f"{name} images are not accepted (send JPEG, PNG or WebP)", image_type=name
        )
    raise NotAnImage("not a JPEG, PNG or WebP image")


def _jpeg_header(buf: bytes | bytearray) -> tuple[ImageInfo, int, int]:
    """Walk the marker segments up to the first SOS.

    Returns the info, the offset of the first scan's entropy-coded data and the number of
    segments walked. Fill bytes are skipped by a regular expression and the segments are
    counted, so a header of millions of fill bytes or empty segments costs microseconds.
    """
    n = len(buf)
    pos = 2
    segments = 0
    info: ImageInfo | None = None
    while True:
        if pos >= n:
            raise TruncatedImage("JPEG ends inside its header")
        if buf[pos] != 0xFF:
            raise NotAnImage("corrupt JPEG: marker expected")
        fill = _FILL.match(buf, pos)
        pos = fill.end() if fill is not None else pos
        if pos >= n:
            raise TruncatedImage("JPEG ends inside its header")
        marker = buf[pos]
        pos += 1
        segments = _count_segment(segments)
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:  # standalone markers
            continue
        if marker == 0xD9:
            raise NotAnImage("JPEG ends (EOI) before any image scan")
        seglen = _segment_length(buf, pos, "inside its header")
        if marker in _JPEG_SOF and info is None:
            info = _jpeg_frame(buf, pos, seglen, marker)
        elif marker == 0xDA:
            if info is None:
                raise NotAnImage("JPEG scan before any frame header")
            return info, pos + seglen, segments
        pos += seglen


def _count_segment(segments: int) -> int:
    if segments >= MAX_JPEG_SEGMENTS:
        raise NotAnImage(f"JPEG has more than {MAX_JPEG_SEGMENTS} marker segments")
    return segments + 1


def _segment_length(buf: bytes | bytearray, pos: int, where: str) -> int:
    if pos + 2 > len(buf):
        raise TruncatedImage(f"JPEG ends {where}")
    (seglen,) = struct.unpack_from(">H", buf, pos)
    if seglen < 2:
        raise NotAnImage("corrupt JPEG segment length")
    if pos + seglen > len(buf):
        raise TruncatedImage(f"JPEG ends inside a segment ({where})")
    return int(seglen)


def _jpeg_frame(buf: bytes | bytearray, pos: int, seglen: int, marker: int) -> ImageInfo:
    """The SOFn segment at ``pos``: size, components and the variant's name."""
    if seglen < 8:
        raise NotAnImage("corrupt JPEG frame header")
    precision, height, width, ncomp = struct.unpack_from(">BHHB", buf, pos + 2)
    if width == 0 or height == 0 or ncomp == 0:
        raise NotAnImage("JPEG frame header declares an empty image")
    variant = _JPEG_SOF_NAMES.get(marker, f"sof{marker - 0xC0}")
    if precision != 8:
        variant += f"-{precision}bit"
    return ImageInfo("jpeg", width, height, variant)


def _markers(buf: bytes | bytearray, start: int) -> np.ndarray:
    """Offsets from ``start`` on of every ``0xFF`` that may begin a marker (vectorised).

    Inside entropy-coded data a ``0xFF`` is followed by a stuffed ``0x00``, a restart marker
    ``RSTn`` or a marker; of a run of fill bytes, the last one is kept.
    """
    a = np.frombuffer(buf, dtype=np.uint8)[start:]
    ff = np.flatnonzero(a[:-1] == 0xFF)
    nxt = a[ff + 1]
    keep = (nxt != 0x00) & (nxt != 0xFF) & ((nxt < 0xD0) | (nxt > 0xD7))
    return ff[keep] + start


def _jpeg_scans(buf: bytes | bytearray, scan_at: int, segments: int, max_scans: int) -> int:
    """Count the scans from the first one's data up to the end-of-image marker.

    Each scan costs the decoder a pass over every block of its components however few bytes
    it has, so a progressive JPEG whose last scan is repeated thousands of times (a "scan
    bomb") costs seconds to decode from a small file; counting the scans first costs a
    vectorised pass over the bytes and one step per marker. Markers are walked as libjpeg
    reads them: a segment's payload is skipped by its length, so a ``0xFFD9`` hidden in a
    comment between scans does not end the count early. Bytes after the end-of-image marker
    (another image of an MPF file, a motion photo's video) are not the image's and are not
    read.

    Raises
    ------
    TooManyScans
        As soon as the count passes ``max_scans``.
    TruncatedImage
        When no end-of-image marker ends the scans.
    """
    starts = _markers(buf, scan_at)
    scans = 1
    pos = scan_at
    while True:
        i = int(np.searchsorted(starts, pos))
        if i == len(starts):
            raise TruncatedImage("JPEG has no end-of-image marker (truncated upload)")
        marker = buf[int(starts[i]) + 1]
        pos = int(starts[i]) + 2
        if marker == 0xD9:
            return scans
        segments = _count_segment(segments)
        if marker == 0x01 or marker == 0xD8:
            continue
        if pos + 2 > len(buf) or pos + struct.unpack_from(">H", buf, pos)[0] > len(buf):
            # A segment running past the end (corrupt entropy data can fake a marker):
            # libjpeg's input ends inside it too, so no further scan is decoded. As before the
            # walk, such a file decodes with a warning if an EOI follows its first scan.
            if buf.rfind(b"\xff\xd9", scan_at) < 0:
                raise TruncatedImage("JPEG has no end-of-image marker (truncated upload)")
            return scans
        seglen = _segment_length(buf, pos, "between its scans")
        if marker == 0xDA:
            scans += 1
            if scans > max_scans:
                raise TooManyScans(max_scans)
        pos += seglen


def _png_header(buf: bytes | bytearray | memoryview) -> ImageInfo:
    if len(buf) < 33:
        raise TruncatedImage("PNG ends inside its header")
    length, ctype = struct.unpack_from(">I4s", buf, 8)
    if ctype != b"IHDR" or length != 13:
        raise NotAnImage("corrupt PNG: the first chunk is not IHDR")
    width, height = struct.unpack_from(">II", buf, 16)
    if width == 0 or height == 0:
        raise NotAnImage("PNG header declares an empty image")
    return ImageInfo("png", width, height, "png")


def _webp_header(buf: bytes | bytearray | memoryview) -> ImageInfo:
    n = len(buf)
    if n < 30:
        raise TruncatedImage("WebP ends inside its header")
    fourcc, _size = struct.unpack_from("<4sI", buf, 12)
    payload = 20
    if fourcc == b"VP8 ":
        # frame tag (3 bytes), start code 9d 01 2a, then 14-bit width/height + 2-bit scale.
        if bytes(buf[payload + 3 : payload + 6]) != b"\x9d\x01\x2a":
            raise NotAnImage("corrupt WebP: VP8 start code missing")
        w, h = struct.unpack_from("<HH", buf, payload + 6)
        width, height, variant = w & 0x3FFF, h & 0x3FFF, "lossy"
    elif fourcc == b"VP8L":
        if buf[payload] != 0x2F:
            raise NotAnImage("corrupt WebP: VP8L signature missing")
        (bits,) = struct.unpack_from("<I", buf, payload + 1)
        width, height, variant = (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1, "lossless"
    elif fourcc == b"VP8X":
        flags = buf[payload]
        if flags & 0x02:
            raise UnsupportedImageType("animated WebP is not accepted", image_type="webp-anim")
        b = bytes(buf[payload + 4 : payload + 10])
        width = 1 + int.from_bytes(b[0:3], "little")
        height = 1 + int.from_bytes(b[3:6], "little")
        variant = "extended"
    else:
        raise NotAnImage("corrupt WebP: unknown first chunk")
    if width == 0 or height == 0:
        raise NotAnImage("WebP header declares an empty image")
    return ImageInfo("webp", width, height, variant)


def probe(
    data: bytes | bytearray | memoryview | np.ndarray,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    max_scans: int = DEFAULT_MAX_SCANS,
) -> ImageInfo:
    """Validate an upload from its bytes and header alone, without decoding pixels.

    Parameters
    ----------
    data : bytes-like or 1-D uint8 array
        The encoded file.
    max_bytes, max_pixels : int
        Limits (docs/api.md#request-bounds).
    max_scans : int
        Most scans a JPEG may have; with ``max_pixels`` it bounds the decode's work, since
        each scan is a pass over the image (see :func:`_jpeg_scans`).

    Returns
    -------
    ImageInfo
        Format, stored size and (JPEG) scan count.

    Raises
    ------
    ImageTooLarge, UnsupportedImageType, NotAnImage, TooManyPixels, TruncatedImage, TooManyScans
        In that order of checking (see the module docstring); a JPEG's scans are counted in
        the same walk that finds its end (truncation).
    """
    buf = _as_bytes(data)
    size = len(buf) if not isinstance(buf, memoryview) else buf.nbytes
    if size > max_bytes:
        raise ImageTooLarge(size, max_bytes)
    if size == 0:
        raise NotAnImage("empty upload")
    fmt = _sniff(buf)
    raw = buf if isinstance(buf, bytes | bytearray) else bytes(buf)
    if fmt == "jpeg":
        info, scan_at, segments = _jpeg_header(raw)
    elif fmt == "png":
        info = _png_header(raw)
    else:
        info = _webp_header(raw)
    if info.pixels > max_pixels:
        raise TooManyPixels(info.width, info.height, max_pixels)
    # Truncation (and a JPEG's scans), checked after the cheap pixel guard.
    if fmt == "jpeg":
        # EOI cannot occur inside entropy-coded data (0xFF is stuffed), so an EOI after the
        # scans means the stream is complete; trailing bytes after it are tolerated.
        scans = _jpeg_scans(raw, scan_at, segments, max_scans)
        return ImageInfo(info.format, info.width, info.height, info.variant, scans)
    if fmt == "png":
        at = raw.rfind(b"IEND", 33)
        if at < 0 or at + 8 > len(raw):
            raise TruncatedImage("PNG has no IEND chunk (truncated upload)")
    else:
        (riff_size,) = struct.unpack_from("<I", raw, 4)
        if riff_size + 8 > len(raw):
            raise TruncatedImage("WebP is shorter than its RIFF size (truncated upload)")
    return info


def decode_grey(
    data: bytes | bytearray | memoryview | np.ndarray,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    max_scans: int = DEFAULT_MAX_SCANS,
    reduce: int = 1,
    apply_exif_orientation: bool = False,
    check: Callable[[ImageInfo], object] | None = None,
) -> np.ndarray:
    """Decode a JPEG, PNG or WebP upload to one grey ``uint8`` channel.

    Parameters
    ----------
    data : bytes-like or 1-D uint8 array
        The encoded file.
    max_bytes, max_pixels, max_scans : int
        Limits; all are enforced before any pixel is decoded (see :func:`probe`).
    reduce : {1, 2, 4, 8}
        Decode at 1/``reduce`` of the size (DCT scaling for JPEG, which is cheap; PNG/WebP are
        decoded in full and resized by OpenCV).
    apply_exif_orientation : bool
        Default ``False``: return the *stored* pixel grid, which is the sensor grid or a
        90-degree turn of it; the frame pipeline detects the stripe direction itself and the
        caller swaps intrinsics by the stored size
        (docs/conventions.md#frames-stored-turned-by-90-degrees). ``True`` rotates by the EXIF
        orientation tag as a viewer would.
    check : callable, optional
        Called with the header's :class:`ImageInfo` after the limits pass and before any
        pixel is decoded; it refuses a frame (e.g. of the wrong size) by raising (what it
        returns is ignored).

    Returns
    -------
    numpy.ndarray
        C-contiguous ``(height, width)`` ``uint8`` array.

    Raises
    ------
    ImageTooLarge, UnsupportedImageType, NotAnImage, TooManyPixels, TruncatedImage, TooManyScans
        See :func:`probe`; :class:`NotAnImage` also when the decoder itself fails.
    """
    if reduce not in _REDUCE_FLAGS:
        raise ValueError("reduce must be 1, 2, 4 or 8")
    info = probe(data, max_bytes=max_bytes, max_pixels=max_pixels, max_scans=max_scans)
    if check is not None:
        check(info)
    flags = _REDUCE_FLAGS[reduce]
    if not apply_exif_orientation:
        flags |= cv2.IMREAD_IGNORE_ORIENTATION
    arr = data if isinstance(data, np.ndarray) else np.frombuffer(data, dtype=np.uint8)
    grey = None
    if info.format == "jpeg" and reduce == 1 and not apply_exif_orientation:
        grey = _turbojpeg_grey(arr)
    if grey is None:
        try:
            grey = cv2.imdecode(arr, flags)
        except cv2.error as exc:  # pragma: no cover - OpenCV reports most failures as None
            raise NotAnImage(f"the {info.format} decoder failed: {exc}") from None
    if grey is None or grey.size == 0:
        if info.format == "jpeg" and info.variant not in ("baseline", "extended", "progressive"):
            raise UnsupportedImageType(
                f"{info.variant} JPEG is not supported", image_type=f"jpeg-{info.variant}"
            )
        raise NotAnImage(f"corrupt {info.format} data")
    if grey.ndim != 2:  # pragma: no cover - IMREAD_GRAYSCALE always gives one channel
        grey = cv2.cvtColor(grey, cv2.COLOR_BGR2GRAY)
    if grey.dtype != np.uint8:  # pragma: no cover - likewise 8-bit
        grey = cv2.convertScaleAbs(grey, alpha=255.0 / 65535.0)
    return np.ascontiguousarray(grey)


def _turbojpeg_grey(arr: np.ndarray) -> np.ndarray | None:
    """Full-size grey decode through TurboJPEG, or ``None`` to let OpenCV try.

    Not strict: like ``cv2.imdecode``, recoverable damage (extraneous bytes, a short entropy
    segment) decodes with libjpeg's warning, since phone encoders emit such files and truncation
    is caught by :func:`probe` beforehand. The GIL is released while decoding.
    """
    try:
        grey = simplejpeg.decode_jpeg(arr, colorspace="GRAY", strict=False)
    except ValueError:  # variants TurboJPEG refuses (e.g. arithmetic coding); OpenCV decides
        return None
    return grey.reshape(grey.shape[:2])
