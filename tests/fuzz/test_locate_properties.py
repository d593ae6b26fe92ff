"""Property-based ``/v1/locate`` bodies (hypothesis): edge values inside and just outside the
schema's bounds never give a 5xx (issue 13, defect 5).

schemathesis's default strategies rarely reach the numbers that break geometry: axes of
1e-100 px, an ellipse 1e6 times longer than wide, distortion of ±1000, pitch exactly 90°,
several lamps at once. These strategies draw every field of the body, with each number from a
mix of the schema's ends, tiny and huge magnitudes, and ordinary values, against a lab whose
lamps are calibrated for every algorithm.

Bounded for CI: ``ONELAMP_LOCATE_EXAMPLES`` bodies (default 150, derandomized so a run
reproduces). The 10,000-body run of the issue's target::

    ONELAMP_LOCATE_EXAMPLES=10000 .venv/bin/python -m pytest tests/fuzz/test_locate_properties.py -q
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.api.bodies import CAMERA, ITF_LAMP, PWM_LAMP, REFERENCES, make_lab
from tests.api.features import observation
from tests.reliability.helpers import app_client, migrate

EXAMPLES = int(os.environ.get("ONELAMP_LOCATE_EXAMPLES", "150"))

# Magnitudes that broke the algorithms (issue 13), and the ends of the ranges.
_SPECIAL = [0.0, 5e-324, 1e-300, 1e-100, 1e-12, 1e-6, 0.5, 1.0, 1e3, 1e5, 1e12]


def numbers(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Floats in ``[lo, hi]`` with the ends, tiny and huge magnitudes of either sign favoured."""
    special = sorted({v for s in _SPECIAL for v in (s, -s) if lo <= v <= hi} | {lo, hi})
    return st.one_of(
        st.sampled_from(special),
        st.floats(lo, hi, allow_nan=False, allow_infinity=False),
        st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: v * 1e-6),
    )


PIXEL = numbers(-1e5, 1e5)
pixel_pair = st.lists(PIXEL, min_size=2, max_size=2)


@st.composite
def ellipses(draw: st.DrawFn) -> dict[str, Any]:
    major = draw(st.one_of(numbers(1e-300, 1e5), st.floats(0.5, 5000.0)))
    ratio = draw(st.one_of(st.sampled_from([1.0, 1e-6, 1e-12, 1e-100]), st.floats(0.0, 1.0)))
    minor = major * ratio if major * ratio > 0 else major
    return {
        "center_px": draw(pixel_pair),
        "major_px": major,
        "minor_px": minor,
        "angle_deg": draw(numbers(-360, 360)),
    }


def _real_observation(lamp: dict[str, Any]) -> st.SearchStrategy[dict[str, Any]]:
    """A consistent observation of ``lamp`` from a random pose below it, so that bodies also
    reach the algorithms' success paths."""
    receiver = st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-0.5, 1.5))
    euler = st.tuples(st.floats(-180, 180), st.floats(-60, 60), st.floats(-60, 60))
    by = st.sampled_from(["lamp_id", "signal"])
    return st.builds(lambda r, e, b: _seen(lamp, r, e, b), receiver, euler, by)


def _seen(lamp: dict[str, Any], receiver: Any, euler: Any, by: str) -> dict[str, Any]:
    try:
        return observation(lamp, receiver, euler, by=by)
    except (ValueError, ArithmeticError):  # the lamp is not in front of the camera
        below = (lamp["position"]["x"], lamp["position"]["y"], 0.0)
        return observation(lamp, below, (0.0, 0.0, 0.0), by=by)


@st.composite
def observations(draw: st.DrawFn, lamp: dict[str, Any]) -> dict[str, Any]:
    obs = dict(draw(_real_observation(lamp)))
    # Replace any subset of the features by edge values, or drop them.
    if draw(st.booleans()):
        obs["center_px"] = draw(pixel_pair)
    choice = draw(st.sampled_from(["keep", "edge", "drop"]))
    if choice == "edge":
        obs["ellipse"] = draw(ellipses())
    elif choice == "drop":
        obs.pop("ellipse", None)
    choice = draw(st.sampled_from(["keep", "edge", "centre", "drop"]))
    if choice == "edge":
        obs["beacon_px"] = draw(pixel_pair)
    elif choice == "centre":
        obs["beacon_px"] = list(obs["center_px"])
    elif choice == "drop":
        obs.pop("beacon_px", None)
    choice = draw(st.sampled_from(["keep", "edge", "drop"]))
    if choice == "edge":
        obs["rss"] = draw(numbers(1e-300, 1e12))
    elif choice == "drop":
        obs.pop("rss", None)
    if draw(st.booleans()):
        obs["decode_score"] = draw(numbers(0.0, 1.0))
    return obs


