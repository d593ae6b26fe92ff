"""``openapi.yaml`` is the app's current OpenAPI document (regenerate: python -m server openapi)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from server.openapi import openapi_document

ROOT = Path(__file__).resolve().parents[1]


def test_openapi_snapshot_is_current() -> None:
    committed = yaml.safe_load((ROOT / "openapi.yaml").read_text())
    assert committed == openapi_document(), "openapi.yaml is stale: run `python -m server openapi`"


def test_every_route_declares_its_problems_and_contract_paths_exist() -> None:
    doc = openapi_document()
    paths = doc["paths"]
    for path in [
        "/v1/buildings",
        "/v1/buildings/{building_id}",
        "/v1/buildings/{building_id}/levels",
        "/v1/buildings/{building_id}/lamps",
        "/v1/buildings/{building_id}/lamps/{lamp_id}",
        "/v1/buildings/{building_id}/lamps:import",
        "/v1/cameras",
        "/v1/cameras/{camera_id}",
        "/v1/buildings/{building_id}/lamps/{lamp_id}/references",
        "/v1/calibrations",
        "/v1/keys",
        "/v1/keys/{key_id}",
        "/v1/locate",
    ]:
        assert path in paths, path
    for path, ops in paths.items():
        if not path.startswith("/v1/"):
            continue
        for method, op in ops.items():
            assert "401" in op["responses"] and "403" in op["responses"], (method, path)
            problem = op["responses"]["401"]["content"]
            assert "application/problem+json" in problem, (method, path)


def test_schema_names_are_readable_and_every_ref_resolves() -> None:
    # Generated SDKs name their classes after these (docs/api.md#stable-contract).
    doc = openapi_document()
    schemas = doc["components"]["schemas"]
    odd = [name for name in schemas if not re.fullmatch(r"[A-Z][A-Za-z0-9]*", name)]
    assert not odd, odd
    assert {"BuildingPage", "LampPage", "LevelPage"} <= set(schemas)
    assert schemas["LampPage"]["title"] == "LampPage"
    refs = set(re.findall(r'"\$ref": "#/components/schemas/([^"]+)"', json.dumps(doc)))
    assert refs <= set(schemas), refs - set(schemas)
