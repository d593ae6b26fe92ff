"""Upload decoding and refusals (docs/algorithms.md#decoding-uploads, docs/api.md#request-bounds)."""

from __future__ import annotations

import struct
import time
import zlib

import cv2
import numpy as np
import pytest

from server.vision import errors
from server.vision.decode import DEFAULT_MAX_SCANS, MAX_JPEG_SEGMENTS, decode_grey, probe
from tests.realdata import data_set, require, skip_unless
from tests.vision.bombs import progressive_jpeg, scan_bomb

LUXAPOSE = data_set("luxapose")


def _frame(h: int = 48, w: int = 64) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w]
    return ((x * 3 + y * 2) % 256).astype(np.uint8)


def _encode(ext: str, img: np.ndarray, params: list[int] | None = None) -> bytes:
    ok, buf = cv2.imencode(ext, img, params or [])
    assert ok
    return buf.tobytes()


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


@pytest.mark.parametrize(
    ("ext", "params", "fmt"),
    [
        (".jpg", [cv2.IMWRITE_JPEG_QUALITY, 95], "jpeg"),
        (".png", [], "png"),
        (".webp", [cv2.IMWRITE_WEBP_QUALITY, 101], "webp"),
        (".webp", [cv2.IMWRITE_WEBP_QUALITY, 80], "webp"),
    ],
)
def test_accepted_formats_decode_to_one_grey_channel(ext, params, fmt) -> None:
    img = _frame()
    colour = cv2.merge([img, img, img]) if ext == ".webp" else img
    data = _encode(ext, colour, params)
    info = probe(data)
    assert (info.format, info.width, info.height) == (fmt, 64, 48)
    grey = decode_grey(data)
    assert grey.dtype == np.uint8 and grey.shape == (48, 64) and grey.flags.c_contiguous
    tol = 0 if ext == ".png" or params == [cv2.IMWRITE_WEBP_QUALITY, 101] else 16
    assert np.abs(grey.astype(int) - img).max() <= tol
    # memoryview and numpy buffers are accepted too
    assert decode_grey(memoryview(data)).shape == (48, 64)
    assert decode_grey(np.frombuffer(data, np.uint8)).shape == (48, 64)


def test_reduced_decode_is_scaled() -> None:
    data = _encode(".jpg", _frame(64, 96))
    assert decode_grey(data, reduce=4).shape == (16, 24)
    with pytest.raises(ValueError):
        decode_grey(data, reduce=3)


@pytest.mark.parametrize(
    "data",
    [b"", b"hello, world: not an image", b"\x00" * 100, b"%PDF-1.7\n" + b"x" * 50],
)
def test_non_images_are_refused(data) -> None:
    with pytest.raises(errors.NotAnImage):
        decode_grey(data)


@pytest.mark.parametrize(
    ("head", "kind"),
    [
        (b"GIF89a" + b"\x00" * 40, "gif"),
        (b"BM" + b"\x00" * 60, "bmp"),
        (b"II*\x00" + b"\x00" * 60, "tiff"),
        (b"\x00\x00\x00\x18ftypheic" + b"\x00" * 40, "heic"),
        (b"\x00\x00\x00\x1cftypavif" + b"\x00" * 40, "avif"),
    ],
)
def test_other_image_types_are_unsupported(head, kind) -> None:
    with pytest.raises(errors.UnsupportedImageType) as exc:
        decode_grey(head)
    assert exc.value.image_type == kind
    assert exc.value.http_status == 415


def test_truncated_jpeg_png_webp_are_refused() -> None:
    img = _frame(120, 160)
    for ext in (".jpg", ".png", ".webp"):
        data = _encode(ext, cv2.merge([img, img, img]) if ext == ".webp" else img)
        for cut in (len(data) // 2, len(data) - 3):
            with pytest.raises((errors.TruncatedImage, errors.NotAnImage)):
                decode_grey(data[:cut])


def test_truncated_real_jpeg_is_refused_from_its_missing_eoi() -> None:
    # Some libjpeg/OpenCV builds fill a truncated JPEG with grey instead of failing; the
    # refusal must not depend on the decoder, so it comes from the missing EOI marker.
    path = require("luxapose", "small_blob.jpg") / "small_blob.jpg"
    data = path.read_bytes()[:1_500_000]
    with pytest.raises(errors.TruncatedImage):
        probe(data)


def test_byte_limit() -> None:
    data = _encode(".png", _frame())
    with pytest.raises(errors.ImageTooLarge) as exc:
        decode_grey(data, max_bytes=len(data) - 1)
    assert exc.value.http_status == 413 and exc.value.size == len(data)


def _jpeg_bomb() -> bytes:
    data = bytearray(_encode(".jpg", _frame(8, 8)))
    at = data.find(b"\xff\xc0")
    struct.pack_into(">HH", data, at + 5, 20000, 20000)  # SOF0: height, width
    return bytes(data)


def _png_bomb() -> bytes:
    ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\x00" * 20001 * 64)  # a few rows; the rest would be "inflated"
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", ihdr)
        + _png_chunk(b"IDAT", idat)
        + _png_chunk(b"IEND", b"")
    )


