"""Scopes on every route (walking the route table), revocation across workers, no secrets in logs."""

from __future__ import annotations

import hashlib
import io
import json
import logging
import re
from pathlib import Path
from typing import Any

import pytest
from fastapi.routing import APIRoute, iter_route_contexts
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from server.api.operations import PUBLIC_PATHS
from server.api.policy import policy_of, route_policy
from server.api.routing import needs_key
from server.app import create_app
from server.observability.logs import JsonFormatter
from tests.api.bodies import LEVEL, REFERENCES, make_lab
from tests.conftest import ADMIN_KEY
from tests.reliability.helpers import app_client, locate_body, migrate, new_key, settings_for

# What each scope's routes must refuse: a key holding only this other scope.
WRONG_KEY_FOR = {"locate": "survey", "survey": "locate", "admin": "survey"}


def _scopes_of(route: Any) -> set[str]:
    """The key scope the route's policy declares, when the route checks the key for it."""
    original = getattr(route, "original_route", route)
    scope = policy_of(original.endpoint).key_scope
    return {scope} if scope is not None and needs_key(original.dependant) else set()


def _routes(app: Any) -> list[Any]:
    """Every route with its effective (prefixed) path, included routers flattened."""
    return list(iter_route_contexts(app.routes))


def _is_api(route: Any) -> bool:
    return isinstance(getattr(route, "original_route", route), APIRoute)


@pytest.fixture
def url(tmp_path: Path) -> str:
    u = f"sqlite:///{tmp_path / 'onelamp.sqlite3'}"
    migrate(u)
    return u


def test_every_route_has_a_scope_unless_allow_listed(url: str) -> None:
    app = create_app(settings_for(url))
    seen = 0
    for route in _routes(app):
        path = getattr(route, "path", "")
        if not _is_api(route):
            assert path in PUBLIC_PATHS, f"{path}: a non-API route must be allow-listed"
            continue
        scopes = _scopes_of(route)
        if path in PUBLIC_PATHS:
            assert not scopes, f"{path} is allow-listed as public but requires {scopes}"
            continue
        assert len(scopes) >= 1, f"{sorted(route.methods)} {path} has no scope dependency"
        seen += 1
    assert seen >= 25


def _concrete(path: str) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: "0" if m.group(1) == "ordinal" else "x", path)


def test_every_scoped_route_refuses_no_key_bad_key_and_wrong_scope(url: str) -> None:
    # The walk fails authentication ~3 times per route from one address: more than that
    # address's default budget (tests/reliability/test_unauthenticated.py tests the limit).
    app = create_app(settings_for(url, rate_unauthenticated_burst=10_000))
    with TestClient(app, raise_server_exceptions=False) as c:
        c.headers["X-API-Key"] = ADMIN_KEY
        keys = {s: new_key(c, s)[1] for s in ("locate", "survey")}
        del c.headers["X-API-Key"]
        checked = 0
        for route in _routes(app):
            if not _is_api(route) or route.path in PUBLIC_PATHS:
                continue
            (scope,) = _scopes_of(route)
            for method in route.methods:
                path = _concrete(route.path)
                for headers, status in (
                    ({}, 401),
                    ({"X-API-Key": "olk.key_0123456789ab.not-a-secret"}, 401),
                    ({"X-API-Key": "wrong"}, 401),
                    ({"X-API-Key": keys[WRONG_KEY_FOR[scope]]}, 403),
                ):
                    kwargs: dict[str, Any] = {"headers": headers}
                    if method in ("POST", "PUT", "PATCH"):
                        kwargs["json"] = {}
                    r = c.request(method, path, **kwargs)
                    if r.status_code == 415:  # a multipart or CSV route: send no body
                        r = c.request(method, path, headers=headers)
                    assert r.status_code == status, (method, path, headers, r.text)
                    assert r.headers["content-type"].startswith("application/problem+json")
                    checked += 1
    assert checked >= 100


