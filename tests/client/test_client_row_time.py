"""calibrate_row_time (multipart frames + meta), add_reference with a frame, and
``onelamp cameras row-time``, against the scripted fake server."""

from __future__ import annotations

import asyncio
import email
import email.policy
import json
from pathlib import Path

import httpx
from typer.testing import CliRunner

from client import OneLampClient, Reference, cli
from client.models import RowTimeCalibration

JPEG = b"\xff\xd8\xff\xe0" + b"\x00" * 16
PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 16
RESULT = {
    "camera_id": "phone",
    "row_time_s": 2.1063e-05,
    "standard_error_s": 4.3e-08,
    "relative_standard_error": 0.002,
    "spread_standard_error_s": 2.7e-08,
    "resolution_floor_s": 4.3e-08,
    "initial_row_time_s": 2.1666e-05,
    "relative_change": -0.0278,
    "frequencies_hz": [2000.0, 2500.0],
    "max_error": 0.058,
    "lamps_used": 1,
    "frames_used": 1,
    "lamps": [
        {"frame": 0, "center_px": [10.0, 20.0], "decode_score": 0.9, "used": True},
        {"frame": 1, "center_px": [30.0, 40.0], "decode_score": 0.0, "reason": "no-signal"},
    ],
    "frames": [
        {
            "index": 0,
            "filename": "a.jpg",
            "width": 800,
            "height": 600,
            "turned": False,
            "lamps_found": 1,
            "lamps_decoded": 1,
            "lamps_used": 1,
            "median_ratio": 0.972,
        },
        {
            "index": 1,
            "filename": "b.png",
            "width": 600,
            "height": 800,
            "turned": True,
            "lamps_found": 1,
            "lamps_decoded": 0,
            "lamps_used": 0,
            "median_ratio": None,
        },
    ],
    "previous": {"row_time_s": 2.1666e-05},
    "applied": True,
    "version": 4,
    "calibrated_at": "2026-01-01T00:00:00Z",
    "added_by_a_newer_server": 1,
}
CAMERA = {"camera_id": "phone", "width": 800, "height": 600, "fx": 1, "fy": 1, "cx": 0, "cy": 0}


def _parts(request: httpx.Request) -> list[email.message.EmailMessage]:
    head = f"Content-Type: {request.headers['Content-Type']}\r\n\r\n".encode()
    message = email.message_from_bytes(head + request.content, policy=email.policy.HTTP)
    assert message.is_multipart()
    return list(message.iter_parts())  # type: ignore[attr-defined]


def test_calibrate_row_time_sends_every_frame_and_the_meta(fake, onelamp, tmp_path) -> None:
    fake.reply(200, RESULT, headers={"ETag": '"4"'})
    frame = tmp_path / "f1.jpg"
    frame.write_bytes(JPEG)
    result = onelamp.calibrate_row_time(
        "phone", [PNG, frame], building_id="lab", max_error=0.05, if_match='"3"'
    )
    request = fake.last
    assert (request.method, request.url.path) == ("POST", "/v1/cameras/phone/row-time:calibrate")
    assert request.headers["If-Match"] == '"3"'
    assert "Idempotency-Key" not in request.headers
    parts = _parts(request)
    names = [p.get_param("name", header="content-disposition") for p in parts]
    assert names == ["meta", "image", "image"]
    assert json.loads(parts[0].get_content()) == {
        "apply": True,
        "building_id": "lab",
        "max_error": 0.05,
    }
    assert [p.get_content_type() for p in parts[1:]] == ["image/png", "image/jpeg"]
    assert parts[2].get_filename() == "f1.jpg"
    assert isinstance(result, RowTimeCalibration) and result.etag == '"4"'
    assert result.row_time_s == 2.1063e-05 and result.relative_change == -0.0278
    assert result.lamps[1].reason == "no-signal" and not result.lamps[1].used


def test_a_dry_run_with_explicit_frequencies_needs_no_if_match(fake, onelamp) -> None:
    fake.reply(200, {**RESULT, "applied": False})
    result = onelamp.calibrate_row_time(
        "phone", [JPEG], frequencies_hz=(2000, 2500), initial_row_time_s=2e-5, apply=False
    )
    assert "If-Match" not in fake.last.headers and not result.applied
    meta = json.loads(_parts(fake.last)[0].get_content())
    assert meta == {"apply": False, "frequencies_hz": [2000, 2500], "initial_row_time_s": 2e-5}


