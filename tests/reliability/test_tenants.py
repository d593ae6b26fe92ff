"""Building-scoped keys (what they may create, list and erase) and the audit log of admin and
survey writes. The route-table walk of a scoped key is in test_auth_scopes.py."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from tests.api.bodies import LEVEL, REFERENCES, assert_problem, lamp, make_lab
from tests.reliability.helpers import app_client


def _scoped(c: TestClient, *scopes: str, buildings: list[str] | None) -> tuple[str, str]:
    body: dict[str, Any] = {"name": "contractor", "scopes": list(scopes)}
    if buildings is not None:
        body["buildings"] = buildings
    r = c.post("/v1/keys", json=body)
    assert r.status_code == 201, r.text
    return r.json()["key_id"], r.json()["secret"]


@pytest.fixture
def client(database_url: str) -> Any:
    with app_client(database_url) as c:
        make_lab(c)
        assert (
            c.post("/v1/buildings", json={"building_id": "other", "name": "O"}).status_code == 201
        )
        yield c


def test_keys_carry_their_buildings_and_an_admin_key_has_every_building(
    client: TestClient,
) -> None:
    key_id, _ = _scoped(client, "survey", buildings=["lab", "lab"])
    _, unscoped = _scoped(client, "survey", buildings=None)
    listed = {k["key_id"]: k for k in client.get("/v1/keys").json()["items"]}
    assert listed[key_id]["buildings"] == ["lab"]
    assert all(k["buildings"] is None for k in listed.values() if k["key_id"] != key_id)
    r = client.post("/v1/keys", json={"name": "a", "scopes": ["admin"], "buildings": ["lab"]})
    assert_problem(r, 422, "validation-error")
    for bad in ([], ["Not A Slug!"]):
        r = client.post("/v1/keys", json={"name": "a", "scopes": ["survey"], "buildings": bad})
        assert_problem(r, 422, "validation-error")
    # An unscoped key keeps today's reach: every building.
    h = {"X-API-Key": unscoped}
    assert client.get("/v1/buildings", headers=h).json()["total"] == 2
    assert client.get("/v1/buildings/other", headers=h).status_code == 200


def test_a_scoped_key_creates_and_lists_only_within_its_buildings(client: TestClient) -> None:
    client.post("/v1/buildings/other/levels", json=LEVEL)
    assert client.post("/v1/buildings/other/lamps", json=lamp()).status_code == 201
    for b in ("lab", "other"):
        cal = {"building_id": b, "lamp_id": "L-017", "camera_id": "vivo-y3"}
        r = client.post("/v1/calibrations", json={**cal, "references": REFERENCES})
        assert r.status_code == 201, r.text
    _, secret = _scoped(client, "survey", buildings=["lab"])
    h = {"X-API-Key": secret}
    cals = client.get("/v1/calibrations", headers=h).json()
    assert cals["total"] == 1 and cals["items"][0]["building_id"] == "lab"
    assert_problem(client.get("/v1/calibrations?building_id=other", headers=h), 404, "not-found")
    assert client.get("/v1/calibrations").json()["total"] == 2
    cal = {"building_id": "lab", "lamp_id": "L-017", "camera_id": "vivo-y3"}
    r = client.post("/v1/calibrations", json={**cal, "references": REFERENCES}, headers=h)
    assert r.status_code == 201, r.text
    # Creating a building is a write no building owns: refused even for a listed id.
    r = client.post("/v1/buildings", json={"building_id": "lab2", "name": "L"}, headers=h)
    assert_problem(r, 403, "forbidden")


def _fix_count(url: str, building: str) -> int:
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            return int(
                conn.execute(
                    text(
                        "SELECT count(*) FROM fix_log f JOIN buildings b ON b.id = f.building_pk"
                        " WHERE b.building_id = :b"
                    ),
                    {"b": building},
                ).scalar_one()
            )
    finally:
        engine.dispose()


def test_a_scoped_locate_key_erases_a_device_only_in_its_buildings(
    client: TestClient, database_url: str
) -> None:
    engine = create_engine(database_url)
    with engine.begin() as conn:
        for b in ("lab", "other"):
            conn.execute(
                text(
                    "INSERT INTO fix_log (building_pk, request_id, created_at, device_hash,"
                    " key_id, path, outcome, inputs) SELECT id, 'r', :t, :d, 'k', 'features',"
                    " 'ok', '{}' FROM buildings WHERE building_id = :b"
                ),
                {"b": b, "t": datetime.now(UTC), "d": _device_hash("phone-1")},
            )
    engine.dispose()
    _, secret = _scoped(client, "locate", buildings=["lab"])
    r = client.delete("/v1/devices/phone-1/fixes", headers={"X-API-Key": secret})
    assert r.status_code == 200, r.text
    assert r.json()["deleted"] == 1
    assert _fix_count(database_url, "lab") == 0 and _fix_count(database_url, "other") == 1
    assert client.delete("/v1/devices/phone-1/fixes").json()["deleted"] == 1


def _device_hash(device_id: str) -> str:
    from server.services.fixlog import device_hash

    return device_hash(device_id)


def test_audit_log_records_admin_and_survey_writes_only(client: TestClient) -> None:
    key_id, secret = _scoped(client, "survey", "locate", buildings=["lab"])
    h = {"X-API-Key": secret}
    assert client.patch("/v1/buildings/lab/lamps/L-017", json={"diameter_m": 0.15},
                        headers={**h, "If-Match": "*"}).status_code == 200  # fmt: skip
    r = client.patch("/v1/buildings/lab/lamps/L-017", json={"diameter_m": 0.16},
                     headers={**h, "If-Match": '"999"'})  # fmt: skip
    assert_problem(r, 412)
    assert_problem(client.delete("/v1/buildings/other", headers=h), 404)
    client.get("/v1/buildings/lab/lamps", headers=h)  # a read: not audited
    client.post("/v1/locate", json={}, headers=h)  # a locate: not audited
    ref = client.post("/v1/buildings/lab/lamps/L-017/references",
                      json={**REFERENCES[0], "camera_id": "vivo-y3"}, headers=h)  # fmt: skip
    assert ref.status_code == 201, ref.text
    client.post("/v1/buildings/lab/levels", json={**LEVEL, "ordinal": 1})

    page = client.get("/v1/audit").json()
    mine = [e for e in page["items"] if e["key_id"] == key_id]
    assert [(e["method"], e["status"], e["building_id"], e["resource_id"]) for e in mine] == [
        ("POST", 201, "lab", str(ref.json()["reference_id"])),
        ("DELETE", 404, "other", None),
        ("PATCH", 412, "lab", "L-017"),
        ("PATCH", 200, "lab", "L-017"),
    ]
    assert all(e["key_name"] == "contractor" for e in mine)
    assert mine[1]["route"] == "/v1/buildings/{building_id}"
    assert mine[2]["route"] == "/v1/buildings/{building_id}/lamps/{lamp_id}"
    assert mine[2]["path"] == "/v1/buildings/lab/lamps/L-017" and mine[2]["request_id"]
    newest = page["items"][0]
    assert (newest["key_id"], newest["route"], newest["resource_id"]) == (
        "bootstrap-admin",
        "/v1/buildings/{building_id}/levels",
        "1",
    )
    # The fixture's writes: the buildings, level, lamps, camera, and the key just made.
    created = {(e["route"], e["building_id"], e["resource_id"]) for e in page["items"]}
    assert ("/v1/buildings", "other", None) in created
    assert ("/v1/keys", None, key_id) in created
    assert ("/v1/cameras", None, "vivo-y3") in created
    assert not any(e["route"] in ("/v1/locate", "/v1/buildings/{building_id}/lamps")
                   and e["method"] == "GET" for e in page["items"])  # fmt: skip
    assert all(e["route"] != "/v1/locate" for e in page["items"])


def test_audit_filters_pages_and_needs_admin(client: TestClient) -> None:
    key_id, secret = _scoped(client, "survey", buildings=None)
    for name in ("a", "b", "c"):
        r = client.patch("/v1/buildings/other", json={"name": name},
                         headers={"X-API-Key": secret, "If-Match": "*"})  # fmt: skip
        assert r.status_code == 200
    q = client.get("/v1/audit", params={"key_id": key_id, "limit": 2}).json()
    assert q["total"] == 3 and len(q["items"]) == 2
    rest = client.get("/v1/audit", params={"key_id": key_id, "limit": 2, "offset": 2}).json()
    assert len(rest["items"]) == 1
    assert (
        client.get("/v1/audit", params={"building_id": "other", "method": "PATCH"}).json()["total"]
        == 3
    )
    assert client.get("/v1/audit", params={"status": 412}).json()["total"] == 0
    future = (datetime.now(UTC) + timedelta(hours=1)).isoformat()
    assert client.get("/v1/audit", params={"since": future}).json()["total"] == 0
    assert client.get("/v1/audit", params={"until": future}).json()["total"] >= 3
    naive = (datetime.now(UTC) - timedelta(hours=1)).replace(tzinfo=None).isoformat()
    assert client.get("/v1/audit", params={"since": naive, "key_id": key_id}).json()["total"] == 3
    assert_problem(client.get("/v1/audit", params={"method": "GET"}), 422)
    assert_problem(client.get("/v1/audit", headers={"X-API-Key": secret}), 403, "forbidden")


def test_audit_records_past_the_retention_are_never_listed_and_are_purged(
    database_url: str,
) -> None:
    with app_client(database_url, audit_retention_days=30) as c:
        c.post("/v1/buildings", json={"building_id": "lab", "name": "Lab"})
        engine = create_engine(database_url)
        with engine.begin() as conn:
            old = datetime.now(UTC) - timedelta(days=31)
            conn.execute(text("UPDATE audit_log SET created_at = :t"), {"t": old})
        assert c.get("/v1/audit").json()["total"] == 0
        with engine.connect() as conn:
            assert conn.execute(text("SELECT count(*) FROM audit_log")).scalar_one() == 1
        c.patch("/v1/buildings/lab", json={"name": "L"}, headers={"If-Match": "*"})
        with engine.connect() as conn:
            rows = conn.execute(text("SELECT method FROM audit_log")).scalars().all()
        engine.dispose()
        assert rows == ["PATCH"]


def test_a_scoped_locate_key_opens_tracks_only_in_its_buildings(client: TestClient) -> None:
    _, secret = _scoped(client, "locate", buildings=["lab"])
    body = {"camera_id": "cam", "device_id": "phone-1"}
    other = client.post(
        "/v1/tracks", json={**body, "building_id": "other"}, headers={"X-API-Key": secret}
    )
    # Exactly as if the building did not exist (a scoped key learns no other building).
    assert other.status_code == 404, other.text
    missing = client.post(
        "/v1/tracks", json={**body, "building_id": "nowhere"}, headers={"X-API-Key": secret}
    )
    assert missing.status_code == 404
    assert other.json()["detail"].replace("other", "nowhere") == missing.json()["detail"]