def orientations() -> st.SearchStrategy[dict[str, Any]]:
    angle = st.one_of(
        st.sampled_from([0.0, 90.0, -90.0, 180.0, 89.999999, 720.0, -720.0]), numbers(-720, 720)
    )
    euler = st.builds(
        lambda y, p, r: {"euler_deg": {"yaw": y, "pitch": p, "roll": r}}, angle, angle, angle
    )
    quat = st.lists(numbers(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda q: sum(c * c for c in q) > 1e-6
    )
    unit = quat.map(lambda q: {"quaternion": [c / math.sqrt(sum(x * x for x in q)) for c in q]})
    return st.one_of(euler, unit)


@st.composite
def inline_cameras(draw: st.DrawFn) -> dict[str, Any]:
    cam = {k: v for k, v in CAMERA.items() if k != "camera_id"}
    if draw(st.booleans()):
        cam["fx"] = draw(numbers(1e-12, 1e6).filter(lambda v: v > 0))
        cam["fy"] = draw(st.sampled_from([cam["fx"], CAMERA["fy"]]))
    if draw(st.booleans()):
        cam["cx"], cam["cy"] = draw(pixel_pair)
    n = draw(st.sampled_from([0, 2, 4, 5, 8, 12, 14]))
    cam["distortion"] = draw(st.lists(numbers(-1e3, 1e3), min_size=n, max_size=n))
    return cam


@st.composite
def locate_bodies(draw: st.DrawFn) -> dict[str, Any]:
    lamps = draw(st.sampled_from([[ITF_LAMP], [PWM_LAMP], [ITF_LAMP, PWM_LAMP]]))
    body: dict[str, Any] = {
        "building_id": "lab",
        "observations": [draw(observations(lamp)) for lamp in lamps],
        "algorithm": draw(
            st.sampled_from(
                [
                    "auto",
                    "all",
                    "beacon-linear",
                    "ellipse-pinhole",
                    "rss-aoa",
                    "conic-pose",
                    "fused-range",
                    "multi-lamp",
                ]
            )
        ),
        "mode": draw(st.sampled_from(["paper", "best"])),
    }
    if draw(st.booleans()):
        body["camera_id"] = CAMERA["camera_id"]
    else:
        body["camera"] = draw(inline_cameras())
    if draw(st.integers(0, 4)):
        body["orientation"] = draw(orientations())
    if draw(st.booleans()):
        body["receiver_height_m"] = draw(numbers(-1e3, 1e4))
    if draw(st.booleans()):
        body["options"] = {
            "scale_with_height": draw(st.booleans()),
            "imu_derotation": draw(st.booleans()),
        }
    if draw(st.booleans()):
        keys = ["pixel_px", "axis_px", "tilt_deg", "yaw_deg", "rss_rel", "receiver_height_m"]
        highs = [1e3, 1e3, 90, 180, 10, 100]
        body["sigmas"] = {
            k: draw(numbers(0.0, hi))
            for k, hi in zip(keys, highs, strict=True)
            if draw(st.booleans())
        }
    if draw(st.integers(0, 3)) == 0:
        body["level"] = draw(st.sampled_from([0, 1, -50, 200]))
    return body


@contextlib.contextmanager
def calibrated_lab(url: str) -> Iterator[TestClient]:
    """The lab building on a fresh database at ``url``, its ITF lamp Chen-calibrated, without
    rate limits (the sweep sends thousands of bodies)."""
    migrate(url)
    with app_client(url, rate_limit_enabled=False, max_observations=64) as c:
        make_lab(c)
        cal = {
            "building_id": "lab",
            "lamp_id": "L-017",
            "camera_id": CAMERA["camera_id"],
            "references": REFERENCES,
        }
        assert c.post("/v1/calibrations", json=cal).status_code == 201
        yield c


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    with calibrated_lab(f"sqlite:///{tmp_path_factory.mktemp('props') / 'onelamp.sqlite3'}") as c:
        yield c


def check_locate(client: TestClient, body: dict[str, Any]) -> None:
    """No 5xx; a 4xx is a problem document; a 200 has finite numbers."""
    r = client.post("/v1/locate", json=body)
    assert r.status_code < 500, (r.status_code, r.text, body)
    if r.status_code >= 400:
        assert r.headers["content-type"].startswith("application/problem+json"), r.text
        return
    out = r.json()
    for est in out["estimates"]:
        assert all(math.isfinite(est["position"][k]) for k in "xyz"), (est, body)


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,
)
@given(body=locate_bodies())
def test_locate_never_answers_5xx(lab: TestClient, body: dict[str, Any]) -> None:
    check_locate(lab, body)
