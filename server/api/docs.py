"""``/docs``: Swagger UI served from the installed ``swagger-ui-bundle-v2`` package (Apache-2.0,
its licence ships in the package's metadata), so the page works without reaching a CDN; the
stable ``operationId`` every route gets; and readable schema names for generated SDKs.
"""

from __future__ import annotations

import re
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles

from server.api.policy import route_policy

DOCS_PATH = "/docs"
ASSETS_PATH = "/docs/assets"

_WORD = re.compile(r"[A-Za-z0-9]+")
# pydantic's name for a generic page, ``Page[BuildingOut]``: ``Page_BuildingOut_``.
_GENERIC_PAGE = re.compile(r"^Page_(\w+?)(?:Out)?_$")
_REF = "#/components/schemas/"


def operation_id(route: APIRoute) -> str:
    """A route's ``operationId``: its endpoint function's name in camelCase (``list_lamps`` ->
    ``listLamps``), so generated SDKs get readable method names that do not change when a
    path does. Endpoint names are unique across the app (the OpenAPI test checks it)."""
    first, *rest = _WORD.findall(route.name)
    return first.lower() + "".join(word[:1].upper() + word[1:] for word in rest)


def readable_schema_names(doc: dict[str, Any]) -> dict[str, Any]:
    """Rename pydantic's generic page schemas (``Page_BuildingOut_`` -> ``BuildingPage``, as
    the hand-written ``AuditPage`` and ``FixPage``), in ``components`` and in every ``$ref``."""
    schemas: dict[str, Any] = doc.get("components", {}).get("schemas", {})
    renames = {
        old: f"{m.group(1)}Page" for old in schemas if (m := _GENERIC_PAGE.match(old)) is not None
    }
    if not renames:
        return doc
    clash = set(renames.values()) & set(schemas)
    if clash:
        raise ValueError(f"schema names taken: {sorted(clash)}")
    doc["components"]["schemas"] = {renames.get(k, k): v for k, v in schemas.items()}

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith(_REF) and ref[len(_REF) :] in renames:
                node["$ref"] = _REF + renames[ref[len(_REF) :]]
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)
        return node

    walk(doc)
    for new in renames.values():
        doc["components"]["schemas"][new]["title"] = new  # not "Page[BuildingOut]"
    return doc


def install_docs(app: FastAPI) -> None:
    """Serve Swagger UI and its assets from the package at ``/docs`` (no CDN)."""
    from swagger_ui_bundle import swagger_ui_path

    app.mount(ASSETS_PATH, StaticFiles(directory=str(swagger_ui_path)), name="docs-assets")

    @route_policy(scope="public")
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} API",
            swagger_js_url=f"{ASSETS_PATH}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_PATH}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_PATH}/favicon-32x32.png",
        )

    app.add_api_route(DOCS_PATH, docs, methods=["GET"], include_in_schema=False)
