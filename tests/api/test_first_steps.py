"""What a newcomer meets first: the persistent admin key, 401s that say why (and name their
scheme), offline docs, readable operation ids, and the conventions of the answers
(``bearing_deg``, positions at 0.1 mm, ``If-None-Match``, CORS, settings typos, ``.env``)."""

from __future__ import annotations

import logging
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.admin_key import resolve_admin_key
from server.app import create_app
from server.openapi import openapi_document
from server.positioning.georef import Georeference
from server.settings import Settings, unknown_variables
from tests.api.bodies import assert_problem, make_lab
from tests.conftest import ADMIN_KEY
from tests.survey.test_georef import LOCATE, ORIGIN

# --------------------------------------------------------------------------- admin key


def test_admin_key_is_generated_once_with_owner_only_permissions(tmp_path: Path) -> None:
    first = resolve_admin_key(tmp_path / "data", environ={})
    assert first.source == "created" and first.secret.startswith("olk-admin-")
    assert first.path is not None
    assert stat.S_IMODE(first.path.stat().st_mode) == 0o600
    again = resolve_admin_key(tmp_path / "data", environ={})
    assert (again.source, again.secret) == ("stored", first.secret)
    # A file another user could read is tightened, not trusted as it is.
    first.path.chmod(0o644)
    assert resolve_admin_key(tmp_path / "data", environ={}).secret == first.secret
    assert stat.S_IMODE(first.path.stat().st_mode) == 0o600
    # ONELAMP_ADMIN_KEY overrides the stored key (and leaves it alone).
    chosen = resolve_admin_key(
        tmp_path / "data", environ={"ONELAMP_ADMIN_KEY": "mine-0123456789-abcdefghijklmnopqr"}
    )
    assert (chosen.source, chosen.secret) == ("environment", "mine-0123456789-abcdefghijklmnopqr")
    assert first.path.read_text().strip() == first.secret


def test_an_empty_key_file_is_an_error_not_an_empty_key(tmp_path: Path) -> None:
    (tmp_path / "admin-key").write_text("\n")
    with pytest.raises(ValueError, match="empty"):
        resolve_admin_key(tmp_path, environ={})