def test_public_routes_need_no_key(url: str) -> None:
    with app_client(url) as c:
        del c.headers["X-API-Key"]
        for path in ("/healthz", "/readyz", "/metrics", "/openapi.json", "/docs"):
            assert c.get(path).status_code == 200, path


@pytest.mark.parametrize("db", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def test_revoked_key_stops_at_once_on_every_worker(db: str, request: pytest.FixtureRequest) -> None:
    url = request.getfixturevalue("sqlite_url" if db == "sqlite" else "postgres_url")
    migrate(url)
    with app_client(url) as a, app_client(url) as b:
        make_lab(a)
        key_id, secret = new_key(a, "locate", "survey")
        h = {"X-API-Key": secret}
        # Both workers have used (and so remembered) the key.
        for worker in (a, b):
            assert worker.get("/v1/ping", headers=h).status_code == 200
            assert worker.get("/v1/buildings", headers=h).status_code == 200
        assert a.delete(f"/v1/keys/{key_id}").status_code == 204
        for worker in (b, a):
            r = worker.get("/v1/ping", headers=h)
            assert r.status_code == 401, r.text
            assert worker.get("/v1/buildings", headers=h).status_code == 401
        # Hashed at rest: the table holds SHA-256 of the secret, never the secret.
        engine = create_engine(url)
        with engine.connect() as conn:
            rows = [" ".join(map(str, r)) for r in conn.execute(text("SELECT * FROM api_keys"))]
        engine.dispose()
        assert secret not in " ".join(rows)
        assert any(hashlib.sha256(secret.encode()).hexdigest() in r for r in rows)


def test_admin_key_and_secrets_never_reach_the_logs(url: str) -> None:
    app = create_app(settings_for(url, access_log=True))

    @route_policy(scope="public")
    def boom() -> None:
        raise RuntimeError(f"exploded while holding {ADMIN_KEY}")

    app.add_api_route("/v1/boom", boom, methods=["GET"])
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonFormatter())
    root = logging.getLogger()
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.DEBUG)
    try:
        with TestClient(app, raise_server_exceptions=False) as c:
            c.headers["X-API-Key"] = ADMIN_KEY
            make_lab(c)
            _, secret = new_key(c, "locate")
            assert c.get("/v1/ping").status_code == 200
            assert c.get("/v1/ping", headers={"X-API-Key": secret}).status_code == 200
            assert c.get("/v1/ping", headers={"X-API-Key": ADMIN_KEY + "x"}).status_code == 401
            r = c.get("/v1/boom", headers={"X-Request-ID": "trace-me-1"})
            assert r.status_code == 500
            assert ADMIN_KEY not in r.text and "exploded" not in r.text
            logging.getLogger("test").warning("leak attempt %s and %s", ADMIN_KEY, secret)
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)
    out = stream.getvalue()
    assert out, "nothing was logged"
    assert ADMIN_KEY not in out
    assert secret not in out
    assert secret.rsplit(".", 1)[-1] not in out
    assert "[redacted]" in out
    lines = [json.loads(line) for line in out.splitlines() if line.strip()]
    boom_lines = [x for x in lines if x.get("request_id") == "trace-me-1"]
    assert any(x.get("exc_type") == "RuntimeError" for x in boom_lines)
    access = [x for x in lines if x["logger"] == "onelamp.access"]
    assert access and all("request_id" in x and "http" in x for x in access)
    assert {x["http"]["route"] for x in access} >= {"/v1/ping", "/v1/boom"}


def _other_building_request(route: Any, method: str) -> dict[str, Any]:
    """A request to ``route`` that names building ``other``: in the path, else in the body
    (the routes of ``BODY_BUILDING_ROUTES``), else none."""
    path = re.sub(
        r"\{(\w+)\}",
        lambda m: {"ordinal": "0", "building_id": "other"}.get(m.group(1), "x"),
        route.path,
    )
    kwargs: dict[str, Any] = {"url": path, "method": method}
    if route.path == "/v1/locate":
        kwargs["json"] = locate_body(building_id="other")
    elif route.path == "/v1/locate/frame":
        meta = {"building_id": "other", "camera_id": "vivo-y3"}
        kwargs["files"] = {"image": ("f.png", b"\x89PNG\r\n\x1a\n", "image/png")}
        kwargs["data"] = {"meta": json.dumps(meta)}
    elif route.path == "/v1/calibrations" and method == "POST":
        body = {"building_id": "other", "lamp_id": "L-017", "camera_id": "vivo-y3"}
        kwargs["json"] = {**body, "references": REFERENCES}
    elif method in ("POST", "PUT", "PATCH"):
        kwargs["json"] = {}
    return kwargs


