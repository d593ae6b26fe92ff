"""The locate routes' request examples in OpenAPI are valid against their own schemas, and
answer what their summaries say when sent to a fresh server with the demo building
(docs/api.md#locate)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import jsonschema_rs
import pytest

from server.api.schemas import FrameMeta
from tests.conftest import ADMIN_KEY

# What each example's summary promises: the phone's position and the algorithm answering.
EXPECTED = {
    "beacon": ((0.2, 0.3, 0.0), "beacon-linear"),
    "two-lamps": ((1.5, 0.6, 0.0), "multi-lamp"),
}


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from server.__main__ import _prepare
    from server.app import create_app
    from server.settings import Settings

    url = f"sqlite:///{tmp_path_factory.mktemp('demo') / 'onelamp.sqlite3'}"
    settings = Settings(database_url=url, admin_key=ADMIN_KEY, seed_demo=True)
    _prepare(settings, seed=True)  # as `onelamp serve` does: migrate, then seed the demo
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        client.headers["X-API-Key"] = ADMIN_KEY
        yield client


def _media(doc: dict[str, Any], path: str, media: str) -> dict[str, Any]:
    content: dict[str, Any] = doc["paths"][path]["post"]["requestBody"]["content"]
    return content[media]


def _validator(doc: dict[str, Any], schema: dict[str, Any]) -> Any:
    # The schema's $refs point into the document's components (JSON Schema 2020-12 in 3.1).
    return jsonschema_rs.Draft202012Validator({**schema, "components": doc["components"]})


def test_locate_examples_are_valid_and_answer_what_they_say(demo) -> None:
    doc = demo.get("/openapi.json").json()
    media = _media(doc, "/v1/locate", "application/json")
    assert set(media["examples"]) == set(EXPECTED)
    validator = _validator(doc, media["schema"])
    for name, example in media["examples"].items():
        assert example["summary"] and example["description"]
        errors = [e.message for e in validator.iter_errors(example["value"])]
        assert not errors, (name, errors)
        r = demo.post("/v1/locate", json=example["value"])
        assert r.status_code == 200, (name, r.text)
        position, algorithm = EXPECTED[name]
        got = r.json()["position"]
        assert [got[k] for k in "xyz"] == pytest.approx(position, abs=1e-3), name
        assert r.json()["algorithm"] == algorithm, name


def test_the_validation_rejects_a_broken_example(demo) -> None:
    # The check above can fail: an example missing its observations is caught.
    doc = demo.get("/openapi.json").json()
    media = _media(doc, "/v1/locate", "application/json")
    broken = {k: v for k, v in media["examples"]["beacon"]["value"].items() if k != "observations"}
    assert not _validator(doc, media["schema"]).is_valid(broken)


def test_frame_example_is_valid_and_its_meta_is_a_frame_meta(demo) -> None:
    doc = demo.get("/openapi.json").json()
    media = _media(doc, "/v1/locate/frame", "multipart/form-data")
    assert media["examples"]
    for name, example in media["examples"].items():
        errors = [e.message for e in _validator(doc, media["schema"]).iter_errors(example["value"])]
        assert not errors, (name, errors)
        # The meta part is JSON text the route parses as FrameMeta (not a component).
        FrameMeta.model_validate_json(example["value"]["meta"])
        meta = json.loads(example["value"]["meta"])
        # The meta names a building and a camera the fresh server has.
        assert demo.get(f"/v1/buildings/{meta['building_id']}").status_code == 200
        assert demo.get(f"/v1/cameras/{meta['camera_id']}").status_code == 200