@pytest.mark.parametrize(
    "command",
    [
        [sys.executable, "-m", "server", "admin-key"],
        [str(Path(sys.executable).with_name("onelamp")), "admin-key"],
    ],
)
def test_admin_key_command_prints_the_stored_key(tmp_path: Path, command: list[str]) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    stored = resolve_admin_key(tmp_path / "data", environ={}).secret
    done = subprocess.run(
        [*command, "--data-dir", str(tmp_path / "data")],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == stored
    overridden = subprocess.run(
        [*command, "--data-dir", str(tmp_path / "data")],
        env={**env, "ONELAMP_ADMIN_KEY": "mine-0123456789-abcdefghijklmnopqr"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert overridden.stdout.strip() == "mine-0123456789-abcdefghijklmnopqr"


# --------------------------------------------------------------------------- 401s


def test_unknown_keys_are_not_called_revoked_and_401s_name_the_scheme(client: TestClient) -> None:
    r = client.post("/v1/keys", json={"name": "app", "scopes": ["locate"]})
    key_id, secret = r.json()["key_id"], r.json()["secret"]
    assert client.delete(f"/v1/keys/{key_id}").status_code == 204
    prefix, kid, token = secret.split(".")
    cases = {
        secret: "revoked",
        f"{prefix}.{kid}.{token[::-1]}": "unknown",  # a revoked key's id, a wrong secret
        "olk.key_000000000000.nothing": "unknown",
        "not-a-key": "unknown",
    }
    for sent, word in cases.items():
        answer = client.get("/v1/ping", headers={"X-API-Key": sent})
        problem = assert_problem(answer, 401, "unauthorized")
        assert word in problem["detail"], (sent, problem["detail"])
        assert ("revoked" in problem["detail"]) == (word == "revoked")
        assert answer.headers["WWW-Authenticate"] == 'APIKey header="X-API-Key"'
    keyless = client.get("/v1/ping", headers={"X-API-Key": ""})
    assert keyless.status_code == 401 and "WWW-Authenticate" in keyless.headers


# --------------------------------------------------------------------------- docs, ids


def test_docs_are_served_from_the_package_without_a_cdn(client: TestClient) -> None:
    del client.headers["X-API-Key"]
    page = client.get("/docs")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assets = re.findall(r"""(?:src|href)=['"]([^'"]+)['"]""", page.text)
    assert len(assets) >= 3, page.text
    for url in assets:
        assert not re.match(r"(https?:)?//", url), f"{url}: /docs must work offline"
        served = client.get(url)
        assert served.status_code == 200, url
        assert len(served.content) > 100, url
    js = client.get("/docs/assets/swagger-ui-bundle.js")
    assert "javascript" in js.headers["content-type"]
    assert "/openapi.json" in page.text


def test_operation_ids_are_stable_readable_camel_case() -> None:
    ops = [
        (path, method, op)
        for path, methods in openapi_document()["paths"].items()
        for method, op in methods.items()
    ]
    ids = [op["operationId"] for _, _, op in ops]
    assert len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)
    for (path, method, _), oid in zip(ops, ids, strict=True):
        assert re.fullmatch(r"[a-z][a-zA-Z0-9]*", oid), (method, path, oid)
        assert not re.search(r"V1|Post$|Get$|Delete$|Put$|Patch$", oid), (method, path, oid)
    by_route = {(m, p): op["operationId"] for p, m, op in ops}
    assert by_route[("post", "/v1/locate")] == "locate"
    assert by_route[("post", "/v1/locate/frame")] == "locateFrame"
    assert by_route[("get", "/v1/buildings/{building_id}/lamps")] == "listLamps"
    assert by_route[("delete", "/v1/keys/{key_id}")] == "revokeKey"


# --------------------------------------------------------------------------- answers


def test_bearing_is_clockwise_from_true_north() -> None:
    geo = Georeference(origin_lat=47.0, origin_lon=8.0)  # +x east, +y north
    assert geo.bearing_deg(0.0) == pytest.approx(90.0)  # +x: east
    assert geo.bearing_deg(90.0) == pytest.approx(0.0)  # +y: north
    assert geo.bearing_deg(180.0) == pytest.approx(270.0)
    turned = Georeference(origin_lat=47.0, origin_lon=8.0, rotation_deg=90.0)  # +y east
    assert turned.bearing_deg(90.0) == pytest.approx(90.0)
    assert turned.bearing_deg(0.0) == pytest.approx(180.0)  # +x: south
    assert 0.0 <= geo.bearing_deg(135.0) < 360.0 and geo.bearing_deg(135.0) == pytest.approx(315)


def _decimals(value: float) -> int:
    text = repr(value)
    return len(text.split(".")[1]) if "." in text and "e" not in text else 0


def test_locate_answers_bearing_when_georeferenced_and_rounds_positions(client) -> None:
    make_lab(client)
    yawed = {**LOCATE, "orientation": {"euler_deg": {"yaw": 30.0, "pitch": 0, "roll": 0}}}
    fix = client.post("/v1/locate", json=yawed).json()
    assert fix["bearing_deg"] is None and fix["heading_deg"] == pytest.approx(30.0)
    for est in [fix, *fix["estimates"]]:
        for axis in ("x", "y", "z"):
            assert _decimals(est["position"][axis]) <= 4, est["position"]
    tag = client.get("/v1/buildings/lab").headers["ETag"]
    r = client.patch("/v1/buildings/lab", json={"georeference": ORIGIN}, headers={"If-Match": tag})
    assert r.status_code == 200, r.text
    fix = client.post("/v1/locate", json=yawed).json()
    # ORIGIN turns the building by 30 degrees: +x has bearing 120, 30 degrees to its left is 90.
    assert fix["bearing_deg"] == pytest.approx(90.0, abs=1e-6)
    assert _decimals(fix["geo"]["lat"]) <= 9 and _decimals(fix["geo"]["alt"]) <= 4


def test_if_none_match_answers_304_on_gets_with_etags(client) -> None:
    make_lab(client)
    first = client.get("/v1/buildings/lab")
    tag = first.headers["ETag"]
    again = client.get("/v1/buildings/lab", headers={"If-None-Match": tag})
    assert again.status_code == 304 and again.content == b""
    assert again.headers["ETag"] == tag
    assert (
        client.get("/v1/buildings/lab", headers={"If-None-Match": f'"x", {tag}'}).status_code == 304
    )
    assert client.get("/v1/buildings/lab", headers={"If-None-Match": '"other"'}).status_code == 200
    # A write changes the tag: the old one no longer matches.
    client.patch("/v1/buildings/lab", json={"name": "Lab 2"}, headers={"If-Match": tag})
    changed = client.get("/v1/buildings/lab", headers={"If-None-Match": tag})
    assert changed.status_code == 200 and changed.json()["name"] == "Lab 2"


def _app(url: str, **overrides: object) -> TestClient:
    settings = Settings(database_url=url, admin_key=ADMIN_KEY, seed_demo=False, **overrides)
    return TestClient(create_app(settings), raise_server_exceptions=False)


def test_cors_is_off_by_default_and_configurable(sqlite_url: str) -> None:
    from tests.reliability.helpers import migrate

    migrate(sqlite_url)
    preflight = {
        "Origin": "https://app.example",
        "Access-Control-Request-Method": "POST",
        "Access-Control-Request-Headers": "X-API-Key, Content-Type",
    }
    with _app(sqlite_url) as off:
        r = off.get("/healthz", headers={"Origin": "https://app.example"})
        assert "access-control-allow-origin" not in r.headers
        assert (
            "access-control-allow-origin"
            not in off.options("/v1/locate", headers=preflight).headers
        )
    with _app(sqlite_url, cors_origins="https://app.example, https://other.example") as on:
        r = on.options("/v1/locate", headers=preflight)
        assert r.status_code == 200
        assert r.headers["access-control-allow-origin"] == "https://app.example"
        assert "x-api-key" in r.headers["access-control-allow-headers"].lower()
        r = on.get("/healthz", headers={"Origin": "https://app.example"})
        assert r.headers["access-control-allow-origin"] == "https://app.example"
        assert "ETag" in r.headers["access-control-expose-headers"]
        evil = on.get("/healthz", headers={"Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in evil.headers


# --------------------------------------------------------------------------- settings


def test_mistyped_variables_are_named_with_the_closest_valid_one() -> None:
    found = dict(
        unknown_variables(
            ["ONELAMP_DATABSE_URL", "ONELAMP_ADMIN_KEY", "ONELAMP_URL", "PATH", "ONELAMP_ZZZ"]
        )
    )
    assert found == {"ONELAMP_DATABSE_URL": "ONELAMP_DATABASE_URL", "ONELAMP_ZZZ": None}


def test_start_up_warns_about_a_mistyped_variable(
    sqlite_url: str, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    from tests.reliability.helpers import migrate

    migrate(sqlite_url)
    monkeypatch.setenv("ONELAMP_CORS_ORIGIN", "https://app.example")
    with caplog.at_level(logging.WARNING, logger="onelamp"), _app(sqlite_url):
        pass
    warned = [r.getMessage() for r in caplog.records if "ONELAMP_CORS_ORIGIN " in r.getMessage()]
    assert warned and "did you mean ONELAMP_CORS_ORIGINS?" in warned[0], caplog.text


def test_dotenv_is_read_and_the_environment_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / ".env").write_text("ONELAMP_MAX_OBSERVATIONS=7\nONELAMP_LOG_LEVEL=debug\n")
    monkeypatch.delenv("ONELAMP_MAX_OBSERVATIONS", raising=False)
    monkeypatch.setenv("ONELAMP_LOG_LEVEL", "warning")
    settings = Settings()
    assert settings.max_observations == 7
    assert settings.log_level == "warning"


def test_the_documented_etag_reads_send_etags_and_answer_304(client) -> None:
    from server.api.operations import ETAG_READS

    make_lab(client)
    client.put(
        "/v1/buildings/lab/privacy", json={"fix_log_enabled": False}, headers={"If-Match": "*"}
    )
    doc = openapi_document()
    documented = {
        op["operationId"]: path
        for path, methods in doc["paths"].items()
        for method, op in methods.items()
        if method == "get" and "304" in op["responses"]
    }
    assert set(documented) == ETAG_READS
    concrete = {"building_id": "lab", "ordinal": "0", "lamp_id": "L-017", "camera_id": "vivo-y3"}
    for oid, path in documented.items():
        url = re.sub(r"\{(\w+)\}", lambda m: concrete[m.group(1)], path)
        first = client.get(url)
        assert first.status_code == 200 and "ETag" in first.headers, (oid, first.text)
        again = client.get(url, headers={"If-None-Match": first.headers["ETag"]})
        assert again.status_code == 304, oid


def test_the_uvicorn_entry_point_takes_the_stored_key_and_makes_none(tmp_path: Path) -> None:
    from server.admin_key import existing_admin_key

    assert existing_admin_key(tmp_path / "data", environ={}) is None
    assert not (tmp_path / "data").exists()  # nothing written
    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    probe = [
        sys.executable,
        "-c",
        "import os, server.main; print(os.environ.get('ONELAMP_ADMIN_KEY'))",
    ]
    run = subprocess.run(probe, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "None" and not (tmp_path / "data" / "admin-key").exists()
    stored = resolve_admin_key(tmp_path / "data", environ={}).secret
    run = subprocess.run(probe, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert run.stdout.strip() == stored, run.stderr