def _webp_bomb() -> bytes:
    img = _frame(8, 8)
    data = bytearray(_encode(".webp", cv2.merge([img, img, img]), [cv2.IMWRITE_WEBP_QUALITY, 101]))
    assert data[12:16] == b"VP8L"
    bits = (16000 - 1) | ((16000 - 1) << 14)
    struct.pack_into("<I", data, 21, bits)
    return bytes(data)


@pytest.mark.parametrize("make", [_jpeg_bomb, _png_bomb, _webp_bomb])
def test_decompression_bombs_are_refused_from_the_header(make) -> None:
    data = make()
    t0 = time.perf_counter()
    with pytest.raises(errors.TooManyPixels) as exc:
        decode_grey(data)
    assert time.perf_counter() - t0 < 0.05
    assert exc.value.width * exc.value.height > 64_000_000
    assert exc.value.http_status == 413


def test_pixel_limit_applies_to_real_sizes() -> None:
    data = _encode(".jpg", _frame(100, 100))
    with pytest.raises(errors.TooManyPixels):
        decode_grey(data, max_pixels=9_999)
    assert decode_grey(data, max_pixels=10_000).shape == (100, 100)


def test_jpeg_with_trailing_bytes_after_eoi_is_accepted() -> None:
    data = _encode(".jpg", _frame()) + b"\x00trailer"
    assert decode_grey(data).shape == (48, 64)


def test_errors_form_one_hierarchy() -> None:
    for cls in (
        errors.NotAnImage,
        errors.TruncatedImage,
        errors.ImageTooLarge,
        errors.TooManyPixels,
        errors.UnsupportedImageType,
        errors.TooManyScans,
    ):
        assert issubclass(cls, errors.ImageError)
        assert issubclass(cls, errors.VisionError)
        assert cls.http_status in (413, 415, 422)


@pytest.mark.parametrize(
    "params",
    [
        [cv2.IMWRITE_JPEG_QUALITY, 92],
        [cv2.IMWRITE_JPEG_QUALITY, 92, cv2.IMWRITE_JPEG_PROGRESSIVE, 1],
        [cv2.IMWRITE_JPEG_QUALITY, 80, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, 0x111111],  # 4:4:4
        [cv2.IMWRITE_JPEG_QUALITY, 80, cv2.IMWRITE_JPEG_RST_INTERVAL, 4],
    ],
    ids=["baseline-420", "progressive", "444", "restart-markers"],
)
@pytest.mark.parametrize("colour", [False, True], ids=["grey", "colour"])
def test_turbojpeg_decode_gives_opencvs_pixels(params, colour) -> None:
    # decode_grey takes TurboJPEG for full-size JPEGs; it must be a drop-in for OpenCV's.
    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur(rng.integers(0, 256, (120, 200), dtype=np.uint8), (5, 5), 0)
    src = cv2.merge([img, np.roll(img, 7, axis=1), img[::-1]]) if colour else img
    data = _encode(".jpg", src, params)
    want = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    got = decode_grey(data)
    assert got.shape == want.shape and got.flags.c_contiguous
    assert np.array_equal(got, want)


@skip_unless("luxapose", "small_blob.jpg")
def test_turbojpeg_decode_of_a_real_phone_frame_gives_opencvs_pixels() -> None:
    data = (LUXAPOSE / "small_blob.jpg").read_bytes()
    want = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(decode_grey(data), want)


def test_corrupt_entropy_data_decodes_or_is_refused_cleanly() -> None:
    # Bit flips inside the scan (headers and EOI intact): libjpeg recovers with a warning, as
    # OpenCV did; whatever happens it is a grey frame of the stated size or NotAnImage.
    data = bytearray(_encode(".jpg", _frame(240, 320), [cv2.IMWRITE_JPEG_QUALITY, 90]))
    scan_at = data.index(b"\xff\xda") + 64  # past the SOS header
    rng = np.random.default_rng(5)
    for _ in range(40):
        bad = bytearray(data)
        for at in rng.integers(scan_at, len(bad) - 2, 8):
            bad[at] ^= 1 << int(rng.integers(0, 8))
        try:
            grey = decode_grey(bytes(bad))
        except errors.NotAnImage:
            continue
        assert grey.shape == (240, 320) and grey.dtype == np.uint8


