"""ONELAMP_LOG_FORMAT: text on a terminal, JSON otherwise, and Alembic's and uvicorn's lines
through the same formatter as the service's own."""

from __future__ import annotations

import io
import json
import logging
import os
import pty
import select
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from server.observability.logs import configure_logging, resolve_format, uvicorn_log_config

ROOT = Path(__file__).resolve().parents[2]


def _env(tmp_path: Path, fmt: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    env["ONELAMP_DATA_DIR"] = str(tmp_path / "data")
    if fmt is not None:
        env["ONELAMP_LOG_FORMAT"] = fmt
    return env


def _migrate_piped(tmp_path: Path, fmt: str | None) -> list[str]:
    """``python -m server migrate`` with stderr a pipe; its stderr lines."""
    done = subprocess.run(
        [sys.executable, "-m", "server", "migrate"],
        cwd=tmp_path,  # no stray .env
        env=_env(tmp_path, fmt),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return [line for line in done.stderr.splitlines() if line.strip()]


def _migrate_on_terminal(tmp_path: Path, fmt: str | None) -> list[str]:
    """The same with stderr a pseudo-terminal, as when an operator runs it by hand."""
    leader, follower = pty.openpty()
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "server", "migrate"],
            cwd=tmp_path,
            env=_env(tmp_path, fmt),
            stdout=subprocess.DEVNULL,
            stderr=follower,
        )
        os.close(follower)
        chunks: list[bytes] = []
        while True:
            ready, _, _ = select.select([leader], [], [], 120)
            if not ready:
                proc.kill()
                pytest.fail("migrate wrote nothing for 120 s")
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not chunk:
                break
            chunks.append(chunk)
        assert proc.wait(timeout=60) == 0
    finally:
        os.close(leader)
    text = b"".join(chunks).decode(errors="replace").replace("\r\n", "\n")
    return [line for line in text.splitlines() if line.strip()]


def _json_records(lines: list[str]) -> list[dict[str, object]]:
    records = [json.loads(line) for line in lines]  # every line is one JSON object
    assert all(
        isinstance(r, dict) and {"ts", "level", "logger", "msg"} <= r.keys() for r in records
    )
    return records


def _assert_text(lines: list[str]) -> None:
    alembic = [line for line in lines if " alembic.runtime.migration " in line]
    assert alembic, lines
    for line in lines:
        assert not line.lstrip().startswith("{"), line
    # "<date> <time> INFO alembic.runtime.migration [-] Running upgrade ..."
    assert any(" INFO alembic.runtime.migration [-] Running upgrade" in line for line in alembic)


@pytest.mark.slow
def test_auto_on_a_pipe_is_json_with_alembic_inside(tmp_path: Path) -> None:
    records = _json_records(_migrate_piped(tmp_path, None))
    alembic = [r for r in records if str(r["logger"]).startswith("alembic")]
    assert alembic, records
    assert any(str(r["msg"]).startswith("Running upgrade") for r in alembic)
    assert {r["level"] for r in alembic} == {"info"}
    assert not [r for r in alembic if str(r["msg"]).startswith("setup plugin")], records


@pytest.mark.slow
def test_auto_on_a_terminal_is_text(tmp_path: Path) -> None:
    _assert_text(_migrate_on_terminal(tmp_path, None))


@pytest.mark.slow
def test_json_is_forced_on_a_terminal(tmp_path: Path) -> None:
    records = _json_records(_migrate_on_terminal(tmp_path, "json"))
    assert any(str(r["logger"]).startswith("alembic") for r in records)


@pytest.mark.slow
def test_text_is_forced_on_a_pipe(tmp_path: Path) -> None:
    _assert_text(_migrate_piped(tmp_path, "text"))


def test_resolve_format() -> None:
    leader, follower = pty.openpty()
    try:
        with open(follower, "w", closefd=False) as terminal:
            assert resolve_format("auto", terminal) == "text"
            assert resolve_format("json", terminal) == "json"
    finally:
        os.close(leader)
        os.close(follower)
    assert resolve_format("auto", io.StringIO()) == "json"
    assert resolve_format("text", io.StringIO()) == "text"
    closed = io.StringIO()
    closed.close()
    assert resolve_format("auto", closed) == "json"


def test_unknown_format_is_refused_at_start_up(monkeypatch: pytest.MonkeyPatch) -> None:
    from pydantic import ValidationError

    from server.settings import Settings

    monkeypatch.setenv("ONELAMP_LOG_FORMAT", "yaml")
    with pytest.raises(ValidationError):
        Settings(_env_file=None)  # type: ignore[call-arg]


@pytest.fixture
def restore_logging() -> Iterator[None]:
    names = ["", "uvicorn", "uvicorn.error", "uvicorn.access", "alembic.runtime.plugins"]
    saved = {
        n: (
            list(logging.getLogger(n).handlers),
            logging.getLogger(n).level,
            logging.getLogger(n).propagate,
        )
        for n in names
    }
    yield
    for n, (handlers, level, propagate) in saved.items():
        logger = logging.getLogger(n)
        logger.handlers[:] = handlers
        logger.setLevel(level)
        logger.propagate = propagate


@pytest.mark.usefixtures("restore_logging")
def test_uvicorn_lines_take_the_service_formatter(capsys: pytest.CaptureFixture[str]) -> None:
    # Under pytest stderr is captured, not a terminal: auto is JSON.
    assert configure_logging("auto", "info") == "json"
    logging.getLogger("uvicorn.error").info("Started server process [%d]", 42)
    logging.getLogger("uvicorn.access").info("not written: the service has its own access log")
    err = capsys.readouterr().err.strip().splitlines()
    records = _json_records(err)
    assert [(r["logger"], r["msg"]) for r in records] == [
        ("uvicorn.error", "Started server process [42]")
    ]


@pytest.mark.usefixtures("restore_logging")
def test_alembic_plugin_announcements_are_quiet_unless_debugging(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from alembic.runtime.plugins import Plugin

    def announced(level: str) -> list[str]:
        configure_logging("json", level)
        Plugin("onelamp.test-plugin").remove()  # logs "setup plugin ..." at info
        logging.getLogger("alembic.runtime.migration").info("Running upgrade x -> y")
        return [str(r["msg"]) for r in _json_records(capsys.readouterr().err.splitlines())]

    assert announced("info") == ["Running upgrade x -> y"]
    assert announced("debug") == ["setup plugin onelamp.test-plugin", "Running upgrade x -> y"]


def test_uvicorn_config_resolves_auto_once(monkeypatch: pytest.MonkeyPatch) -> None:
    # Resolved in the parent, so every worker process writes the same format.
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    config = uvicorn_log_config("auto", "info")
    assert config["formatters"]["default"]["()"].endswith("JsonFormatter")
    assert uvicorn_log_config("text", "info")["formatters"]["default"]["()"].endswith(
        "TextFormatter"
    )
