"""The CLI behaves like a good CLI: a user's mistake (no server, a URL that is not one, no key,
a missing file) is one line saying what is wrong and what to do, never a traceback;
``--version``; one ``cameras`` group; a base URL ending in ``/v1`` is understood."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.client.test_client_cli import Harness

ONELAMP = str(Path(sys.executable).with_name("onelamp"))


def _onelamp(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """The installed ``onelamp`` script, as a user runs it (its own error handling included)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    return subprocess.run(
        [ONELAMP, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=120
    )


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # closed again when the block ends: nothing listens


@pytest.fixture
def run(fake) -> Harness:
    return Harness(fake)


def test_version() -> None:
    done = _onelamp("--version")
    assert done.returncode == 0
    assert done.stdout.startswith("onelamp ") and done.stdout.split()[1][0].isdigit()


def test_a_server_that_is_not_running_is_one_line_with_what_to_do() -> None:
    url = f"http://127.0.0.1:{_closed_port()}"
    done = _onelamp("--server", url, "--key", "k", "buildings", "list")
    assert done.returncode == 1
    assert done.stderr.strip() == (
        f"error: cannot reach {url}: connection refused; is 'onelamp serve' running? "
        "set --server or ONELAMP_URL"
    )
    assert "Traceback" not in done.stdout + done.stderr


def test_eval_against_no_server_fails_at_once(tmp_path: Path) -> None:
    from client.sim.dataset import simulate

    simulate("chen2024", tmp_path / "set", 0, frames=False, limit=2)
    url = f"http://127.0.0.1:{_closed_port()}"
    started = time.monotonic()
    done = _onelamp("--server", url, "--key", "k", "eval", str(tmp_path / "set"), "--no-progress")
    assert done.returncode == 1
    assert f"error: cannot reach {url}: connection refused" in done.stderr
    assert "Traceback" not in done.stderr
    assert time.monotonic() - started < 30  # not a minute of retried connects


@pytest.mark.parametrize("url", ["notaurl", "ftp://host/x", "http://"])
def test_a_bad_server_url_is_named_with_the_option_to_fix_it(url: str) -> None:
    done = _onelamp("--server", url, "--key", "k", "buildings", "list")
    assert done.returncode == 2
    assert "--server / ONELAMP_URL" in done.stderr and "is not" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_base_url_ending_in_v1_is_understood(run, fake) -> None:
    fake.reply(200, {"items": [], "total": 0})
    result = run("--server", "http://s.test:9000/v1/", "--key", "k", "buildings", "list")
    assert result.exit_code == 0, result.output
    assert run.opened == [("http://s.test:9000", "k")]
    assert fake.last.url.path == "/v1/buildings"


def test_a_missing_key_names_the_option_and_the_variable(run, fake) -> None:
    fake.problem(401, "unauthorized")
    result = run("buildings", "list")
    assert result.exit_code == 1
    assert "no API key was given: pass --key KEY or set ONELAMP_API_KEY" in result.output
    fake.problem(401, "unauthorized")
    wrong = run("--key", "nope", "buildings", "list")
    assert "the key given with --key or ONELAMP_API_KEY was refused" in wrong.output


def test_a_missing_file_is_one_line(tmp_path: Path) -> None:
    for args in (
        ["locate", "missing.json"],
        ["import-lamps", "lab", "missing.csv"],
        ["locate", "missing.json", "--image", "missing.jpg"],
    ):
        done = _onelamp("--key", "k", *args, cwd=tmp_path)
        assert done.returncode == 2, (args, done.stderr)
        assert "missing." in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert not done.stdout


def test_one_cameras_group_holds_the_camera_commands() -> None:
    done = _onelamp("cameras", "--help")
    assert done.returncode == 0
    for command in ("list", "calibrate", "row-time"):
        assert command in done.stdout
    gone = _onelamp("camera", "--help")
    assert gone.returncode == 2 and "No such command 'camera'" in gone.stderr
