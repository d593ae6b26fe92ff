"""OneLamp frame pipeline: upload bytes -> grey frame -> lamp features
(docs/algorithms.md#frame-pipeline).

Plain arrays in, frozen dataclasses out; nothing here imports the web, database or settings
layers. The service calls, in order::

    grey = decode_grey(data, max_bytes=..., max_pixels=...)      # raises ImageError subclasses
    features = extract_lamps(grey, row_time_s=..., exposure_s=..., rolling_axis=None,
                             expected=[...registered signals...])
    features.lamps[0].center_px, .ellipse, .beacon_px, .signal.as_dict(), .decode_score

Stages: :mod:`.decode` (header-checked decoding), :mod:`.roi` (Cheng's virtual-grid ROI
search on a sparse sample), :mod:`.shape` (gap closing, outer contour, sub-pixel ellipse,
beacon), :mod:`.stripes` (stripe direction, row profile, PWM and ITF decoding),
:mod:`.pipeline` (orchestration, frame-level clean-up, timings), :mod:`.turn` (frames
stored turned by 90 degrees, seen in the sensor grid).
"""

from .decode import (
    DEFAULT_MAX_BYTES,
    DEFAULT_MAX_PIXELS,
    DEFAULT_MAX_SCANS,
    ImageInfo,
    decode_grey,
    probe,
)
from .ellipse import EllipseFit, fit_ellipse
from .errors import (
    ImageError,
    ImageTooLarge,
    NotAnImage,
    TooManyPixels,
    TooManyScans,
    TruncatedImage,
    UnsupportedImageType,
    VisionError,
)
from .pipeline import FrameFeatures, LampFeatures, RejectedBlob, extract_lamps
from .roi import Roi, RoiSearch, find_rois
from .stripes import ITF_PATTERNS, ItfParams, ItfSignal, PwmSignal, itf_packet_bits
from .turn import Turn, sensor_views

__all__ = [
    "DEFAULT_MAX_BYTES",
    "DEFAULT_MAX_PIXELS",
    "DEFAULT_MAX_SCANS",
    "ITF_PATTERNS",
    "EllipseFit",
    "FrameFeatures",
    "ImageError",
    "ImageInfo",
    "ImageTooLarge",
    "ItfParams",
    "ItfSignal",
    "LampFeatures",
    "NotAnImage",
    "PwmSignal",
    "RejectedBlob",
    "Roi",
    "RoiSearch",
    "TooManyPixels",
    "TooManyScans",
    "TruncatedImage",
    "Turn",
    "UnsupportedImageType",
    "VisionError",
    "decode_grey",
    "extract_lamps",
    "find_rois",
    "fit_ellipse",
    "itf_packet_bits",
    "probe",
    "sensor_views",
]
