"""The README's two commands, CI and the Docker files agree with each other; the layers and the
style hold."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```(?:bash|sh)\n(.+?)\n```", text, flags=re.S)


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one() -> None:
    text = (ROOT / "README.md").read_text()
    setup = text.split("## Set up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```(?:bash|sh)\n(.+?)\n```", setup, flags=re.S)
    assert len(commands) == 2, commands
    serve, test = commands
    assert "\n" not in serve.strip() and "\n" not in test.strip()
    assert serve.strip().endswith("onelamp serve")
    # The bare install is the SDK: serving needs the server extra, the tests the dev one.
    assert "-e '.[server]'" in serve and "-e '.[dev]'" in test
    ci = (ROOT / ".ci" / "run").read_text()
    assert test.strip() in ci.splitlines()


def test_pyproject_packages_and_entry_point() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["name"] == "onelamp"
    assert meta["project"]["scripts"]["onelamp"] == "client.cli:main"
    extras = meta["project"]["optional-dependencies"]
    assert {"server", "lab", "dev"} <= set(extras)
    assert "onelamp[server,lab]" in extras["dev"]
    # The bare install is the SDK: none of the service's or the lab's heavy dependencies.
    bare = {re.split(r"[\[<>=~; ]", d, maxsplit=1)[0] for d in meta["project"]["dependencies"]}
    heavy = {"fastapi", "sqlalchemy", "psycopg", "opencv-python-headless", "scipy", "matplotlib"}
    assert not bare & heavy, bare & heavy


def test_docker_files_parse_and_reference_existing_paths() -> None:
    dockerfile = (ROOT / "docker" / "Dockerfile").read_text()
    for src in re.findall(r"^COPY\s+(\S+)", dockerfile, flags=re.M):
        assert (ROOT / src).exists(), src
    assert re.search(r"^USER\s+(?!root)\S+", dockerfile, flags=re.M), (
        "the image must not run as root"
    )
    entry = re.search(r"^ENTRYPOINT\s+(\[.*\])", dockerfile, flags=re.M)
    assert entry is not None
    assert yaml.safe_load(entry.group(1)) == ["onelamp", "serve"]
    # The lock, the wheel (not an editable checkout) and the server extra; tests/test_docker.py
    # checks the stages in detail.
    assert re.search(r"pip install -c constraints\.txt .*\.whl'\)\[server\]", dockerfile)

    compose = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())
    api = compose["services"]["api"]
    assert (ROOT / api["build"]["context"].replace("..", ".")).exists()
    assert (ROOT / "docker" / Path(api["build"]["dockerfile"]).name).exists()
    assert api["environment"]["ONELAMP_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert api["deploy"]["replicas"] >= 2
    assert "db" in compose["services"]
    for volume in compose["services"]["proxy"]["volumes"]:
        assert (ROOT / "docker" / volume.split(":")[0]).exists()


def test_positioning_and_vision_import_no_web_or_database() -> None:
    forbidden = re.compile(
        r"^\s*(from|import)\s+(fastapi|sqlalchemy|starlette|pydantic|server\.(api|db|services|settings))",
        re.M,
    )
    for pkg in ("positioning", "vision"):
        for path in (ROOT / "server" / pkg).rglob("*.py"):
            assert not forbidden.search(path.read_text()), path


# Domain packages laid out as endpoints / service / domain / schemas (docs/architecture.md#layers).
DOMAIN_PACKAGES = ("buildings", "cameras", "keys", "reports", "calibrations")


@pytest.mark.parametrize("package", DOMAIN_PACKAGES)
def test_domain_services_speak_no_http_and_take_no_bodies(package: str) -> None:
    """Only a domain's ``endpoints`` speak HTTP; its service and domain values import no web
    framework, no request or response schema (its own or ``server.api``'s) and no routes."""
    web = re.compile(
        rf"^\s*(from|import)\s+(fastapi|starlette|server\.api\b"
        rf"|server\.{package}\.(schemas|endpoints)\b"
        rf"|server\.{package} import .*\b(schemas|endpoints)\b)",
        re.M,
    )
    root = ROOT / "server" / package
    assert {p.name for p in root.glob("*.py")} >= {"endpoints.py", "service.py", "schemas.py"}
    for path in root.glob("*.py"):
        if path.name in ("endpoints.py", "schemas.py"):
            continue
        assert not web.search(path.read_text()), path.relative_to(ROOT).as_posix()


def test_client_never_imports_server() -> None:
    pattern = re.compile(r"^\s*(from|import)\s+server\b", re.M)
    for path in (ROOT / "client").rglob("*.py"):
        assert not pattern.search(path.read_text()), path


def test_sql_lives_in_repositories() -> None:
    pattern = re.compile(
        r"^\s*from sqlalchemy(\.sql)? import .*\b(select|insert|update|delete|text)\b"
        r"|\b(session|conn|connection)\.(execute|scalar|scalars|query|add|add_all)\(",
        re.M,
    )
    for path in (ROOT / "server").rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(("server/db/",)):
            continue
        assert not pattern.search(path.read_text()), rel


def test_ruff_lint_and_format_are_clean() -> None:
    # The style the repository keeps (pyproject [tool.ruff]); a failure names the file.
    for args in (["check", "."], ["format", "--check", "."]):
        done = subprocess.run(
            [sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stdout + done.stderr


# Files allowed a function over complexity 15 (pyproject's per-file-ignores for C901), as of
# the gate's introduction: an entry may be removed once its file is simplified, never added.
COMPLEX_FILES = frozenset(
    {
        "client/sim/render.py",
        "server/api/idempotency.py",
        "server/positioning/chen.py",
        "server/positioning/fusion.py",
        "server/vision/intrinsics.py",
        "server/vision/shape.py",
    }
)


def test_complexity_gate_lists_exactly_the_remaining_offenders() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    lint = meta["tool"]["ruff"]["lint"]
    assert "C901" in lint["select"] and lint["mccabe"]["max-complexity"] == 15
    allowed = {f for f, rules in lint["per-file-ignores"].items() if "C901" in rules}
    assert allowed <= COMPLEX_FILES, f"new exemptions: {sorted(allowed - COMPLEX_FILES)}"
    # Without the exemptions, exactly the exempted files have an offender (a simplified file
    # must leave the list).
    done = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--select", "C901", "--output-format", "json",
         "--config", "lint.per-file-ignores = {}", "--exit-zero", "."],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )  # fmt: skip
    offenders = {Path(d["filename"]).relative_to(ROOT).as_posix() for d in json.loads(done.stdout)}
    assert offenders == allowed


def test_mypy_is_clean() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "server", "client"], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.slow
def test_the_client_imports_with_only_httpx_and_pydantic(tmp_path: Path) -> None:
    """``pip install onelamp`` is the SDK: in a virtual environment holding only httpx and
    pydantic (at the lock's versions) and the project without its dependencies, ``client`` and
    its public API import, and nothing of the server's or the lab's is loaded or even there."""
    venv = tmp_path / "sdk"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [
        str(venv / "bin" / "python"),
        "-m",
        "pip",
        "install",
        "-q",
        "--disable-pip-version-check",
    ]
    lock = str(ROOT / "constraints.txt")
    subprocess.run([*pip, "-c", lock, "httpx", "pydantic"], check=True, timeout=600)
    subprocess.run([*pip, "--no-deps", "-e", str(ROOT)], check=True, timeout=600)
    probe = (
        "import importlib.util, sys\n"
        "import client\n"
        "from client import *\n"
        "import client.models, client.errors\n"
        "missing = [n for n in client.__all__ if not hasattr(client, n)]\n"
        "assert not missing, missing\n"
        "heavy = ('fastapi', 'sqlalchemy', 'cv2', 'scipy', 'matplotlib', 'server')\n"
        "loaded = sorted(m for m in sys.modules if m.split('.')[0] in heavy)\n"
        "assert not loaded, loaded\n"
        "present = [m for m in heavy[:-1] if importlib.util.find_spec(m) is not None]\n"
        "assert not present, present\n"
        "print(len(client.__all__))\n"
    )
    done = subprocess.run(
        [str(venv / "bin" / "python"), "-c", probe],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 10


def test_route_policy_is_declared_not_matched_on_paths() -> None:
    """Body limits, media types and Idempotency-Key come from the routes' declarations
    (server/api/policy.py), never from how a path is spelled."""
    spelled = re.compile(
        r"path\.(endswith|startswith)\(\s*\(?\s*\"/v1/(locate|buildings)|endswith\("
    )
    for rel in ("server/app.py", "server/api/limits.py", "server/api/idempotency.py",
                "server/api/operations.py"):  # fmt: skip
        assert not spelled.search((ROOT / rel).read_text()), rel


# The one router that stays a plain APIRoute: the console's static files need no key, carry no
# body and take no slot of the worker's bound on requests in flight (it limits per address).
PLAIN_ROUTERS = {"server/console/router.py"}


def test_every_router_declares_the_key_first_route_class() -> None:
    """Each ``APIRouter`` of the server is declared with ``route_class=KeyFirstRoute``
    (server/api/routing.py), so its routes screen the key before the body is read; and the
    app ``create_app`` builds serves every API route as that class."""
    import ast

    from fastapi.routing import APIRoute, iter_route_contexts

    from server.api.routing import KeyFirstRoute
    from server.app import create_app
    from server.settings import Settings

    for path in (ROOT / "server").rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "APIRouter"):
                continue
            route_class = {k.arg: k.value for k in node.keywords}.get("route_class")
            declared = isinstance(route_class, ast.Name) and route_class.id == "KeyFirstRoute"
            assert declared or rel in PLAIN_ROUTERS, f"{rel}:{node.lineno}: no route_class"

    settings = Settings(database_url="postgresql+psycopg://nobody@127.0.0.1:1/none",
                        admin_key="k" * 32, metrics_enabled=True)  # fmt: skip
    app = create_app(settings)
    routes = [r.original_route for r in iter_route_contexts(list(app.router.routes))]
    api = [r for r in routes if isinstance(r, APIRoute) and not r.path.startswith("/console")]
    assert len(api) > 50
    plain = [r.path for r in api if not isinstance(r, KeyFirstRoute)]
    assert not plain, plain