# --------------------------------------------------------------------------- scan bombs


def _no_decoder(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make both decoders fail the test if reached: a refusal must come before any decode."""

    def reached(*_a, **_k):
        raise AssertionError("a decoder was called")

    monkeypatch.setattr("server.vision.decode.simplejpeg.decode_jpeg", reached)
    monkeypatch.setattr("server.vision.decode.cv2.imdecode", reached)


@pytest.mark.parametrize("repeats", [11, 3000])
def test_scan_bomb_is_refused_from_its_markers(monkeypatch, repeats) -> None:
    # Issue 13: a progressive JPEG whose last scan is repeated passed every header check and
    # cost ~20 ms of decoding per scan at 12 MP (107 kB: 22.6 s), before its 422.
    data = scan_bomb(repeats=repeats)
    _no_decoder(monkeypatch)
    t0 = time.process_time()
    with pytest.raises(errors.TooManyScans) as exc:
        decode_grey(data)
    assert time.process_time() - t0 < 1.0
    assert exc.value.limit == DEFAULT_MAX_SCANS and exc.value.http_status == 422
    with pytest.raises(errors.TooManyScans):
        probe(data, max_scans=6 + repeats - 1)
    assert probe(data, max_scans=6 + repeats).scans == 6 + repeats


@pytest.mark.parametrize(("colour", "scans"), [(False, 6), (True, 10)])
def test_standard_progressive_jpegs_are_counted_and_decode(colour, scans) -> None:
    data = progressive_jpeg(240, 320, colour)
    info = probe(data)
    assert (info.variant, info.scans) == ("progressive", scans)
    assert decode_grey(data).shape == (240, 320)
    assert probe(_encode(".jpg", _frame())).scans == 1  # baseline grey: one scan


def test_scans_are_counted_past_a_fake_eoi_in_a_segment() -> None:
    # A comment between scans holding FF D9 must not end the count: the walk skips segment
    # payloads by their length, as libjpeg does, so the decoder's scans are the ones counted.
    data = scan_bomb(240, 320, repeats=40)
    at = data.rfind(b"\xff\xda")
    com = b"\xff\xfe" + (2 + 4).to_bytes(2, "big") + b"\xff\xd9\xff\xd9"
    first = data.find(b"\xff\xda", data.find(b"\xff\xda") + 2)
    hidden = data[:first] + com + data[first:]
    with pytest.raises(errors.TooManyScans):
        probe(hidden)
    assert probe(hidden, max_scans=1000).scans == 46
    assert at > 0


def test_an_image_appended_after_eoi_is_not_counted() -> None:
    # MPF files (gain maps, depth maps) and motion photos append data after the primary EOI;
    # the decoder stops at that EOI, and so does the count.
    data = progressive_jpeg(48, 64) + scan_bomb(48, 64, repeats=100)
    assert probe(data).scans == 6
    assert decode_grey(data).shape == (48, 64)


@pytest.mark.parametrize(
    "data",
    [
        b"\xff\xd8" + b"\xff" * 30_000_000 + b"\xd9",  # fill bytes
        b"\xff\xd8" + b"\xff\xfe\x00\x02" * 7_000_000 + b"\xff\xd9",  # empty comments
    ],
    ids=["fill-bytes", "empty-segments"],
)
def test_marker_floods_are_refused_without_a_byte_loop(data) -> None:
    # Found with the scan bomb: the header walk stepped through fill bytes and segments in
    # Python, 6 s for 30 MB of fill bytes and 9 s for 7 million empty comments.
    t0 = time.process_time()
    with pytest.raises(errors.NotAnImage):
        probe(data)
    assert time.process_time() - t0 < 1.0


def test_segment_cap_counts_the_segments_between_scans_too() -> None:
    data = progressive_jpeg(48, 64)
    first = data.find(b"\xff\xda", data.find(b"\xff\xda") + 2)
    flood = data[:first] + b"\xff\xfe\x00\x02" * MAX_JPEG_SEGMENTS + data[first:]
    with pytest.raises(errors.NotAnImage, match="marker segments"):
        probe(flood)
    ok = data[:first] + b"\xff\xfe\x00\x02" * 100 + data[first:]
    assert probe(ok).scans == 6
