"""Property-based fuzzing of every operation in ``openapi.yaml`` (schemathesis, in-process ASGI).

Each generated case is sent four ways: with the admin key, with a locate-only key, with an
unknown key and with no key. Every response must: not be a 5xx; have a status code, content
type, headers and body the contract declares for it; and, when it is an error, be RFC 9457
problem+json (``type``, ``title``, ``status``, ``detail``) without stack traces or internal
text. The app runs on a seeded database (a lab building with lamps, a camera and keys) so
some cases reach real resources, with rate limits off (429 is tested on its own).

Bounded for CI: ``ONELAMP_FUZZ_EXAMPLES`` cases per operation (default 15; SQLite and
PostgreSQL), derandomized so a CI run is reproducible; raise it locally for a deeper run,
e.g. ``ONELAMP_FUZZ_EXAMPLES=200 .venv/bin/python -m pytest tests/fuzz -p no:randomly``.
"""

from __future__ import annotations

import os
import re
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from sqlalchemy import create_engine, text

from server.app import create_app
from server.db.migrate import upgrade
from server.db.session import make_engine
from server.settings import Settings
from tests.api.bodies import make_lab
from tests.conftest import ADMIN_KEY, POSTGRES_URL, require_postgres

# Fuzzing every operation on both databases takes minutes: the full suite runs it.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = int(os.environ.get("ONELAMP_FUZZ_EXAMPLES", "15"))

schema = schemathesis.openapi.from_path(str(ROOT / "openapi.yaml"))

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]
# What must never leak into a response: tracebacks, driver and ORM names, file paths, reprs.
INTERNAL = re.compile(
    r"Traceback|File \"|sqlalchemy|psycopg|sqlite3|/work/|site-packages|\.py\b|"
    r"object at 0x|<class |Exception\(|Error\(",
    re.I,
)
COUNTS: dict[str, int] = {"cases": 0, "requests": 0}


def check_problem(response: Any) -> None:
    if response.status_code < 400:
        return
    ctype = response.headers.get("content-type") or response.headers.get("Content-Type") or ""
    ctype = ctype[0] if isinstance(ctype, list) else ctype
    assert ctype.startswith("application/problem+json"), (response.status_code, ctype)
    body = response.json()
    for field in ("type", "title", "status", "detail", "request_id"):
        assert field in body, (field, body)
    assert body["status"] == response.status_code, body
    assert body["type"].startswith("/problems/"), body
    assert not INTERNAL.search(response.text), response.text


@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def fuzz_env(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, Any]]:
    cleanup = None
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('fuzz') / 'onelamp.sqlite3'}"
    else:
        require_postgres()
        schema_name = f"fz_{uuid.uuid4().hex[:10]}"
        admin = create_engine(POSTGRES_URL)
        with admin.begin() as conn:
            conn.execute(text(f'CREATE SCHEMA "{schema_name}"'))
        url = f"{POSTGRES_URL}?options=-csearch_path%3D{schema_name}"

        def cleanup() -> None:
            with admin.begin() as conn:
                conn.execute(text(f'DROP SCHEMA "{schema_name}" CASCADE'))
            admin.dispose()

    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    app = create_app(
        Settings(
            database_url=url,
            admin_key=ADMIN_KEY,
            seed_demo=False,
            rate_limit_enabled=False,
            access_log=False,
        )
    )
    with TestClient(app) as c:
        c.headers["X-API-Key"] = ADMIN_KEY
        make_lab(c)
        locate_key = c.post("/v1/keys", json={"name": "fuzz", "scopes": ["locate"]}).json()
        yield {"app": app, "locate_key": locate_key["secret"]}
    tr = request.config.pluginmanager.get_plugin("terminalreporter")
    if tr is not None:
        tr.write_line(
            f"fuzz[{request.param}]: {COUNTS['cases']} generated cases, "
            f"{COUNTS['requests']} requests, {EXAMPLES} max examples per operation"
        )
    COUNTS.update(cases=0, requests=0)
    if cleanup is not None:
        cleanup()


@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
)
def test_every_operation_against_the_contract(case: Any, fuzz_env: dict[str, Any]) -> None:
    app = fuzz_env["app"]
    COUNTS["cases"] += 1
    for key in (ADMIN_KEY, fuzz_env["locate_key"], "olk.key_000000000000.nope", None):
        headers = {"X-API-Key": key} if key is not None else None
        response = case.call(app=app, headers=headers)
        COUNTS["requests"] += 1
        case.validate_response(response, checks=CHECKS, headers=headers)
        check_problem(response)
        if case.path.startswith("/v1/") and (key is None or key.endswith(".nope")):
            # Refused before the route runs. Only what is decided before authentication
            # answers otherwise: an unknown method, the body limits, a body that is not JSON.
            if response.status_code == 422:
                assert response.json()["errors"][0]["type"] == "json_invalid", response.text
            else:
                assert response.status_code in (400, 401, 405, 413, 415), response.text