def test_every_route_declares_its_scope_in_its_policy() -> None:
    """Each API route's key scope is declared once, in its route policy
    (``@route_policy(scope=...)``, server/api/policy.py): ``public`` exactly on the allow-listed
    public paths, which take no key; a key scope on every other route, which checks the
    caller's key (``Caller``) against that scope, is screened before its body is read, and
    says so in the OpenAPI document (its security requirement)."""
    from fastapi.routing import APIRoute, iter_route_contexts

    from server.api.operations import PUBLIC_PATHS
    from server.api.policy import policy_of
    from server.api.routing import KeyFirstRoute, needs_key
    from server.app import create_app
    from server.settings import Settings

    settings = Settings(database_url="postgresql+psycopg://nobody@127.0.0.1:1/none",
                        admin_key="k" * 32, metrics_enabled=True)  # fmt: skip
    app = create_app(settings)
    doc = app.openapi()
    scopes: dict[str, int] = {}
    for context in iter_route_contexts(list(app.router.routes)):
        route = context.original_route
        if not isinstance(route, APIRoute) or route.path.startswith("/console"):
            continue  # the console's static files: a plain router (PLAIN_ROUTERS)
        where = f"{sorted(route.methods)} {context.path_format}"
        policy = policy_of(route.endpoint)
        assert policy.scope is not None, f"{where}: no @route_policy(scope=...)"
        assert (policy.scope == "public") == (context.path_format in PUBLIC_PATHS), where
        assert needs_key(route.dependant) == (policy.key_scope is not None), where
        assert isinstance(route, KeyFirstRoute) and route.policy == policy, where
        assert route.screens_key_first == (policy.key_scope is not None), where
        scopes[policy.scope] = scopes.get(policy.scope, 0) + 1
        for method in route.methods if route.include_in_schema else ():
            op = doc["paths"][context.path_format][method.lower()]
            wanted = [{"APIKeyHeader": [policy.key_scope]}] if policy.key_scope else None
            assert op.get("security") == wanted, where
    assert set(scopes) == {"public", "locate", "survey", "admin"}, scopes
    assert sum(scopes.values()) > 50
