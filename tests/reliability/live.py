"""A real ``python -m server serve`` (one uvicorn worker) on a loopback port, for the attack
tests and the burst script: its URL, its pid, and the CPU time it has used (from /proc)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from tests.api.bodies import make_lab
from tests.conftest import ADMIN_KEY

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def process_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) the process has used, from /proc (10 ms ticks)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass
class Live:
    url: str
    port: int
    pid: int
    locate_key: str

    def cpu_s(self) -> float:
        return process_cpu_s(self.pid)


@contextmanager
def live_server(data_dir: Path, *, root: Path = ROOT, **env: Any) -> Iterator[Live]:
    """Serve a fresh SQLite database with the lab building and a locate key; ``env`` are
    ONELAMP_ settings by their lower-case names (``body_timeout_s=2``). ``root`` is the source
    tree whose ``server`` package is run (another checkout, to compare two versions)."""
    port = free_port()
    environ = {k: v for k, v in os.environ.items() if not k.startswith("ONELAMP_")}
    environ.update(
        ONELAMP_ADMIN_KEY=ADMIN_KEY,
        ONELAMP_DATA_DIR=str(data_dir),
        ONELAMP_ACCESS_LOG="false",
        ONELAMP_LOG_LEVEL="warning",
    )
    environ.update({f"ONELAMP_{k.upper()}": str(v) for k, v in env.items()})
    cmd = [sys.executable, "-m", "server", "serve", "--port", str(port), "--no-demo"]
    proc = subprocess.Popen(
        cmd, cwd=root, env=environ, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            assert proc.poll() is None, "the server exited"
            assert time.monotonic() < deadline, "the server did not become ready"
            try:
                if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        with httpx.Client(base_url=url, headers={"X-API-Key": ADMIN_KEY}, timeout=30) as admin:
            make_lab(admin)
            r = admin.post("/v1/keys", json={"name": "phone", "scopes": ["locate"]})
            assert r.status_code == 201, r.text
            key = r.json()["secret"]
        yield Live(url, port, proc.pid, key)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)
