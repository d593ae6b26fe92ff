"""Survey workflow methods beyond the request table: the multipart calibration upload, and
the ``survey``, ``rss`` and ``camera`` commands of the ``onelamp`` CLI."""

from __future__ import annotations

import email
import email.policy
import json
from pathlib import Path

import httpx
from typer.testing import CliRunner

import client.cli as cli
from client import OneLampClient

PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 16
JPEG = b"\xff\xd8\xff\xe0" + b"\x00" * 16
CALIBRATION = {
    "camera_id": "phone", "width": 800, "height": 600, "fx": 700.1, "fy": 705.0, "cx": 396.0,
    "cy": 303.3, "distortion": [-0.14, 0.05, 0.0, 0.0, 0.07], "reprojection_error_px": 0.05,
    "stddev_px": {"fx": 0.5, "fy": 0.5, "cx": 0.3, "cy": 0.3}, "views_used": 2,
    "views": [{"index": 0, "found": True, "corners": 54}, {"index": 1, "found": True, "corners": 54}],
    "coverage": 0.4, "max_tilt_deg": 30.0, "tilt_direction_spread_deg": 60.0,
    "previous": {"fx": 1.0}, "applied": True, "version": 4, "calibrated_at": "2026-01-01T00:00:00Z",
}  # fmt: skip
META = {"columns": 9, "rows": 6, "square_size_m": 0.025}
STATS = {"median": 0.05, "p90": 0.2, "rms": 0.1, "max": 0.3}
FIT = {
    "building_id": "lab", "lamp_id": "L-1", "form": "optical", "applied": True,
    "rss_model": {"form": "optical", "a": 1.0, "lambertian_order": 1.0, "receiver_exponent": 1.0},
    "parameters": {"a": {"value": 1.0}, "receiver_exponent": {"value": 1.0, "fixed": True}},
    "notes": ["receiver_exponent held at 1"],
    "fit": {"rows": 7, "rms_residual_log": 0.1, "distance_error_m": STATS, "relative_distance_error": STATS},
    "validation": {"rows": 3, "rms_residual_log": 0.1, "distance_error_m": STATS, "relative_distance_error": STATS},
    "lamp_version": 5, "lamp_db_version": "v3", "fitted_at": "2026-01-01T00:00:00Z",
}  # fmt: skip


def test_calibrate_camera_sends_every_image_part_and_the_meta(fake, onelamp, tmp_path) -> None:
    fake.reply(200, CALIBRATION, headers={"ETag": '"4"'})
    frame = tmp_path / "view1.jpg"
    frame.write_bytes(JPEG)
    result = onelamp.calibrate_camera("phone", [PNG, frame], META, if_match='"3"')
    request = fake.last
    assert (request.method, request.url.path) == ("POST", "/v1/cameras/phone/intrinsics:calibrate")
    assert request.headers["If-Match"] == '"3"'
    head = f"Content-Type: {request.headers['Content-Type']}\r\n\r\n".encode()
    message = email.message_from_bytes(head + request.content, policy=email.policy.HTTP)
    parts = list(message.iter_parts())  # type: ignore[attr-defined]
    names = [p.get_param("name", header="content-disposition") for p in parts]
    assert names == ["meta", "image", "image"]
    assert json.loads(parts[0].get_content()) == META
    assert [p.get_content_type() for p in parts[1:]] == ["image/png", "image/jpeg"]
    assert parts[2].get_filename() == "view1.jpg"
    assert result.fx == 700.1 and result.etag == '"4"' and result.views_used == 2


def _run(fake, *args: str):
    def factory(url: str, key: str | None) -> OneLampClient:
        return OneLampClient(url, key, transport=httpx.MockTransport(fake), max_retries=0)

    env = {"ONELAMP_URL": None, "ONELAMP_API_KEY": None, "ONELAMP_ADMIN_KEY": None}
    return CliRunner().invoke(cli.app, list(args), obj=factory, env=env)


