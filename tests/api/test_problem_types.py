"""Problem ``type`` URIs resolve: every type the service emits has a page at ``/problems/<slug>``.

The emitted types are found by walking the source of ``server/`` (docs/api.md#problem-types):
class attributes ``slug``, ``slug=`` arguments, the positional slug after a status in the ASGI
middlewares' problem writers, and the status table of framework errors. Each must be in the
catalogue, served as a page without a key, and listed in docs/api.md.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from server.api.problem_types import CATALOGUE, escape

ROOT = Path(__file__).resolve().parents[2]
SLUG = re.compile(r"^[a-z]+(?:-[a-z]+)*$")


def _str(node: ast.AST) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _status(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) is int and 400 <= node.value < 600


def _class_slugs(node: ast.ClassDef) -> Iterator[str]:
    for stmt in node.body:
        annotated = isinstance(stmt, ast.AnnAssign) and stmt.value is not None
        if annotated and getattr(stmt.target, "id", None) == "slug" and (s := _str(stmt.value)):
            yield s
        if not isinstance(stmt, ast.Assign):
            continue
        for target in stmt.targets:
            if getattr(target, "id", None) == "slug" and (s := _str(stmt.value)):
                yield s
            if isinstance(target, ast.Tuple) and isinstance(stmt.value, ast.Tuple):
                names = [getattr(t, "id", None) for t in target.elts]
                if "slug" in names and (s := _str(stmt.value.elts[names.index("slug")])):
                    yield s


def _call_slugs(node: ast.Call) -> Iterator[str]:
    for kw in node.keywords:
        if kw.arg == "slug" and (s := _str(kw.value)):
            yield s
    # send_problem(send, scope, 409, "slug", ...) and the body limit's _problem(send, 413, ...)
    for status, after in zip(node.args, node.args[1:], strict=False):
        if _status(status) and (s := _str(after)) and SLUG.match(s):
            yield s
    # _HTTP_SLUGS.get(status, ("http-error", "HTTP error")): the fallback type.
    func = node.func
    if isinstance(func, ast.Attribute) and func.attr == "get" and len(node.args) == 2:
        default = node.args[1]
        if isinstance(default, ast.Tuple) and default.elts and (s := _str(default.elts[0])):
            yield s


def _dict_slugs(node: ast.Dict) -> Iterator[str]:
    # {404: ("not-found", "Not found"), ...}: a status table.
    for key, value in zip(node.keys, node.values, strict=True):
        row = key is not None and _status(key) and isinstance(value, ast.Tuple) and value.elts
        if row and (s := _str(value.elts[0])):
            yield s


def emitted_slugs(tree_root: Path) -> dict[str, str]:
    """Every problem slug the code under ``tree_root`` can emit, with where it was seen."""
    found: dict[str, str] = {}
    for path in sorted(tree_root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                slugs = _class_slugs(node)
            elif isinstance(node, ast.Call):
                slugs = _call_slugs(node)
            elif isinstance(node, ast.Dict):
                slugs = _dict_slugs(node)
            else:
                continue
            for slug in slugs:
                found.setdefault(slug, f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


@pytest.fixture
def client(sqlite_url: str) -> Iterator:
    from fastapi.testclient import TestClient

    from server.app import create_app
    from server.settings import Settings
    from tests.conftest import ADMIN_KEY

    app = create_app(Settings(database_url=sqlite_url, admin_key=ADMIN_KEY, seed_demo=False))
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


def test_the_walk_finds_every_kind_of_emitter() -> None:
    found = emitted_slugs(ROOT / "server")
    # One of each: an error class, a tuple class attribute in another package, a vision hint,
    # a keyword, a middleware's positional slug, the framework status table and its fallback.
    for slug in (
        "validation-error",
        "stale-sequence",
        "undecodable-frame",
        "not-ready",
        "idempotency-key-reused",
        "method-not-allowed",
        "http-error",
    ):
        assert slug in found, slug


def test_every_emitted_type_resolves_to_its_page(client) -> None:
    found = emitted_slugs(ROOT / "server")
    missing = {slug: where for slug, where in found.items() if slug not in CATALOGUE}
    assert not missing, f"emitted without a page: {missing}"
    for slug in found:
        r = client.get(f"/problems/{slug}")  # no key: the pages are public
        assert r.status_code == 200, (slug, r.text)
        assert r.headers["content-type"].startswith("text/html")
        problem = CATALOGUE[slug]
        assert escape(problem.title) in r.text and escape(problem.when) in r.text
        assert "default-src 'none'" in r.headers["content-security-policy"]
    unused = set(CATALOGUE) - set(found)
    assert not unused, f"catalogued but never emitted: {unused}"


def test_types_of_real_answers_resolve_against_the_service(client) -> None:
    answers = [
        client.get("/v1/buildings"),  # no key
        client.get("/v1/no-such-route"),
        client.post("/v1/locate", json={}, headers={"X-API-Key": "olk.key_000000000000.x"}),
        client.delete("/healthz"),
    ]
    for r in answers:
        assert r.headers["content-type"].startswith("application/problem+json"), r.text
        page = client.get(r.json()["type"])  # a relative reference: resolves on this origin
        assert page.status_code == 200 and escape(r.json()["title"]) in page.text, r.json()


def test_the_index_lists_every_type_and_an_unknown_slug_is_a_problem(client) -> None:
    index = client.get("/problems")
    assert index.status_code == 200
    for slug in CATALOGUE:
        assert f'href="/problems/{slug}"' in index.text
    r = client.get("/problems/no-such-problem")
    assert r.status_code == 404 and r.json()["type"] == "/problems/not-found"
    odd = client.get("/problems/%3Cscript%3E")
    assert odd.status_code == 404 and odd.headers["content-type"] == "application/problem+json"


def test_docs_list_the_same_types() -> None:
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    section = text.split("### Problem types", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"`/problems/([a-z-]+)`", section))
    assert listed == set(CATALOGUE), listed ^ set(CATALOGUE)


def test_each_problem_type_has_one_title() -> None:
    # docs/api.md#problem-types: a type's title is fixed; only its detail varies.
    from server import errors

    titles: dict[str, set[str]] = {}
    stack = list(errors.OneLampError.__subclasses__())
    while stack:
        cls = stack.pop()
        stack += cls.__subclasses__()
        if isinstance(getattr(cls, "slug", None), str) and isinstance(
            getattr(cls, "title", None), str
        ):
            titles.setdefault(cls.slug, set()).add(cls.title)
    for slug, title in errors._HTTP_SLUGS.values():
        titles.setdefault(slug, set()).add(title)
    assert {slug: t for slug, t in titles.items() if len(t) > 1} == {}
