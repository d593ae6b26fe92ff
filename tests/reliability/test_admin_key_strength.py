"""A weak ONELAMP_ADMIN_KEY is refused at start-up with a clear message; short keys are
redacted from logs all the same."""

from __future__ import annotations

import io
import logging
import os
import secrets
import subprocess
import sys
from pathlib import Path

import pytest

from server.admin_key import (
    ENV_VAR,
    WeakAdminKey,
    existing_admin_key,
    resolve_admin_key,
    weakness,
)
from server.observability.logs import JsonFormatter, register_secret
from tests.conftest import ADMIN_KEY


@pytest.mark.parametrize(
    ("key", "why"),
    [
        ("short-key-0123456789", "at least 32"),
        ("ab" * 20, "repeated"),
        ("0123456789abcdef" * 2, "repeated"),
        ("a" * 31 + "b", "bits"),
        ("aaaaaaaaaaaaaaaabbbbbbbbbbbbbbbbc", "bits"),
    ],
)
def test_weak_keys_are_named_with_the_reason(key: str, why: str) -> None:
    reason = weakness(key)
    assert reason is not None and why in reason
    with pytest.raises(WeakAdminKey, match=f"{ENV_VAR} is too weak"):
        existing_admin_key(Path("/nonexistent"), environ={ENV_VAR: key})


def test_random_and_generated_keys_pass(tmp_path: Path) -> None:
    for _ in range(2000):
        assert weakness(secrets.token_hex(16)) is None
        assert weakness(secrets.token_urlsafe(24)) is None
    assert weakness(resolve_admin_key(tmp_path, environ={}).secret) is None
    assert weakness(ADMIN_KEY) is None
    found = existing_admin_key(tmp_path, environ={ENV_VAR: ADMIN_KEY})
    assert found is not None and found.source == "environment"


def test_serve_refuses_a_weak_key_before_listening(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    env[ENV_VAR] = "changeme"
    done = subprocess.run(
        [sys.executable, "-m", "server", "serve", "--data-dir", str(tmp_path), "--port", "1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "ONELAMP_ADMIN_KEY is too weak: it has 8 characters" in done.stderr
    assert "Traceback" not in done.stderr and "changeme" not in done.stdout + done.stderr
    assert not (tmp_path / "onelamp.sqlite3").exists()  # refused before migrating


def test_short_secrets_are_redacted_too() -> None:
    short = f"k{secrets.token_hex(2)}"  # five characters
    register_secret(short)
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonFormatter())
    logger = logging.getLogger("test.redaction")
    logger.addHandler(handler)
    try:
        logger.warning("the key is %s", short)
    finally:
        logger.removeHandler(handler)
    assert short not in stream.getvalue() and "[redacted]" in stream.getvalue()