def test_survey_check_prints_issues_and_exits_1_on_errors(fake) -> None:
    report = {
        "building_id": "lab", "lamp_db_version": "v1", "ok": False, "lamps": 2,
        "cameras": [], "parameters": {}, "counts": {"error": 1, "warning": 0},
        "issues": [{"kind": "pwm-ambiguous", "severity": "error", "lamp_ids": ["A", "B"],
                    "detail": "A and B are within the decode tolerances"}],
        "algorithms": [],
    }  # fmt: skip
    fake.reply(200, report)
    result = _run(fake, "survey", "check", "lab", "--receiver-height", "1.5")
    assert result.exit_code == 1
    assert "pwm-ambiguous" in result.stdout and "A, B" in result.stdout
    assert fake.last.url.path == "/v1/buildings/lab/survey:check"
    assert fake.last.url.params["receiver_height_m"] == "1.5"
    fake.reply(200, {**report, "ok": True, "issues": []})
    assert _run(fake, "survey", "check", "lab", "--json").exit_code == 0


def test_survey_export_to_a_file(fake, tmp_path: Path) -> None:
    fake.reply(200, content=b"lamp_id,level\nL-1,0\n", headers={"Content-Type": "text/csv"})
    out = tmp_path / "lamps.csv"
    result = _run(fake, "survey", "export", "lab", "--format", "csv", "-o", str(out))
    assert result.exit_code == 0, result.output
    assert out.read_text() == "lamp_id,level\nL-1,0\n"
    assert dict(fake.last.url.params) == {"format": "csv", "crs": "local"}


def test_rss_fit_splits_holds_out_and_sends_the_lamps_etag(fake, tmp_path: Path) -> None:
    survey = tmp_path / "survey.csv"
    lines = ["x,y,z,rss,tilt_deg,tilt_azimuth_deg"] + [
        f"{i},0,0.5,{10 + i},15,90" for i in range(10)
    ]
    survey.write_text("\n".join(lines) + "\n")
    lamp = {"lamp_id": "L-1", "level": 0, "position": {"x": 0, "y": 0, "z": 3},
            "modulation": {"scheme": "pwm", "frequency_hz": 1000, "duty": 0.5}}  # fmt: skip
    fake.reply(200, lamp, headers={"ETag": '"5"'}).reply(200, FIT)
    result = _run(fake, "rss", "fit", "lab", "L-1", str(survey), "--holdout", "0.3", "--seed", "2")
    assert result.exit_code == 0, result.output
    sent = json.loads(fake.last.content)
    assert fake.last.headers["If-Match"] == '"5"'
    assert len(sent["rows"]) == 7 and len(sent["validation_rows"]) == 3
    assert sent["rows"][0]["tilt"] == {"angle_deg": 15.0, "azimuth_deg": 90.0}
    assert {r["rss"] for r in sent["rows"] + sent["validation_rows"]} == {
        10.0 + i for i in range(10)
    }
    assert "held-out: 3 rows, range error median 0.050 m, p90 0.200 m" in result.stdout
    assert "(fixed)" in result.stdout and "note: receiver_exponent" in result.stdout

    fake.reply(200, {**FIT, "applied": False})
    dry = _run(fake, "rss", "fit", "lab", "L-1", str(survey), "--dry-run")
    assert dry.exit_code == 0 and "If-Match" not in fake.last.headers
    assert json.loads(fake.last.content)["apply"] is False
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z,rss\n1,2,,4\n")
    assert _run(fake, "rss", "fit", "lab", "L-1", str(bad)).exit_code == 2


def test_camera_calibrate_uploads_the_views(fake, tmp_path: Path) -> None:
    views = []
    for i in range(2):
        views.append(tmp_path / f"v{i}.png")
        views[-1].write_bytes(PNG)
    camera = {"camera_id": "phone", "width": 800, "height": 600, "fx": 1, "fy": 1, "cx": 0, "cy": 0}
    fake.reply(200, camera, headers={"ETag": '"3"'}).reply(200, CALIBRATION)
    result = _run(fake, "cameras", "calibrate", "phone", *map(str, views),
                  "--columns", "9", "--rows", "6", "--square", "0.025")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert fake.last.url.path == "/v1/cameras/phone/intrinsics:calibrate"
    assert fake.last.headers["If-Match"] == '"3"'
    assert "fx 700.10" in result.stdout and "RMS reprojection error 0.050 px" in result.stdout
