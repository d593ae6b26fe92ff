"""Request examples for the OpenAPI document of the two locate routes.

Each example is a request a newcomer can send as it is to a fresh server, against the demo
building it seeds (``server/services/demo.py``): the features are what the demo camera
measures of the demo lamps from the pose the summary names. ``tests/api/test_locate_examples.py``
validates every example against its own schema in the document and sends it to a demo server.
"""

from __future__ import annotations

import json
from typing import Any

from server.services.demo import DEMO_BUILDING, DEMO_CAMERA

_LEVEL = {"euler_deg": {"yaw": 0, "pitch": 0, "roll": 0}}

# OpenAPI 3.1 Example Objects, by name (FastAPI's ``openapi_examples``).
LOCATE_EXAMPLES: dict[str, dict[str, Any]] = {
    "beacon": {
        "summary": "One lamp and its beacon: a level phone at (0.2, 0.3, 0.0) m",
        "description": "The demo's ITF lamp L-ITF-47 and its beacon, 2 m above the phone, as "
        "the README's first call. `all` returns every algorithm these features allow; the "
        "answer is `beacon-linear`'s.",
        "value": {
            "building_id": DEMO_BUILDING,
            "camera_id": DEMO_CAMERA,
            "observations": [
                {
                    "signal": {"scheme": "itf", "code": "47"},
                    "center_px": [2615.15, 1916.6],
                    "beacon_px": [2766.92, 1916.6],
                    "rss": 4.18e-6,
                    "ellipse": {
                        "center_px": [2615.15, 1916.6],
                        "major_px": 249.97,
                        "minor_px": 249.97,
                    },
                }
            ],
            "orientation": _LEVEL,
            "algorithm": "all",
        },
    },
    "two-lamps": {
        "summary": "Two lamps in view: a level phone at (1.5, 0.6, 0.0) m",
        "description": "Both demo lamps' centres, one named by its ITF code and one by its "
        "PWM frequency, with the phone's orientation: `multi-lamp`.",
        "value": {
            "building_id": DEMO_BUILDING,
            "camera_id": DEMO_CAMERA,
            "observations": [
                {"signal": {"scheme": "itf", "code": "47"}, "center_px": [294.0, 1380.95]},
                {
                    "signal": {"scheme": "pwm", "frequency_hz": 2000},
                    "center_px": [3865.0, 1380.95],
                },
            ],
            "orientation": _LEVEL,
            "algorithm": "multi-lamp",
        },
    },
}

# The multipart body of /v1/locate/frame: the image part cannot be shown, the meta part can.
FRAME_EXAMPLES: dict[str, dict[str, Any]] = {
    "demo-frame": {
        "summary": "The frame `onelamp demo-frame` renders, with the demo's camera",
        "description": "`image` is the JPEG file (`-F image=@demo-frame.jpg`); `meta` the "
        "locate request without observations, as JSON text. The answer is the phone's "
        "position, (0.2, 0.3, 0.0) m, and the `features` the pipeline measured.",
        "value": {
            "image": "demo-frame.jpg (binary)",
            "meta": json.dumps({"building_id": DEMO_BUILDING, "camera_id": DEMO_CAMERA}),
        },
    },
}
