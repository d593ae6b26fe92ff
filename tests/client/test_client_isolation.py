"""The client talks HTTP only: it never imports the server package (docs/architecture.md#layer-rules)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

CLIENT = Path(__file__).resolve().parents[2] / "client"


def _imported_modules(source: Path) -> set[str]:
    tree = ast.parse(source.read_text(encoding="utf-8"), filename=str(source))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_no_client_source_imports_server() -> None:
    offenders = {}
    for source in sorted(CLIENT.rglob("*.py")):
        modules = _imported_modules(source)
        bad = {m for m in modules if m == "server" or m.startswith("server.")}
        text = source.read_text(encoding="utf-8")
        # Dynamic imports escape the AST scan; catch the obvious spellings too.
        if 'import_module("server' in text or '__import__("server' in text:
            bad.add("dynamic import of server")
        if bad:
            offenders[str(source.relative_to(CLIENT.parent))] = sorted(bad)
    assert offenders == {}


def test_importing_the_client_and_its_cli_loads_no_server_module() -> None:
    probe = (
        "import sys, client, client.cli, client.orientation, client.models, client.errors\n"
        "loaded = sorted(m for m in sys.modules if m == 'server' or m.startswith('server.'))\n"
        "assert not loaded, loaded\n"
        "assert client.__file__.endswith('client/__init__.py'), client.__file__\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], cwd=CLIENT.parent, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
