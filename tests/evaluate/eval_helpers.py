"""Helpers of the evaluator tests: a hand-built pinhole data set, the server's admin key.

The hand-built data set projects a level camera's view of one lamp through an ideal pinhole
(no simulator involved), so the errors the server must make are known in closed form: zero
without noise, and ``Z / f · |(δu, δv)|`` for ``ellipse-pinhole`` when only the lamp centre is
perturbed by ``(δu, δv)`` pixels (``P_C = Z · K⁻¹ [u, v, 1]ᵀ`` is linear in the centre, and the
range ``Z = f D / d`` does not see it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ADMIN_KEY = "eval-test-admin-key-0123456789-abcdefgh"

LAMP = (0.5, 0.5, 2.0)
DIAMETER_M = 0.14
FX = 1000.0
WIDTH, HEIGHT = 1280, 960
HEIGHTS = (2.0, 1.5)
GRID = (0.3, 0.5, 0.7)
YAWS = (0.0, 90.0, -150.0)


@dataclass(frozen=True)
class Synthetic:
    """A hand-built data set and what the server must answer for it."""

    root: Path
    building_id: str
    #: frame_id -> (height_m, |(δu, δv)| in px): ellipse-pinhole's horizontal error is
    #: height_m / FX * that.
    centre_noise_px: dict[str, tuple[float, float]]


def _rz(yaw_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def write_pinhole_dataset(
    root: Path,
    *,
    building_id: str,
    centre_noise_px: float = 0.0,
    seed: int = 0,
    images: bool = False,
) -> Synthetic:
    """Write scenario.json and truth.jsonl of 18 level poses under one lamp.

    Poses: a 3 × 3 grid at vertical distances 2.0 m and 1.5 m below the lamp, each with its
    own yaw (level camera: ``R_wc = Rz(yaw)``). The lamp's disc is parallel to the image plane,
    so it images as a circle of diameter ``f D / Z`` centred on the projected lamp centre.
    With ``images``, each frame also gets a blank 8 × 8 PNG (for the frame path's plumbing;
    there is no lamp in it).
    """
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    (root / "frames").mkdir(exist_ok=True)
    camera_id = f"{building_id}-cam"
    scenario = {
        "format": "onelamp-dataset/1",
        "name": building_id,
        "seed": seed,
        "created_by": "tests/evaluate",
        "building": {"building_id": building_id, "name": "Hand-built pinhole set"},
        "levels": [{"ordinal": 0, "short_name": "G", "elevation_m": 0.0}],
        "lamps": [
            {
                "lamp_id": "L-1",
                "level": 0,
                "position": dict(zip("xyz", LAMP, strict=True)),
                "diameter_m": DIAMETER_M,
                "modulation": {"scheme": "pwm", "frequency_hz": 2000.0, "duty": 0.5},
            }
        ],
        "camera": {
            "camera_id": camera_id,
            "width": WIDTH,
            "height": HEIGHT,
            "fx": FX,
            "fy": FX,
            "cx": (WIDTH - 1) / 2,
            "cy": (HEIGHT - 1) / 2,
            "distortion": [],
            "row_time_s": 2e-5,
            "exposure_s": 1e-4,
            "rolling_axis": "rows",
        },
        "calibration": None,
        "paper": {
            "reference": "Closed form",
            "algorithm": "ellipse-pinhole",
            "group_by": ["height_m"],
            "conditions": {"height_m=2.0": {"mean_cm": 0.25, "p90_cm": 0.5, "max_cm": 0.75}},
        },
        "algorithms": ["ellipse-pinhole"],
    }
    cx, cy = scenario["camera"]["cx"], scenario["camera"]["cy"]
    noise: dict[str, tuple[float, float]] = {}
    lines = []
    lamp = np.asarray(LAMP)
    i = 0
    for h in HEIGHTS:
        for y in GRID:
            for x in GRID:
                yaw = YAWS[i % len(YAWS)]
                centre = np.array([x, y, LAMP[2] - h])
                p_c = _rz(yaw).T @ (lamp - centre)  # camera frame (R_wc = Rz(yaw))
                u = FX * p_c[0] / p_c[2] + cx
                v = FX * p_c[1] / p_c[2] + cy
                d = FX * DIAMETER_M / p_c[2]
                du, dv = rng.normal(0.0, centre_noise_px, size=2) if centre_noise_px else (0, 0)
                frame_id = f"{i:06d}"
                noise[frame_id] = (h, math.hypot(du, dv))
                observed = [float(u + du), float(v + dv)]
                request = {
                    "building_id": building_id,
                    "camera_id": camera_id,
                    "observations": [
                        {
                            "lamp_id": "L-1",
                            "center_px": observed,
                            "ellipse": {
                                "center_px": observed,
                                "major_px": float(d),
                                "minor_px": float(d),
                                "angle_deg": 0.0,
                            },
                        }
                    ],
                    "orientation": {"euler_deg": {"yaw": yaw, "pitch": 0.0, "roll": 0.0}},
                    "receiver_height_m": None,
                    "algorithm": "auto",
                }
                file = None
                if images:
                    file = f"frames/{frame_id}.png"
                    (root / file).write_bytes(_blank_png())
                lines.append(
                    {
                        "frame_id": frame_id,
                        "file": file,
                        "condition": {"height_m": h},
                        "truth": {
                            "position": dict(zip("xyz", map(float, centre), strict=True)),
                            "euler_deg": {"yaw": yaw, "pitch": 0.0, "roll": 0.0},
                            "visible_lamps": ["L-1"],
                        },
                        "request": request,
                        "meta": {k: v for k, v in request.items() if k != "observations"},
                    }
                )
                i += 1
    (root / "scenario.json").write_text(json.dumps(scenario, indent=2), encoding="utf-8")
    (root / "truth.jsonl").write_text(
        "".join(json.dumps(line) + "\n" for line in lines), encoding="utf-8"
    )
    return Synthetic(root, building_id, noise)


def _blank_png() -> bytes:
    import cv2

    ok, data = cv2.imencode(".png", np.zeros((8, 8), dtype=np.uint8))
    assert ok
    return data.tobytes()