def test_the_async_client_calibrates_too(fake, async_onelamp) -> None:
    async def scenario() -> RowTimeCalibration:
        async with async_onelamp as onelamp:
            return await onelamp.calibrate_row_time("phone", [JPEG], building_id="lab", apply=False)

    fake.reply(200, RESULT, headers={"ETag": '"4"'})
    result = asyncio.run(scenario())
    assert result.etag == '"4"' and fake.last.url.path == "/v1/cameras/phone/row-time:calibrate"


def test_add_reference_with_a_frame_sends_the_route_s_meta(fake, onelamp) -> None:
    """The frame form's meta is the reference without the features the server measures."""
    answer = {
        "reference_id": "ref-1",
        "building_id": "lab",
        "lamp_id": "L-017",
        "camera_id": "phone",
        "receiver_position": {"x": 0.2, "y": 0.3, "z": 0.0},
        "center_px": [1.0, 2.0],
        "beacon_px": [3.0, 4.0],
        "rotated_from": "ref-0",
    }
    fake.reply(201, answer)
    reference = Reference(
        camera_id="phone", receiver_position={"x": 0.2, "y": 0.3, "z": 0.0}, rotated_from="ref-0"
    )
    out = onelamp.add_reference("lab", "L-017", reference, image=PNG)
    parts = {p.get_param("name", header="content-disposition"): p for p in _parts(fake.last)}
    assert set(parts) == {"image", "meta"}
    assert json.loads(parts["meta"].get_content()) == {
        "camera_id": "phone",
        "receiver_position": {"x": 0.2, "y": 0.3, "z": 0.0},
        "rotated_from": "ref-0",
    }
    assert parts["image"].get_content_type() == "image/png"
    assert out.center_px is not None and list(out.center_px) == [1.0, 2.0]


def _run(fake, *args: str):
    def factory(url: str, key: str | None) -> OneLampClient:
        return OneLampClient(url, key, transport=httpx.MockTransport(fake), max_retries=0)

    env = {"ONELAMP_URL": None, "ONELAMP_API_KEY": None, "ONELAMP_ADMIN_KEY": None}
    return CliRunner().invoke(cli.app, list(args), obj=factory, env=env)


def test_cli_camera_row_time(fake, tmp_path: Path) -> None:
    frames = []
    for i in range(2):
        frames.append(tmp_path / f"f{i}.jpg")
        frames[-1].write_bytes(JPEG)
    fake.reply(200, CAMERA, headers={"ETag": '"3"'}).reply(200, RESULT, headers={"ETag": '"4"'})
    result = _run(fake, "cameras", "row-time", *map(str, frames), "--camera", "phone",
                  "--building", "lab")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert [r.url.path for r in fake.requests] == [
        "/v1/cameras/phone",
        "/v1/cameras/phone/row-time:calibrate",
    ]
    assert fake.last.headers["If-Match"] == '"3"'
    assert "row time 21.0630 µs ± 0.0430 µs" in result.stdout and "-2.78%" in result.stdout
    assert "left out (no-signal)" in result.stdout and "stored on the profile" in result.stdout

    fake.reply(200, {**RESULT, "applied": False})
    dry = _run(fake, "cameras", "row-time", str(frames[0]), "--camera", "phone",
               "--frequency", "2000", "--frequency", "2500", "--dry-run", "--json")  # fmt: skip
    assert dry.exit_code == 0, dry.output
    assert "If-Match" not in fake.last.headers
    meta = json.loads(_parts(fake.last)[0].get_content())
    assert meta == {"apply": False, "frequencies_hz": [2000.0, 2500.0]}
    assert json.loads(dry.stdout)["row_time_s"] == RESULT["row_time_s"]

    assert _run(fake, "cameras", "row-time", str(frames[0]), "--camera", "phone").exit_code == 2
    fake.problem(422, "calibration-rejected")
    failed = _run(fake, "cameras", "row-time", str(frames[0]), "--camera", "phone",
                  "--building", "lab", "--dry-run")  # fmt: skip
    assert failed.exit_code == 1 and "detail of calibration-rejected" in failed.stderr
