"""Route policy declared once (server/api/policy.py): the body limit, the media types and
Idempotency-Key come from the route's declaration, not from its path's spelling."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.testclient import TestClient

from server.api.limits import BodyLimitMiddleware
from server.api.policy import RETRY_SAFE, RoutePolicies, route_policy
from server.app import create_app
from server.settings import Settings

SETTINGS = Settings(database_url="sqlite://", seed_demo=False, max_json_bytes=100)


def _toy_app() -> FastAPI:
    app = FastAPI()
    policies = RoutePolicies(lambda: app.routes)

    # Named like nothing the old path rules knew: only the declaration gives it its rules.
    @app.post("/v1/things/{thing_id}/bulk")
    @route_policy(scope="public", body="import", media=("text/csv",))
    async def bulk(thing_id: str, request: Request) -> dict:
        return {"bytes": len(await request.body())}

    @app.post("/v1/things/{thing_id}")
    async def plain(thing_id: str, request: Request) -> dict:
        return {"bytes": len(await request.body())}

    app.add_middleware(
        BodyLimitMiddleware,
        limit_for=lambda path: policies.for_path(path).body_limit(SETTINGS),
        media_for=lambda path: policies.for_path(path).media,
    )
    return app


def test_the_body_limit_and_media_types_are_the_declared_ones() -> None:
    big = "a,b\n" * 100  # 400 bytes: past the JSON limit, within the import limit
    with TestClient(_toy_app()) as c:
        ok = c.post("/v1/things/t1/bulk", content=big, headers={"Content-Type": "text/csv"})
        assert ok.status_code == 200 and ok.json() == {"bytes": 400}
        wrong = c.post("/v1/things/t1/bulk", json=[1], headers={})
        assert wrong.status_code == 415
        plain = c.post("/v1/things/t1", content=big, headers={"Content-Type": "application/json"})
        assert plain.status_code == 413
        csv = c.post("/v1/things/t1", content="a\n", headers={"Content-Type": "text/csv"})
        assert csv.status_code == 415


def test_the_app_declares_the_upload_import_and_calibration_routes() -> None:
    policies: RoutePolicies = create_app(SETTINGS).state.route_policies
    assert policies.for_path("/v1/buildings/lab/lamps:import").body == "import"
    assert "text/csv" in policies.for_path("/v1/buildings/lab/lamps:import").media
    assert policies.for_path("/v1/buildings/lab/lamps/L-1/rss-model:fit").body == "import"
    assert policies.for_path("/v1/locate/frame").body == "upload"
    assert policies.for_path("/v1/buildings/lab/lamps/L-1/references").body == "upload"
    for camera_route in ("intrinsics:calibrate", "row-time:calibrate"):
        assert policies.for_path(f"/v1/cameras/c1/{camera_route}").body == "calibration"
    # A lamp named like a route suffix is still a lamp.
    assert policies.for_path("/v1/buildings/lab/lamps/x:import").body == "json"
    assert policies.for_path("/v1/buildings/lab").body == "json"


def test_every_api_post_is_either_retry_safe_or_takes_an_idempotency_key() -> None:
    doc = create_app(SETTINGS).openapi()
    safe = set()
    for path, ops in doc["paths"].items():
        post = ops.get("post")
        if post is None or not path.startswith("/v1/"):
            continue
        keyed = any(p["name"] == "Idempotency-Key" for p in post.get("parameters", []))
        assert keyed != bool(post.get(RETRY_SAFE)), path
        if post.get(RETRY_SAFE):
            safe.add(path)
    assert safe == {"/v1/locate", "/v1/locate/frame"}
