"""End to end over real HTTP: uvicorn on 127.0.0.1, driven by OneLampClient.

Survey a building, register a camera, calibrate, then locate with each algorithm; and the
README's demo call against a service started the README's way.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from client import OneLampClient, PreconditionFailedError, UnknownLampError
from tests.api.bodies import CAMERA, ITF_LAMP, PWM_LAMP
from tests.api.features import observation, orientation

# Each starts uvicorn (and the README demo installs nothing but migrates and seeds): seconds.
pytestmark = [pytest.mark.e2e, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[2]
ADMIN = "e2e-admin-key-abcdefghijklmnop-0123"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serve_command() -> list[str]:
    script = Path(sys.executable).with_name("onelamp")
    return [str(script)] if script.exists() else [sys.executable, "-m", "client.cli"]


def _start(env_extra: dict[str, str], *args: str) -> Iterator[str]:
    port = _free_port()
    # The service is configured by its environment alone; start from a clean ONELAMP_ slate.
    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    env.update({"ONELAMP_ADMIN_KEY": ADMIN, **env_extra})
    proc = subprocess.Popen(
        [*_serve_command(), "serve", "--port", str(port), *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(f"server exited: {proc.stdout.read() if proc.stdout else ''}")
            try:
                if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.2)
        else:
            raise RuntimeError("server did not become ready")
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture
def server_url(database_url: str, tmp_path: Path) -> Iterator[str]:
    yield from _start(
        {"ONELAMP_DATABASE_URL": database_url, "ONELAMP_DATA_DIR": str(tmp_path)}, "--no-demo"
    )


def test_survey_calibrate_and_locate_with_every_algorithm(server_url: str) -> None:
    with OneLampClient(server_url, api_key=ADMIN) as admin:
        admin.create_building("lab", "Lab")
        admin.create_level("lab", 0, "G")
        admin.create_lamp("lab", ITF_LAMP)
        report = admin.import_lamps("lab", [PWM_LAMP])
        assert report.created == 1
        admin.create_camera(CAMERA)
        refs = []
        for receiver, yaw in [
            ((0.2, 0.3, 0.0), 0.0),
            ((0.8, 0.7, 0.0), 0.0),
            ((0.8, 0.7, 0.0), 90.0),
        ]:
            o = observation(ITF_LAMP, receiver, (yaw, 0.0, 0.0))
            refs.append(
                {
                    "receiver_position": dict(zip("xyz", receiver, strict=True)),
                    "center_px": o["center_px"],
                    "beacon_px": o["beacon_px"],
                }
            )
        cal = admin.create_calibration("lab", "L-017", "vivo-y3", refs)
        assert abs(cal.optical_center_px[0] - CAMERA["cx"]) < 0.1
        locate_key = admin.create_key("phone", ["locate"])

        lamp = admin.get_lamp("lab", "L-017")
        admin.update_lamp("lab", "L-017", if_match=lamp.etag, optical_power_w=21.0)
        with pytest.raises(PreconditionFailedError):
            admin.update_lamp("lab", "L-017", if_match=lamp.etag, optical_power_w=22.0)

    truth = (0.35, 0.65, 0.1)
    euler = (25.0, 0.0, 0.0)
    obs = observation(ITF_LAMP, truth, euler, by="signal")
    with OneLampClient(server_url, api_key=locate_key.secret) as phone:
        for algorithm in ("beacon-linear", "ellipse-pinhole", "rss-aoa", "conic-pose"):
            fix = phone.locate(
                {
                    "building_id": "lab",
                    "camera_id": "vivo-y3",
                    "observations": [obs],
                    "orientation": orientation(euler),
                    "receiver_height_m": truth[2],
                    "algorithm": algorithm,
                }
            )
            p = fix.position
            assert (
                abs(p.x - truth[0]) < 1e-3
                and abs(p.y - truth[1]) < 1e-3
                and abs(p.z - truth[2]) < 1e-3
            ), algorithm
            assert fix.algorithm == algorithm
        bad = {**obs, "signal": {"scheme": "itf", "code": "98"}}
        with pytest.raises(UnknownLampError):
            phone.locate(
                {
                    "building_id": "lab",
                    "camera_id": "vivo-y3",
                    "observations": [bad],
                    "orientation": orientation(euler),
                }
            )


def test_readme_demo_call(tmp_path: Path) -> None:
    """The service started as the README does (SQLite, demo seeded) answers the README's call."""
    readme = (ROOT / "README.md").read_text()
    body = json.loads(re.search(r"/v1/locate .*?-d '(\{.*?\})'", readme, flags=re.S).group(1))
    for url in _start({"ONELAMP_DATA_DIR": str(tmp_path / "data")}):
        r = httpx.post(f"{url}/v1/locate", json=body, headers={"X-API-Key": ADMIN}, timeout=10)
        assert r.status_code == 200, r.text
        out = r.json()
        assert abs(out["position"]["x"] - 0.2) < 2e-3 and abs(out["position"]["y"] - 0.3) < 2e-3
        names = {e["algorithm"] for e in out["estimates"]}
        assert names == {"beacon-linear", "ellipse-pinhole", "rss-aoa", "conic-pose", "fused-range"}
    assert (tmp_path / "data" / "onelamp.sqlite3").exists()