def test_a_building_scoped_key_reaches_no_route_of_another_building(url: str) -> None:
    """The tenant walk: a key limited to ``lab`` gets 404 (as if ``other`` did not exist) on
    every route of building ``other``, path or body; 403 on every write that no building owns
    (they change what every building shares) and on the admin routes; and its reads of shared
    resources still work."""
    app = create_app(settings_for(url, rate_unauthenticated_burst=10_000))
    with TestClient(app, raise_server_exceptions=False) as c:
        c.headers["X-API-Key"] = ADMIN_KEY
        make_lab(c)
        assert (
            c.post("/v1/buildings", json={"building_id": "other", "name": "O"}).status_code == 201
        )
        assert c.post("/v1/buildings/other/levels", json=LEVEL).status_code == 201
        r = c.post("/v1/keys", json={"name": "contractor", "scopes": ["locate", "survey"],
                                     "buildings": ["lab"]})  # fmt: skip
        assert r.status_code == 201, r.text
        assert r.json()["buildings"] == ["lab"]
        h = {"X-API-Key": r.json()["secret"], "If-Match": "*"}
        outcomes: dict[str, int] = {}
        for route in _routes(app):
            if not _is_api(route) or route.path in PUBLIC_PATHS:
                continue
            (scope,) = _scopes_of(route)
            for method in sorted(route.methods):
                req = _other_building_request(route, method)
                r = c.request(headers=h, **req)
                if r.status_code == 415:  # a multipart or CSV route: send no body
                    r = c.request(method, req["url"], headers=h)
                body_building = req.get("json", {}).get("building_id")
                names_other = "{building_id}" in route.path or body_building == "other"
                names_other = names_other or "files" in req
                if scope == "admin":
                    want = 403
                elif names_other:
                    want = 404
                elif method in ("POST", "PUT", "PATCH", "DELETE") and scope == "survey":
                    want = 403
                else:
                    assert r.status_code < 500, (method, req["url"], r.text)
                    continue
                assert r.status_code == want, (method, req["url"], r.text)
                problem = r.json()
                assert problem["type"] == ("/problems/not-found" if want == 404 else
                                           "/problems/forbidden"), problem  # fmt: skip
                if want == 404:
                    assert "other" in problem["detail"]
                outcomes[f"{method} {route.path}"] = want
        assert sum(1 for v in outcomes.values() if v == 404) >= 25
        assert "POST /v1/locate" in outcomes and "POST /v1/locate/frame" in outcomes
        assert outcomes["POST /v1/calibrations"] == 404
        assert outcomes["POST /v1/cameras"] == 403 and outcomes["POST /v1/buildings"] == 403
        # Another building is answered exactly as one that does not exist.
        other = c.get("/v1/buildings/other", headers=h).json()
        ghost = c.get("/v1/buildings/ghost", headers=h).json()
        assert other["detail"].replace("other", "?") == ghost["detail"].replace("ghost", "?")
        # Its own building, and the shared camera profiles, it may read and change.
        assert c.get("/v1/buildings/lab", headers=h).status_code == 200
        assert c.get("/v1/cameras/vivo-y3", headers=h).status_code == 200
        r = c.patch("/v1/buildings/lab", json={"name": "Lab 2"}, headers=h)
        assert r.status_code == 200, r.text
        listed = c.get("/v1/buildings", headers=h).json()
        assert [b["building_id"] for b in listed["items"]] == ["lab"] and listed["total"] == 1
        assert c.get("/v1/buildings").json()["total"] == 2  # the admin key sees both
