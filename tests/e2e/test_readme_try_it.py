"""The README's "Try it" runs as written, against a real ``onelamp serve``, and each step prints
what the README says it prints.

A new user's folder is a temporary one holding only ``.venv`` (a link to this interpreter's
environment); the server runs there as the README's first command starts it (data under
``data/``, demo seeded, the admin key generated). The steps are the section's ``shell`` and
``python`` blocks, in order, in one bash (so ``KEY`` and ``LOCATE_KEY`` carry over); the
``python`` block runs with ``.venv/bin/python``. The only change is the port: the README's
``127.0.0.1:8000`` becomes a free one (``ONELAMP_URL`` tells the CLI). Each step's output must
match the ``text`` block after it, where ``…`` stands for any text within a line and a line of
its own ``…`` for any number of lines.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import httpx
import pytest

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]
MARK = "@@readme-step@@"


@dataclass(frozen=True)
class Step:
    kind: str  # "shell" or "python"
    code: str
    expected: str


def try_it_steps(readme: str) -> list[Step]:
    """The "Try it" section's code blocks, each with the ``text`` block that follows it."""
    section = readme.split("\n## Try it\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```(\w+)\n(.*?)```", section, flags=re.S)
    steps = []
    for (kind, code), (next_kind, expected) in pairwise(blocks):
        if kind in ("shell", "python"):
            assert next_kind == "text", f"the {kind} block {code[:40]!r} says nothing it prints"
            steps.append(Step(kind, code, expected))
    return steps


def expected_pattern(expected: str) -> re.Pattern[str]:
    """``…`` is any text within a line; a line of only ``…`` is any number of lines."""
    parts = []
    for line in expected.rstrip("\n").split("\n"):
        if line.strip() == "…":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            parts.append(".*?".join(re.escape(p) for p in line.split("…")) + r"\n")
    return re.compile("".join(parts))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}


@pytest.fixture
def new_user(tmp_path: Path) -> Iterator[tuple[Path, str, str]]:
    """A folder with ``.venv`` and ``onelamp serve`` running in it: (folder, url, its output)."""
    (tmp_path / ".venv").symlink_to(Path(sys.prefix))
    port = _free_port()
    out = tmp_path / "serve.log"
    with out.open("w") as log:
        proc = subprocess.Popen(
            [".venv/bin/onelamp", "serve", "--port", str(port)],
            cwd=tmp_path,
            env=_clean_env(),
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            assert proc.poll() is None, out.read_text()
            assert time.monotonic() < deadline, "the server did not become ready"
            try:
                if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.3)
        yield tmp_path, url, out.read_text()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()


def _script(steps: list[Step], url: str) -> str:
    lines = ["set -u"]
    for step in steps:
        lines.append(f"echo {MARK}")
        if step.kind == "shell":
            lines.append(step.code)
        else:
            lines.append(f".venv/bin/python - <<'ONELAMP_PY'\n{step.code}ONELAMP_PY")
    return "\n".join(lines).replace("http://127.0.0.1:8000", url) + "\n"


@pytest.mark.skipif(shutil.which("curl") is None, reason="the README's steps use curl")
def test_readme_try_it_runs_verbatim(new_user: tuple[Path, str, str]) -> None:
    folder, url, served = new_user
    # The first start prints the generated admin key and keeps it, readable by its owner only.
    key_file = folder / "data" / "admin-key"
    secret = key_file.read_text().strip()
    assert f"Admin key: {secret}" in served
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600

    steps = try_it_steps((ROOT / "README.md").read_text())
    assert [s.kind for s in steps] == ["shell", "shell", "python", "shell"]
    done = subprocess.run(
        ["bash", "-c", _script(steps, url)],
        cwd=folder,
        env={**_clean_env(), "ONELAMP_URL": url},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    outputs = done.stdout.split(MARK + "\n")[1:]
    assert len(outputs) == len(steps), done.stdout
    for step, output in zip(steps, outputs, strict=True):
        pattern = expected_pattern(step.expected)
        assert pattern.fullmatch(output), (
            f"{step.code}\nprinted:\n{output}\nREADME says:\n{step.expected}"
        )
    # The locate key the first step made is the one the calls used: it is a locate key.
    locate_key = re.search(r"locate key: (\S+)", outputs[0])
    assert locate_key is not None
    r = httpx.get(f"{url}/v1/keys", headers={"X-API-Key": locate_key.group(1)})
    assert r.status_code == 403, r.text
    assert (folder / "demo-frame.jpg").stat().st_size > 10_000


def test_expected_pattern_wildcards() -> None:
    pattern = expected_pattern("a …\n…\nend\n")
    assert pattern.fullmatch("a b c\nx\ny\nend\n")
    assert pattern.fullmatch("a \nend\n")
    assert not pattern.fullmatch("b\nend\n")
    assert not pattern.fullmatch("a b\nend\nmore\n")
